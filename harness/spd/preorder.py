"""Depth-first (pre-order) output of a complete k-ary recursion, computed level by level with numpy.

SPD's recursive databases (balls: 9 children a sphere, tree: 2 branches a branch) write a node, then each
child's whole subtree in turn. Computing one *level* at a time vectorises the arithmetic (each node's values
come from its parent's by the same operations, so nothing changes in the rounding); the pre-order position of a
node at level l whose path from the block's root has digits d₁ … d_l is Σⱼ (1 + dⱼ · S(h − j)), S(x) =
(k^(x+1) − 1)/(k − 1) the node count of a subtree of height x. A block is a subtree of at most ``block``
nodes; above that the recursion walks node by node in Python, so memory stays bounded at any size and the
text streams out block by block.

A *state* is a tuple of float64 arrays with one row per node; ``expand(state)`` returns the children, k per
node, node-major (node 0's children first); ``emit(state)`` returns one row of output numbers per node.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

State = tuple[np.ndarray, ...]


def subtree_nodes(k: int, height: int) -> int:
    return (k ** (height + 1) - 1) // (k - 1)


def _take(state: State, index: slice) -> State:
    return tuple(a[index] for a in state)


def blocks(root: State, expand: Callable[[State], State], emit: Callable[[State], np.ndarray], k: int,
           height: int, block: int = 1 << 16) -> Iterator[np.ndarray]:
    """Rows of ``emit`` for every node of the recursion below ``root`` (one node, ``height`` levels of
    children below it), in pre-order, as a sequence of arrays."""
    if subtree_nodes(k, height) > block:
        yield emit(root)
        children = expand(root)
        for j in range(k):
            yield from blocks(_take(children, slice(j, j + 1)), expand, emit, k, height - 1, block)
        return
    levels = [root]
    for _ in range(height):
        levels.append(expand(levels[-1]))
    rows = [emit(s) for s in levels]
    out = np.empty((subtree_nodes(k, height), rows[0].shape[1]), dtype=np.float64)
    for level, r in enumerate(rows):
        idx = np.arange(k ** level)
        pos = np.zeros(k ** level, dtype=np.int64)
        for j in range(1, level + 1):
            digit = (idx // k ** (level - j)) % k
            pos += 1 + digit * subtree_nodes(k, height - j)
        out[pos] = r
    yield out
