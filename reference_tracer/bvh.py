"""Bounding-volume hierarchy over the bounded primitives (spheres and polygons; infinite planes stay outside).

Built at pack time by a numba kernel (float64): top-down, binned surface-area heuristic (SAH, 12 bins along the
axis of largest centroid extent; Wald 2007, pbrt-v4 §7.3), leaves of at most :data:`MAX_LEAF` primitives, a
median split when the SAH finds no useful plane. Layout: the two children of an interior node are adjacent.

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

import numpy as np
from numba import njit

from reference_tracer.precision import JIT_OPTIONS

MAX_LEAF = 4
N_BINS = 12
#: Below this depth the builder uses SAH; from it on, median splits (balanced), so the tree depth is at most
#: SAH_DEPTH + log2(N) + 1 and a traversal stack of :data:`STACK_SIZE` entries always suffices.
SAH_DEPTH = 48


@njit(**JIT_OPTIONS)
def _area(lo0: float, lo1: float, lo2: float, hi0: float, hi1: float, hi2: float) -> float:
    dx = hi0 - lo0
    dy = hi1 - lo1
    dz = hi2 - lo2
    if dx < 0.0:
        return 0.0
    return 2.0 * (dx * dy + dy * dz + dz * dx)


def build_bvh(bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Build a binned-SAH BVH over primitive boxes ``bounds`` (N, 6) float64 = (lo, hi).

    Returns ``(node_bounds (M, 6) float64, node_info (M, 3) int32, prims (N,) int32)`` with ``M ≤ 2N − 1``.
    The arrays are allocated here and filled by :func:`_build_kernel` (no allocation inside numba: the
    builders' compile time was mostly numba compiling numpy's allocation, sorting and error-message code)."""
    bounds = np.ascontiguousarray(bounds, np.float64)
    n = bounds.shape[0]
    max_nodes = max(2 * n - 1, 1)
    node_bounds = np.empty((max_nodes, 6), np.float64)
    node_info = np.zeros((max_nodes, 3), np.int32)
    prims = np.arange(n, dtype=np.int32)
    n_nodes = _build_kernel(bounds, node_bounds, node_info, prims, np.empty((n, 3), np.float64),
                            np.empty((n + 2, 4), np.int64), np.empty(N_BINS, np.int64),
                            np.empty((N_BINS, 6), np.float64), np.empty(N_BINS, np.float64),
                            np.empty(N_BINS, np.int64), np.empty(12, np.float64), np.empty(n, np.int32),
                            np.empty(n, np.float64), np.empty(n, np.float64))
    return node_bounds[:n_nodes].copy(), node_info[:n_nodes].copy(), prims


@njit(**JIT_OPTIONS)
def _sort_by_key(prims: np.ndarray, s: int, e: int, key: np.ndarray, tmp_p: np.ndarray, tmp_k: np.ndarray,
                 keys: np.ndarray) -> None:
    """Sort ``prims[s:e]`` by ``key[prims[i]]``, stable (ties keep their order): bottom-up merge sort with the
    scratch arrays ``tmp_p``, ``tmp_k``, ``keys`` (≥ e − s entries each)."""
    m = e - s
    for i in range(m):
        keys[i] = key[prims[s + i]]
    width = 1
    while width < m:
        lo = 0
        while lo < m:
            mid = min(lo + width, m)
            hi = min(lo + 2 * width, m)
            a = lo
            b = mid
            k = lo
            while a < mid and b < hi:
                if keys[b] < keys[a]:
                    tmp_k[k] = keys[b]
                    tmp_p[k] = prims[s + b]
                    b += 1
                else:
                    tmp_k[k] = keys[a]
                    tmp_p[k] = prims[s + a]
                    a += 1
                k += 1
            while a < mid:
                tmp_k[k] = keys[a]
                tmp_p[k] = prims[s + a]
                a += 1
                k += 1
            while b < hi:
                tmp_k[k] = keys[b]
                tmp_p[k] = prims[s + b]
                b += 1
                k += 1
            lo = hi
        for i in range(m):
            keys[i] = tmp_k[i]
            prims[s + i] = tmp_p[i]
        width *= 2


