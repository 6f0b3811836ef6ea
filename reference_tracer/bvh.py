"""Bounding-volume hierarchy over the bounded primitives (spheres and polygons; infinite planes stay outside).

Built at pack time by a numba kernel (float64): top-down, binned surface-area heuristic (SAH, 12 bins along the
axis of largest centroid extent; Wald 2007, pbrt-v4 §7.3), leaves of at most :data:`MAX_LEAF` primitives (of up
to :data:`LANES` in a BVH of triangles only, whose leaves are tested LANES at once), a median split when the SAH
finds no useful plane. Layout: the two children of an interior node are adjacent.

* ``node_bounds[i] = (lo_x, lo_y, lo_z, hi_x, hi_y, hi_z)`` in the working precision, rounded outward when
  cast to float32 so that a box always contains its primitives;
* ``node_info[i] = (first, count, axis)``: a leaf has ``count > 0`` primitives ``prims[first:first+count]``; an
  interior node has ``count = 0``, children ``first`` and ``first + 1``, split ``axis``.

The binary tree is then collapsed into a :data:`WIDTH`-wide tree (:func:`collapse_bvh`) whose child boxes
are stored per node as structure-of-arrays, so the WIDTH slab tests of a node are one branch-free loop.
Traversal (:mod:`.scene_query`) uses the slab test with a conservative far distance
``t_far·(1 + 2γ(3))`` (Ize 2013, pbrt-v4 §6.8.2) so that a ray grazing a box is never rejected by rounding.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit

from reference_tracer.precision import DEVICE_OPTIONS, JIT_OPTIONS
from reference_tracer.threads import run_interleaved

MAX_LEAF = 4
#: Triangles one leaf test intersects at once (:func:`~.scene_query.leaf_triangles_hit`: branch-free lanes that
#: LLVM vectorises, 8 float32 lanes = one 256-bit AVX2 register, the float64 edge functions two). A BVH of
#: triangles only is built with leaves of up to LANES triangles (``build_bvh(lane_leaves=True)``). Measured (gate
#: A/B against the scalar per-triangle loop with SAH leaves of ≤ MAX_LEAF, quick configuration, 20 k-triangle
#: displaced icosphere, same run): 4 lanes 1.17–1.42×, 8 lanes 1.31–1.85×, 16 lanes 1.12–1.73×.
LANES = 8
N_BINS = 12
#: Below this depth the builder uses SAH; from it on, median splits (balanced), so the tree depth is at most
#: SAH_DEPTH + log2(N) + 1 and a traversal stack of :data:`STACK_SIZE` entries always suffices.
SAH_DEPTH = 48


@njit(**DEVICE_OPTIONS)
def _area(lo0: float, lo1: float, lo2: float, hi0: float, hi1: float, hi2: float) -> float:
    dx = hi0 - lo0
    dy = hi1 - lo1
    dz = hi2 - lo2
    if dx < 0.0:
        return 0.0
    return 2.0 * (dx * dy + dy * dz + dz * dx)


#: Subtrees of at most this many primitives (and at least PARALLEL_MIN_TASK) are built as parallel tasks once the
#: serial top of the tree has split the primitives down to them (:func:`build_bvh`).
PARALLEL_TASKS = 64
PARALLEL_MIN_TASK = 4096


def build_bvh(bounds: np.ndarray, task_limit: int | None = None,
              lane_leaves: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Build a binned-SAH BVH over primitive boxes ``bounds`` (N, 6) float64 = (lo, hi).

    Returns ``(node_bounds (M, 6) float64, node_info (M, 3) int32, prims (N,) int32)`` with ``M ≤ 2N − 1``;
    rows that hold no node (see below) have ``node_info[:, 1] = −1``. The arrays are allocated here and
    filled by :func:`_build_kernel` (no allocation inside numba: the builders' compile time was mostly numba
    compiling numpy's allocation, sorting and error-message code).

    Speed (1.3 M triangles of the displaced icosphere, one core, same run): the previous builder, which
    re-read every primitive's box and centroid through the index array three times per node, took 4.9 s;
    this one keeps the boxes and centroids in arrays that the partition reorders with the indices
    (sequential access), gets each child's box and centroid box from the parent's bins instead of a pass
    over its primitives, and so reads each primitive twice per level (binning, partition): 2.3 s CPU.
    Same bins, same axis rule, same partition order: the same tree.

    Parallel: above ``2·PARALLEL_MIN_TASK`` primitives the top of the tree is built serially down to subtrees of
    at most ``task_limit`` (default ``max(PARALLEL_MIN_TASK, N // PARALLEL_TASKS)``; and more than an eighth
    of it, smaller ones are built serially) primitives, which are then built by :func:`_build_tasks` on
    ``numba.get_num_threads()`` Python threads, each task in its own node range (its subtree needs at most
    ``2m − 2`` nodes below its root; unused rows stay −1). Each node's split depends only on its own
    primitives, so the tree — and its wide collapse, which follows child links — is the serial one.

    ``lane_leaves`` (every primitive a triangle, tested :data:`LANES` at a time): every node of at most LANES
    primitives becomes a leaf, without the SAH's leaf test — a leaf of up to LANES triangles costs one leaf test,
    so splitting it only adds node visits and tests. Scenes with spheres or polygons keep the SAH leaves of at
    most MAX_LEAF (their leaves are scalar: the same rule with 4 primitives cost them 0.70–0.85×, gate A/B)."""
    bounds = np.ascontiguousarray(bounds, np.float64)
    n = bounds.shape[0]
    max_nodes = max(2 * n - 1, 1)
    node_bounds = np.empty((max_nodes, 6), np.float64)
    node_info = np.zeros((max_nodes, 3), np.int32)
    node_info[:, 1] = -1
    prims = np.arange(n, dtype=np.int32)
    cent = 0.5 * (bounds[:, :3] + bounds[:, 3:])
    lo = np.concatenate([bounds[:, :3].min(axis=0), cent.min(axis=0)]) if n else np.zeros(6)
    hi = np.concatenate([bounds[:, 3:].max(axis=0), cent.max(axis=0)]) if n else np.zeros(6)
    if task_limit is None:
        task_limit = max(PARALLEL_MIN_TASK, n // PARALLEL_TASKS) if n >= 2 * PARALLEL_MIN_TASK else 0
    # The depth-first stack holds at most one pending sibling per level plus the node popped: depth ≤ SAH_DEPTH
    # SAH levels + ⌈log₂ N⌉ median levels (STACK_SIZE's argument).
    n_stack = min(n + 2, SAH_DEPTH + 2 * max(n, 1).bit_length() + 4)
    sc = _scratch(1, n_stack)
    sc["stack"][0, 0] = (0, 0, n, 0)
    sc["stack_lo"][0, 0] = lo
    sc["stack_hi"][0, 0] = hi
    max_tasks = 8 * n // task_limit + 2 if task_limit > 0 else 1  # a task holds > task_limit/8 primitives
    tasks = np.zeros((max_tasks, 4), np.int64)
    task_lo = np.empty((max_tasks, 6), np.float64)
    task_hi = np.empty((max_tasks, 6), np.float64)
    b = bounds.copy()
    n_nodes, n_tasks = _build_kernel(b, cent, node_bounds, node_info, prims, sc["stack_lo"][0], sc["stack_hi"][0],
                                     sc["stack"][0], sc["bin_count"][0], sc["bins"][0], sc["left_count"][0],
                                     np.int64(1), np.int64(task_limit), tasks, task_lo, task_hi,
                                     np.bool_(lane_leaves))
    if n_tasks:
        order = np.argsort(tasks[:n_tasks, 2] - tasks[:n_tasks, 1])[::-1]  # largest first: balanced threads
        tasks, task_lo, task_hi = tasks[order], task_lo[order], task_hi[order]
        sizes = tasks[:, 2] - tasks[:, 1]
        base = n_nodes + np.concatenate([[0], np.cumsum(2 * sizes - 2)[:-1]]).astype(np.int64)
        sc = _scratch(n_tasks, n_stack)
        ends = np.empty(n_tasks, np.int64)
        args = (b, cent, node_bounds, node_info, prims, tasks, task_lo, task_hi, base, sc["stack_lo"],
                sc["stack_hi"], sc["stack"], sc["bin_count"], sc["bins"], sc["left_count"], ends, np.bool_(lane_leaves))
        run_interleaved(_build_tasks, args, min(numba.get_num_threads(), n_tasks))
        n_nodes = int(max(n_nodes, ends.max()))
    return node_bounds[:n_nodes].copy(), node_info[:n_nodes].copy(), prims


def _scratch(k: int, n_stack: int) -> dict[str, np.ndarray]:
    """The builder's scratch for ``k`` tasks (stack entries, their boxes, the bins)."""
    return {"stack": np.empty((k, n_stack, 4), np.int64), "stack_lo": np.empty((k, n_stack, 6), np.float64),
            "stack_hi": np.empty((k, n_stack, 6), np.float64), "bin_count": np.empty((k, N_BINS), np.int64),
            "bins": np.empty((k, 6, N_BINS, 6), np.float64), "left_count": np.empty((k, N_BINS), np.int64)}


@njit(nogil=True, **JIT_OPTIONS)
def _build_tasks(b: np.ndarray, c: np.ndarray, node_bounds: np.ndarray, node_info: np.ndarray, ids: np.ndarray,
                 tasks: np.ndarray, task_lo: np.ndarray, task_hi: np.ndarray, base: np.ndarray,
                 stack_lo: np.ndarray, stack_hi: np.ndarray, stack: np.ndarray, bin_count: np.ndarray,
                 bins: np.ndarray, left_count: np.ndarray, ends: np.ndarray, lane_leaves: bool, first: int,
                 step: int) -> None:
    """Tasks ``first, first + step, …`` of :func:`build_bvh`'s parallel phase, one :func:`_build_task` call
    each. ``nogil``: :func:`build_bvh` runs one call per thread on Python threads (the tasks are sorted largest
    first, so interleaving balances them; :mod:`.threads`): the ``prange`` this replaced cost 2.8 s of the
    builders' 5.9 s compile."""
    for k in range(first, tasks.shape[0], step):
        _build_task(b, c, node_bounds, node_info, ids, tasks, task_lo, task_hi, base, stack_lo, stack_hi, stack,
                    bin_count, bins, left_count, ends, lane_leaves, np.int64(k))


@njit(**DEVICE_OPTIONS)
def _build_task(b: np.ndarray, c: np.ndarray, node_bounds: np.ndarray, node_info: np.ndarray, ids: np.ndarray,
                tasks: np.ndarray, task_lo: np.ndarray, task_hi: np.ndarray, base: np.ndarray,
                stack_lo: np.ndarray, stack_hi: np.ndarray, stack: np.ndarray, bin_count: np.ndarray,
                bins: np.ndarray, left_count: np.ndarray, ends: np.ndarray, lane_leaves: bool, k: int) -> None:
    """Task ``k``: its subtree below its root node ``tasks[k, 0]``, nodes allocated from ``base[k]``."""
    for j in range(4):
        stack[k, 0, j] = tasks[k, j]
    for j in range(6):
        stack_lo[k, 0, j] = task_lo[k, j]
        stack_hi[k, 0, j] = task_hi[k, j]
    end, _ = _build_kernel(b, c, node_bounds, node_info, ids, stack_lo[k], stack_hi[k], stack[k], bin_count[k],
                           bins[k], left_count[k], base[k], np.int64(0), tasks, task_lo, task_hi, lane_leaves)
    ends[k] = end


@njit(**DEVICE_OPTIONS)
def _swap(b: np.ndarray, c: np.ndarray, ids: np.ndarray, i: int, j: int) -> None:
    """Swap rows ``i`` and ``j`` of the boxes ``b``, centroids ``c`` and indices ``ids``."""
    for k in range(6):
        x = b[i, k]
        b[i, k] = b[j, k]
        b[j, k] = x
    for k in range(3):
        x = c[i, k]
        c[i, k] = c[j, k]
        c[j, k] = x
    p = ids[i]
    ids[i] = ids[j]
    ids[j] = p


@njit(**JIT_OPTIONS)
def _select_median(b: np.ndarray, c: np.ndarray, ids: np.ndarray, s: int, e: int, axis: int) -> int:
    """Quickselect (Hoare) rows ``s:e`` so that ``c[:, axis]`` of rows ``< mid`` ≤ those of rows ``≥ mid``,
    ``mid = (s + e) // 2``; returns ``mid`` (the object-median split)."""
    mid = (s + e) // 2
    lo = s
    hi = e - 1
    while lo < hi:
        pivot = c[(lo + hi) // 2, axis]
        i = lo
        j = hi
        while i <= j:
            while c[i, axis] < pivot:
                i += 1
            while c[j, axis] > pivot:
                j -= 1
            if i <= j:
                _swap(b, c, ids, i, j)
                i += 1
                j -= 1
        if mid <= j:
            hi = j
        elif mid >= i:
            lo = i
        else:
            break
    return mid


@njit(**DEVICE_OPTIONS)
def _range_box(b: np.ndarray, c: np.ndarray, s: int, e: int, out_lo: np.ndarray, out_hi: np.ndarray,
               row: int) -> None:
    """``out_lo[row], out_hi[row] =`` (box, centroid box) lower and upper corners of rows ``s:e``."""
    for k in range(6):
        out_lo[row, k] = np.inf
        out_hi[row, k] = -np.inf
    for i in range(s, e):
        for k in range(3):
            out_lo[row, k] = min(out_lo[row, k], b[i, k])
            out_hi[row, k] = max(out_hi[row, k], b[i, k + 3])
            out_lo[row, 3 + k] = min(out_lo[row, 3 + k], c[i, k])
            out_hi[row, 3 + k] = max(out_hi[row, 3 + k], c[i, k])


@njit(**DEVICE_OPTIONS)
def _area6(lo: np.ndarray, hi: np.ndarray, q: int) -> float:
    """Surface area of the box ``lo[q, :3], hi[q, :3]`` (0 when empty)."""
    return _area(lo[q, 0], lo[q, 1], lo[q, 2], hi[q, 0], hi[q, 1], hi[q, 2])


@njit(**JIT_OPTIONS)
def _build_kernel(b: np.ndarray, c: np.ndarray, node_bounds: np.ndarray, node_info: np.ndarray, ids: np.ndarray,
                  stack_lo: np.ndarray, stack_hi: np.ndarray, stack: np.ndarray, bin_count: np.ndarray,
                  bins: np.ndarray, left_count: np.ndarray, next_node: int, task_limit: int, tasks: np.ndarray,
                  task_lo: np.ndarray, task_hi: np.ndarray, lane_leaves: bool) -> tuple[int, int]:
    """The builder of :func:`build_bvh` on preallocated arrays: ``b`` (N, 6) boxes and ``c`` (N, 3) centroids,
    reordered with ``ids`` by the partitions (so a node's primitives are the contiguous rows ``s:e``); the
    stack of pending nodes ``stack`` (node, s, e, depth) with their box and centroid box as lower corners
    ``stack_lo`` (·, 6: box xyz, centroid xyz) and upper corners ``stack_hi`` (row 0: the root's); ``bins``
    (6, N_BINS, 6) = per bin lo, hi, the prefix unions lo, hi (bins 0..q) and the suffix unions lo, hi (bins
    q..), each with the same 6 columns. Every per-node step is a branch-free loop over 6 columns (the
    per-node work matters as much as the per-primitive work: most nodes hold a handful of primitives).
    The caller sets the root in stack row 0; new nodes are numbered from ``next_node``. With ``task_limit > 0``
    a node of ``task_limit/8`` … ``task_limit`` primitives is not built but written to ``tasks`` (node, s, e,
    depth) with its boxes ``task_lo``/``task_hi`` (the parallel phase builds it). With ``lane_leaves`` every
    node of at most LANES primitives is a leaf (see :func:`build_bvh`). Returns ``(next free node, tasks
    written)``."""
    blo = bins[0]
    bhi = bins[1]
    llo = bins[2]
    lhi = bins[3]
    rlo = bins[4]
    rhi = bins[5]
    sp = 1
    n_nodes = next_node
    n_tasks = 0
    while sp > 0:
        sp -= 1
        node = stack[sp, 0]
        s = stack[sp, 1]
        e = stack[sp, 2]
        depth = stack[sp, 3]
        for k in range(3):
            node_bounds[node, k] = stack_lo[sp, k]
            node_bounds[node, 3 + k] = stack_hi[sp, k]
        count = e - s
        axis = 0
        ext = stack_hi[sp, 3] - stack_lo[sp, 3]
        ext1 = stack_hi[sp, 4] - stack_lo[sp, 4]
        ext2 = stack_hi[sp, 5] - stack_lo[sp, 5]
        if ext1 > ext:
            axis = 1
            ext = ext1
        if ext2 > ext:
            axis = 2
            ext = ext2
        clo = stack_lo[sp, 3 + axis]
        if count <= 2 or ext <= 0.0 or (lane_leaves and count <= LANES):
            node_info[node, 0] = s
            node_info[node, 1] = count
            node_info[node, 2] = axis
            continue
        if task_limit // 8 < count <= task_limit:
            for k in range(4):
                tasks[n_tasks, k] = stack[sp, k]
            for k in range(6):
                task_lo[n_tasks, k] = stack_lo[sp, k]
                task_hi[n_tasks, k] = stack_hi[sp, k]
            n_tasks += 1
            continue
        node_area = _area6(stack_lo, stack_hi, sp)
        # Binned SAH along `axis`: per bin its count, box and centroid box.
        for q in range(N_BINS):
            bin_count[q] = 0
            for k in range(6):
                blo[q, k] = np.inf
                bhi[q, k] = -np.inf
        inv = N_BINS / ext
        for i in range(s, e):
            q = min(int((c[i, axis] - clo) * inv), N_BINS - 1)
            bin_count[q] += 1
            for k in range(3):
                blo[q, k] = min(blo[q, k], b[i, k])
                bhi[q, k] = max(bhi[q, k], b[i, k + 3])
                blo[q, 3 + k] = min(blo[q, 3 + k], c[i, k])
                bhi[q, 3 + k] = max(bhi[q, 3 + k], c[i, k])
        cnt = 0
        for q in range(N_BINS):  # prefix unions: bins 0..q
            for k in range(6):
                llo[q, k] = min(llo[q - 1, k], blo[q, k]) if q > 0 else blo[q, k]
                lhi[q, k] = max(lhi[q - 1, k], bhi[q, k]) if q > 0 else bhi[q, k]
            cnt += bin_count[q]
            left_count[q] = cnt
        for q in range(N_BINS - 1, -1, -1):  # suffix unions: bins q..N_BINS−1
            for k in range(6):
                rlo[q, k] = min(rlo[q + 1, k], blo[q, k]) if q < N_BINS - 1 else blo[q, k]
                rhi[q, k] = max(rhi[q + 1, k], bhi[q, k]) if q < N_BINS - 1 else bhi[q, k]
        best_cost = np.inf
        best_split = -1
        for q in range(N_BINS - 1, 0, -1):
            lc = left_count[q - 1]
            rc = count - lc
            if lc == 0 or rc == 0:
                continue
            cost = _area6(llo, lhi, q - 1) * lc + _area6(rlo, rhi, q) * rc
            if cost < best_cost:
                best_cost = cost
                best_split = q
        leaf_cost = count * node_area
        # Traversal cost ≈ one primitive test per node visited (relative cost 1 vs 1 + SAH/area).
        if count <= MAX_LEAF and (best_split < 0 or node_area + best_cost >= leaf_cost):
            node_info[node, 0] = s
            node_info[node, 1] = count
            node_info[node, 2] = axis
            continue
        mid = s
        if best_split > 0 and depth < SAH_DEPTH:
            # Partition rows s:e: bins < best_split to the left.
            i = s
            j = e - 1
            while i <= j:
                q = min(int((c[i, axis] - clo) * inv), N_BINS - 1)
                if q < best_split:
                    i += 1
                else:
                    _swap(b, c, ids, i, j)
                    j -= 1
            mid = i
        left = n_nodes
        n_nodes += 2
        node_info[node, 0] = left
        node_info[node, 1] = 0
        node_info[node, 2] = axis
        if mid == s or mid == e:
            # Object median by centroid (balanced: bounds the depth); children's boxes by a pass over them.
            mid = _select_median(b, c, ids, s, e, axis)
            _range_box(b, c, mid, e, stack_lo, stack_hi, sp)
            _range_box(b, c, s, mid, stack_lo, stack_hi, sp + 1)
        else:
            for k in range(6):  # right (on top: popped second) = bins ≥ best_split, left = bins < best_split
                stack_lo[sp, k] = rlo[best_split, k]
                stack_hi[sp, k] = rhi[best_split, k]
                stack_lo[sp + 1, k] = llo[best_split - 1, k]
                stack_hi[sp + 1, k] = lhi[best_split - 1, k]
        stack[sp, 0] = left + 1
        stack[sp, 1] = mid
        stack[sp, 2] = e
        stack[sp, 3] = depth + 1
        stack[sp + 1, 0] = left
        stack[sp + 1, 1] = s
        stack[sp + 1, 2] = mid
        stack[sp + 1, 3] = depth + 1
        sp += 2
    return n_nodes, n_tasks


#: Children per node of the wide BVH the kernels traverse.
WIDTH = 8
#: Traversal stack entries: a visit pops one node and pushes at most WIDTH − 1 more than it pops, over at most
#: SAH_DEPTH + 32 levels.
STACK_SIZE = (WIDTH - 1) * (SAH_DEPTH + 32) + 1


def collapse_bvh(node_bounds: np.ndarray, node_info: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Collapse the binary BVH into a :data:`WIDTH`-wide one (Wald et al., *Getting rid of packets*, 2008):
    each wide node takes its binary node's children and keeps splitting the interior child of largest surface
    area until it has WIDTH children. Fewer, fatter nodes: the WIDTH box tests of a node are one vectorised
    loop, and a ray visits ~log₈ instead of log₂ levels.

    Returns ``(wide_bounds (M, 6, WIDTH) float64`` = lo_x, lo_y, lo_z, hi_x, hi_y, hi_z per child slot,
    ``wide_child (M, WIDTH) int32`` = wide node index of an interior child or the first primitive of a leaf,
    ``wide_count (M, WIDTH) int32`` = 0 interior child, > 0 primitives of a leaf child, −1 empty slot ``)``.
    Empty slots have the empty box (lo = +∞, hi = −∞), which no ray enters.
    """
    # Every wide node but the root is the image of a distinct interior binary node. The kernel writes only
    # each wide node's binary children (`kids`, −1 = empty slot) and each binary node's wide node (`wide_of`);
    # the boxes are gathered here in one numpy step at the exact size (filling a (max_wide, 6, WIDTH) float64
    # box array with ±inf up front was half of the collapse time on 1 M triangles).
    max_wide = int(np.count_nonzero(node_info[:, 1] == 0)) + 1
    kids = np.full((max_wide, WIDTH), -1, np.int32)
    wide_of = np.zeros(node_info.shape[0], np.int32)
    n_wide = _collapse_kernel(np.ascontiguousarray(node_bounds, np.float64), np.ascontiguousarray(node_info),
                              kids, wide_of, np.empty(max_wide, np.int64), np.empty(WIDTH, np.int64))
    kid = kids[:n_wide]
    valid = kid >= 0
    k = np.where(valid, kid, 0)
    cnt = node_info[k, 1]
    wn = np.where(valid, cnt, -1).astype(np.int32)
    wc = np.where(valid, np.where(cnt > 0, node_info[k, 0], wide_of[k]), 0).astype(np.int32)
    wb = np.ascontiguousarray(node_bounds[k].transpose(0, 2, 1))  # (n_wide, 6, WIDTH)
    inv = ~valid[:, None, :]
    wb[:, :3, :][np.broadcast_to(inv, (n_wide, 3, WIDTH))] = np.inf
    wb[:, 3:, :][np.broadcast_to(inv, (n_wide, 3, WIDTH))] = -np.inf
    return wb, wc, wn


@njit(**JIT_OPTIONS)
def _collapse_kernel(node_bounds: np.ndarray, node_info: np.ndarray, out_kids: np.ndarray, wide_of: np.ndarray,
                     q_bin: np.ndarray, kids: np.ndarray) -> int:
    """The collapse of :func:`collapse_bvh`: writes each wide node's binary children to ``out_kids`` (filled
    with −1) and the wide node of each interior binary child to ``wide_of``; ``q_bin`` is the queue of binary
    nodes whose wide node is ``q`` (its position). Returns the wide node count."""
    q_bin[0] = 0
    head = 0
    tail = 1
    while head < tail:
        b = q_bin[head]
        w = head
        head += 1
        if node_info[b, 1] > 0:  # the root is a leaf: one leaf child
            nk = 1
            kids[0] = b
        else:
            nk = 2
            kids[0] = node_info[b, 0]
            kids[1] = node_info[b, 0] + 1
        while nk < WIDTH:
            best = -1
            best_area = -1.0
            for j in range(nk):
                c = kids[j]
                if node_info[c, 1] == 0:
                    e0 = node_bounds[c, 3] - node_bounds[c, 0]
                    e1 = node_bounds[c, 4] - node_bounds[c, 1]
                    e2 = node_bounds[c, 5] - node_bounds[c, 2]
                    area = e0 * e1 + e1 * e2 + e2 * e0
                    if area > best_area:
                        best_area = area
                        best = j
            if best < 0:
                break
            c = kids[best]
            kids[best] = node_info[c, 0]
            kids[nk] = node_info[c, 0] + 1
            nk += 1
        for j in range(nk):
            c = kids[j]
            out_kids[w, j] = c
            if node_info[c, 1] == 0:
                wide_of[c] = tail
                q_bin[tail] = c
                tail += 1
    return tail


def triangle_boxes_normals(verts: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle ``(a, b, c) = verts[index[k]]`` (float64): its box ``(min, max)`` (T, 6) and its unit
    geometric normal ``n = (b − a) × (c − a) / |(b − a) × (c − a)|`` (T, 3), in one pass (no (T, 3) temporaries:
    at 1 M triangles numpy's gathers and cross product cost more than the BVH build's binning)."""
    t = index.shape[0]
    boxes = np.empty((t, 6), np.float64)
    normal = np.empty((t, 3), np.float64)
    _triangle_kernel(np.ascontiguousarray(verts, np.float64), np.ascontiguousarray(index, np.int32), boxes, normal)
    return boxes, normal


@njit(**JIT_OPTIONS)
def _triangle_kernel(verts: np.ndarray, index: np.ndarray, boxes: np.ndarray, normal: np.ndarray) -> None:
    """The loop of :func:`triangle_boxes_normals`."""
    for k in range(index.shape[0]):
        ia = index[k, 0]
        ib = index[k, 1]
        ic = index[k, 2]
        for j in range(3):
            x = verts[ia, j]
            y = verts[ib, j]
            z = verts[ic, j]
            boxes[k, j] = min(min(x, y), z)
            boxes[k, 3 + j] = max(max(x, y), z)
        ux = verts[ib, 0] - verts[ia, 0]
        uy = verts[ib, 1] - verts[ia, 1]
        uz = verts[ib, 2] - verts[ia, 2]
        vx = verts[ic, 0] - verts[ia, 0]
        vy = verts[ic, 1] - verts[ia, 1]
        vz = verts[ic, 2] - verts[ia, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        inv = 1.0 / np.sqrt(nx * nx + ny * ny + nz * nz)
        normal[k, 0] = nx * inv
        normal[k, 1] = ny * inv
        normal[k, 2] = nz * inv