@njit(**JIT_OPTIONS)
def _build_kernel(bounds: np.ndarray, node_bounds: np.ndarray, node_info: np.ndarray, prims: np.ndarray,
                  cent: np.ndarray, stack: np.ndarray, bin_count: np.ndarray, bin_bounds: np.ndarray,
                  left_area: np.ndarray, left_count: np.ndarray, box: np.ndarray, tmp_p: np.ndarray,
                  tmp_k: np.ndarray, keys: np.ndarray) -> int:
    """The builder of :func:`build_bvh` on preallocated arrays (its scratch: ``cent`` (N, 3), ``stack``
    (N + 2, 4), the bins, ``box`` (12,) = node lo, hi, centroid lo, hi; the sort scratch); returns the node
    count."""
    n = bounds.shape[0]
    for i in range(n):
        for k in range(3):
            cent[i, k] = 0.5 * (bounds[i, k] + bounds[i, k + 3])
    stack[0, 0] = 0
    stack[0, 1] = 0
    stack[0, 2] = n
    stack[0, 3] = 0
    sp = 1
    n_nodes = 1
    while sp > 0:
        sp -= 1
        node = stack[sp, 0]
        s = stack[sp, 1]
        e = stack[sp, 2]
        depth = stack[sp, 3]
        for k in range(3):
            box[k] = np.inf  # lo
            box[3 + k] = -np.inf  # hi
            box[6 + k] = np.inf  # centroid lo
            box[9 + k] = -np.inf  # centroid hi
        for i in range(s, e):
            p = prims[i]
            for k in range(3):
                box[k] = min(box[k], bounds[p, k])
                box[3 + k] = max(box[3 + k], bounds[p, k + 3])
                box[6 + k] = min(box[6 + k], cent[p, k])
                box[9 + k] = max(box[9 + k], cent[p, k])
        for k in range(6):
            node_bounds[node, k] = box[k]
        count = e - s
        axis = 0
        ext0 = box[9] - box[6]
        ext1 = box[10] - box[7]
        ext2 = box[11] - box[8]
        ext = ext0
        if ext1 > ext:
            axis = 1
            ext = ext1
        if ext2 > ext:
            axis = 2
            ext = ext2
        clo = box[6 + axis]
        if count <= 2 or ext <= 0.0:
            node_info[node, 0] = s
            node_info[node, 1] = count
            node_info[node, 2] = axis
            continue
        # Binned SAH along `axis`.
        for b in range(N_BINS):
            bin_count[b] = 0
            for k in range(3):
                bin_bounds[b, k] = np.inf
                bin_bounds[b, k + 3] = -np.inf
        inv = N_BINS / ext
        for i in range(s, e):
            p = prims[i]
            b = min(int((cent[p, axis] - clo) * inv), N_BINS - 1)
            bin_count[b] += 1
            for k in range(3):
                bin_bounds[b, k] = min(bin_bounds[b, k], bounds[p, k])
                bin_bounds[b, k + 3] = max(bin_bounds[b, k + 3], bounds[p, k + 3])
        a0 = np.inf
        a1 = np.inf
        a2 = np.inf
        b0 = -np.inf
        b1 = -np.inf
        b2 = -np.inf
        c = 0
        for b in range(N_BINS - 1):
            a0 = min(a0, bin_bounds[b, 0])
            a1 = min(a1, bin_bounds[b, 1])
            a2 = min(a2, bin_bounds[b, 2])
            b0 = max(b0, bin_bounds[b, 3])
            b1 = max(b1, bin_bounds[b, 4])
            b2 = max(b2, bin_bounds[b, 5])
            c += bin_count[b]
            left_area[b] = _area(a0, a1, a2, b0, b1, b2)
            left_count[b] = c
        a0 = np.inf
        a1 = np.inf
        a2 = np.inf
        b0 = -np.inf
        b1 = -np.inf
        b2 = -np.inf
        c = 0
        best_cost = np.inf
        best_split = -1
        for b in range(N_BINS - 1, 0, -1):
            a0 = min(a0, bin_bounds[b, 0])
            a1 = min(a1, bin_bounds[b, 1])
            a2 = min(a2, bin_bounds[b, 2])
            b0 = max(b0, bin_bounds[b, 3])
            b1 = max(b1, bin_bounds[b, 4])
            b2 = max(b2, bin_bounds[b, 5])
            c += bin_count[b]
            lc = left_count[b - 1]
            if lc == 0 or c == 0:
                continue
            cost = left_area[b - 1] * lc + _area(a0, a1, a2, b0, b1, b2) * c
            if cost < best_cost:
                best_cost = cost
                best_split = b
        node_area = _area(box[0], box[1], box[2], box[3], box[4], box[5])
        leaf_cost = count * node_area
        # Traversal cost ≈ one primitive test per node visited (relative cost 1 vs 1 + SAH/area).
        if count <= MAX_LEAF and (best_split < 0 or node_area + best_cost >= leaf_cost):
            node_info[node, 0] = s
            node_info[node, 1] = count
            node_info[node, 2] = axis
            continue
        mid = s
        if best_split > 0 and depth < SAH_DEPTH:
            # Partition prims[s:e]: bins < best_split to the left.
            i = s
            j = e - 1
            while i <= j:
                p = prims[i]
                b = min(int((cent[p, axis] - clo) * inv), N_BINS - 1)
                if b < best_split:
                    i += 1
                else:
                    prims[i] = prims[j]
                    prims[j] = p
                    j -= 1
            mid = i
        if mid == s or mid == e:
            # Median split by centroid.
            _sort_by_key(prims, s, e, cent[:, axis], tmp_p, tmp_k, keys)
            mid = (s + e) // 2
        left = n_nodes
        n_nodes += 2
        node_info[node, 0] = left
        node_info[node, 1] = 0
        node_info[node, 2] = axis
        stack[sp, 0] = left + 1
        stack[sp, 1] = mid
        stack[sp, 2] = e
        stack[sp, 3] = depth + 1
        stack[sp + 1, 0] = left
        stack[sp + 1, 1] = s
        stack[sp + 1, 2] = mid
        stack[sp + 1, 3] = depth + 1
        sp += 2
    return n_nodes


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
    n_bin = node_info.shape[0]
    max_wide = max(n_bin, 1)
    wb = np.empty((max_wide, 6, WIDTH), np.float64)
    wb[:, :3, :] = np.inf
    wb[:, 3:, :] = -np.inf
    wc = np.zeros((max_wide, WIDTH), np.int32)
    wn = np.full((max_wide, WIDTH), -1, np.int32)
    n_wide = _collapse_kernel(np.ascontiguousarray(node_bounds, np.float64), np.ascontiguousarray(node_info),
                              wb, wc, wn, np.empty(max_wide, np.int64), np.empty(max_wide, np.int64),
                              np.empty(WIDTH, np.int64))
    return wb[:n_wide].copy(), wc[:n_wide].copy(), wn[:n_wide].copy()


@njit(**JIT_OPTIONS)
def _collapse_kernel(node_bounds: np.ndarray, node_info: np.ndarray, wb: np.ndarray, wc: np.ndarray,
                     wn: np.ndarray, q_bin: np.ndarray, q_wide: np.ndarray, kids: np.ndarray) -> int:
    """The collapse of :func:`collapse_bvh` into its preallocated outputs (``wb`` filled with empty boxes, ``wn``
    with −1) and queues; returns the wide node count."""
    # queue of (binary node, wide node) pairs to fill
    q_bin[0] = 0
    q_wide[0] = 0
    head = 0
    tail = 1
    n_wide = 1
    while head < tail:
        b = q_bin[head]
        w = q_wide[head]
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
            for k in range(6):
                wb[w, k, j] = node_bounds[c, k]
            if node_info[c, 1] > 0:
                wc[w, j] = node_info[c, 0]
                wn[w, j] = node_info[c, 1]
            else:
                wc[w, j] = n_wide
                wn[w, j] = 0
                q_bin[tail] = c
                q_wide[tail] = n_wide
                tail += 1
                n_wide += 1
    return n_wide
