"""The output check of the throughput gate: an oracle independent of the kernels under test.

A figure is accepted only after the kernel's outputs are checked: on a sample of the very rays that were timed,
the kernel's hits are compared with these numpy computations in extended precision (:data:`WIDE`), sharing no
code with ``reference_tracer``: closed-form roots, the plane equation and an even–odd point-in-polygon test in
the polygon's plane.

Agreement rules (the ``tolerance`` of :func:`check`):

* **hit or miss** must agree on every ray outside the *grazing band*; inside it either answer is accepted
  (a float32 ray there is as close to tangent as its rounding). The band: a sphere whose silhouette the ray passes
  within ``GRAZING_REL`` · r (perpendicular distance of the centre from the ray ``p``, ``|p − r| ≤ GRAZING_REL·r``);
  a polygon or triangle whose boundary is within ``GRAZING_REL`` · size of the hit point; a plane at
  ``|d·n| ≤ GRAZING_REL`` (near-parallel rays, t → ∞); for any-hit, a root within ``GRAZING_REL`` · t of tmax.
* **t** of a hit on both sides must agree within ``ULP_BOUND[kernel]`` units in the last place of the kernel's
  dtype at the oracle's t (``np.spacing``), outside the grazing band; inside it within ``GRAZING_T_REL``
  relative (near tangency the root's condition number grows as 1/√disc). The bounds are the kernels' measured
  accuracy with margin ×2.5 or more: worst errors on the clean tree (quick ray sets, every 6th ray checked)
  were robust quadratic 5.0 ulp (float32) / 6.0 ulp (float64), closest hit 4.9, triangle 2.4, plane and
  polygon 0.5 — bound 16; the textbook quadratic ``(−B − √(B² − 4AC)) / 2A`` loses digits by cancellation
  (137 ulp worst) — bound 1024. A wrong root, a wrong object or an off-by-a-factor ``t`` is off by far more.
* **open cones** (``cone`` kernel, cylinders included): the quadric written again in the frame of the *base*
  (not the kernel's midpoint frame), in :data:`WIDE`: with ``e`` the unit axis, ``w = o − b``, ``s`` the axial
  coordinate and ``k = (ra − rb)/h``, ``|w_⊥ + t d_⊥|² = (rb + k(s0 + t d·e))²``, stable roots, a root kept
  where ``0 ≤ s ≤ h`` (:func:`cone_hits`). Its ulps are counted at ``(t + S)/max(|cos θ|, 1e-3)`` (``S`` the
  local size ``|o − b| + h + max(ra, rb)``, θ between the ray and the normal at the hit): the conditioning of
  the geometric problem, the bound ``cone.py`` documents and its mpmath tests measured (≤ 3 ulp, 12 near a
  true cone's apex). Grazing: a root within ``GRAZING_REL``·h of a rim (the apex included), or a discriminant
  within ``GRAZING_REL`` of its terms (``|Δ| ≤ GRAZING_REL·(B² + |AC|)``: near tangency).
* **object id** (closest hit with several spheres) must agree unless the two nearest oracle hits are within
  ``ULP_BOUND`` of each other.

* **meshes** (``mesh-*`` kernels): a brute-force float64 watertight test over *every* triangle (Woop, Benthin
  & Wald's ray-space edge functions, written here again, inclusive edges; :func:`mesh_hits`): hit or miss and
  ``t`` as above, its ulps counted at ``max(t, scale)``, ``scale`` = the largest ``|v − o|`` component over
  the mesh's box (the ray-space coordinates the test rounds; a hit at t ≪ the mesh's size has their absolute
  error); a ray is grazing when its nearest hit lies within ``GRAZING_REL`` (barycentric) of its
  triangle's boundary *and* that boundary is a silhouette (some triangle nearer than the hit is missed by less
  than ``GRAZING_REL``), or a near miss of that kind is the nearest thing on the ray. At a shared edge or vertex
  either neighbour counts (the triangle index is not compared; ``t`` is). Rays whose oracle hit is on or next to
  a shared edge or vertex (``min barycentric < GRAZING_REL``) are counted (``edge_rays``) and so are those of
  them the kernel loses (``edge_lost``, must be 0: any lost ray is a hit/miss mismatch, grazing or not, unless
  its edge is a silhouette). The brute force costs rays × triangles, so a mesh checks
  ``max(256, min(SAMPLE, MESH_TESTS // triangles))`` rays (:func:`mesh_sample`).

``GRAZING_REL = 1e-4``: float32 rays carry direction errors of ~6·10⁻⁸ relative; at 30 units from the spheres
that is ~2·10⁻⁶ of a radius — the band is 50× wider than anything rounding can move.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange

GRAZING_REL = 1e-4
ULP_BOUND = {"sphere": 16, "sphere-textbook": 1024, "plane": 16, "polygon": 16, "triangle": 16, "closest-hit": 16,
             "any-hit": 16, "mesh-closest": 16, "mesh-any-hit": 16, "mesh-smooth-closest": 16,
             "cone": 16}
#: |N_s(kernel) − N_s(oracle)| allowed per dtype on a firm hit (same triangle). N_s's error is the hit point's
#: error (16 ulp of the mesh scale, ULP_BOUND) divided by the triangle's size (barycentrics) times the spread of
#: its vertex normals, plus the normalisation's few ulps: for the 20 k icosphere (edges ≈ 0.03 of the scale,
#: normals ≈ 0.03 rad apart) ≈ 16·6e-8 ≈ 1e-6 in float32; measured worst on the clean tree 8.4e-7 (float32,
#: quick ray set, 2 441 rays checked); bound ×6 above that. A raw (unnormalised) interpolation is off by ~1e-2,
#: a wrong triangle by ~3e-2. float64: the same chain at 1.1e-16 per ulp, ×1000 margin.
NORMAL_BOUND = {"float32": 5e-6, "float64": 1e-13}
#: ray × triangle tests the mesh oracle may spend per check (~5 s of the brute force on this loaded 2-core machine)
MESH_TESTS = 5 * 10**7
GRAZING_T_REL = 1e-3
#: how many of the timed rays are checked (evenly spaced over the array)
SAMPLE = 4096


def sample_index(n: int) -> np.ndarray:
    """The checked rays: ``SAMPLE`` evenly spaced indices of ``n`` (all of them when fewer)."""
    return np.unique(np.linspace(0, n - 1, min(n, SAMPLE)).astype(np.int64))


#: the oracle's arithmetic: x87 extended precision where numpy has it (64-bit significand on x86-64 Linux, 11
#: bits more than float64, so the oracle's own error is < 1/1000 ulp of a float64 kernel's), else float64
WIDE = np.longdouble


def mesh_sample(n: int, triangles: int) -> np.ndarray:
    """The checked rays of a mesh benchmark (module docstring: the brute force's budget)."""
    k = max(256, min(SAMPLE, MESH_TESTS // max(triangles, 1)))
    return np.unique(np.linspace(0, n - 1, min(n, k)).astype(np.int64))


@njit(parallel=True, cache=True)
def _mesh_brute(o: np.ndarray, d: np.ndarray, v: np.ndarray, f: np.ndarray, tmax: np.ndarray, graze: float,
                out_t: np.ndarray, out_tri: np.ndarray, out_lam: np.ndarray, out_near: np.ndarray) -> None:
    """Per ray: nearest t ∈ (0, tmax) over every triangle (float64 watertight test), its triangle, its smallest
    barycentric coordinate, and the nearest t of a near miss (−graze < λ_min < 0)."""
    for r in prange(o.shape[0]):
        ax = abs(d[r, 0])
        ay = abs(d[r, 1])
        az = abs(d[r, 2])
        kz = 0 if (ax > ay and ax > az) else (1 if ay > az else 2)
        kx = (kz + 1) % 3
        ky = (kx + 1) % 3
        if d[r, kz] < 0.0:
            kx, ky = ky, kx
        sx = d[r, kx] / d[r, kz]
        sy = d[r, ky] / d[r, kz]
        sz = 1.0 / d[r, kz]
        best = tmax[r]
        tri = -1
        lam = 1.0
        near = np.inf
        for k in range(f.shape[0]):
            a = f[k, 0]
            b = f[k, 1]
            c = f[k, 2]
            az_ = v[a, kz] - o[r, kz]
            bz_ = v[b, kz] - o[r, kz]
            cz_ = v[c, kz] - o[r, kz]
            pax = (v[a, kx] - o[r, kx]) - sx * az_
            pay = (v[a, ky] - o[r, ky]) - sy * az_
            pbx = (v[b, kx] - o[r, kx]) - sx * bz_
            pby = (v[b, ky] - o[r, ky]) - sy * bz_
            pcx = (v[c, kx] - o[r, kx]) - sx * cz_
            pcy = (v[c, ky] - o[r, ky]) - sy * cz_
            u = pcx * pby - pcy * pbx
            vv = pax * pcy - pay * pcx
            w = pbx * pay - pby * pax
            det = u + vv + w
            if det == 0.0:
                continue
            mixed = (u < 0.0 or vv < 0.0 or w < 0.0) and (u > 0.0 or vv > 0.0 or w > 0.0)
            inv = 1.0 / det
            lmin = (min(u, min(vv, w)) if det > 0.0 else max(u, max(vv, w))) * inv
            if mixed and lmin <= -graze:
                continue
            t = (u * (sz * az_) + vv * (sz * bz_) + w * (sz * cz_)) * inv
            if not (0.0 < t < best):
                continue
            if not mixed:
                best = t
                tri = k
                lam = lmin
            elif t < near:
                near = t
        out_t[r] = best if tri >= 0 else np.inf
        out_tri[r] = tri
        out_lam[r] = lam
        out_near[r] = near


def mesh_hits(o: np.ndarray, d: np.ndarray, verts: np.ndarray, tris: np.ndarray,
              tmax: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The brute-force float64 oracle of a mesh (module docstring): ``t`` (+inf miss), ``tri``, ``lam`` (min
    barycentric of the hit), ``near`` (nearest near-miss t), ``grazing``, ``edge`` (hit on/next to an edge)."""
    n = len(o)
    tm = np.full(n, np.inf) if tmax is None else np.asarray(tmax, np.float64)
    out = {"t": np.empty(n), "tri": np.empty(n, np.int64), "lam": np.empty(n), "near": np.empty(n)}
    _mesh_brute(np.ascontiguousarray(o, np.float64), np.ascontiguousarray(d, np.float64),
                np.ascontiguousarray(verts, np.float64), np.ascontiguousarray(tris, np.int64), tm, GRAZING_REL,
                out["t"], out["tri"], out["lam"], out["near"])
    hit = np.isfinite(out["t"])
    out["edge"] = hit & (out["lam"] < GRAZING_REL)
    silhouette = np.isfinite(out["near"]) & (out["near"] <= np.where(hit, out["t"], np.inf) * (1 + GRAZING_T_REL))
    near_tmax = np.isfinite(tm) & np.isfinite(out["near"]) & (np.abs(out["near"] - tm) <= GRAZING_REL * tm)
    out["grazing"] = silhouette | near_tmax
    return out


def smooth_normal_oracle(o: np.ndarray, d: np.ndarray, t: np.ndarray, tri: np.ndarray, verts: np.ndarray,
                         tris: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """README "Smooth patches" in extended precision at the oracle's hit: the barycentric weights of
    ``p = o + t·d`` in triangle ``tri`` (the vector areas of the sub-triangles against the triangle's), the
    unit vertex normals blended by them, normalised; 0 where there is no hit."""
    out = np.zeros((len(o), 3), WIDE)
    hit = tri >= 0
    if not hit.any():
        return out
    f = tris[tri[hit]]
    a, b, c = (verts[f[:, k]].astype(WIDE) for k in range(3))
    p = o[hit] + t[hit, None] * d[hit]
    nrm = np.cross(b - a, c - a)
    nn = (nrm * nrm).sum(axis=1)
    b1 = (np.cross(p - a, c - a) * nrm).sum(axis=1) / nn
    b2 = (np.cross(b - a, p - a) * nrm).sum(axis=1) / nn
    unit = normals.astype(WIDE)
    unit = unit / np.sqrt((unit * unit).sum(axis=1, keepdims=True))
    s = (1 - b1 - b2)[:, None] * unit[f[:, 0]] + b1[:, None] * unit[f[:, 1]] + b2[:, None] * unit[f[:, 2]]
    out[hit] = s / np.sqrt((s * s).sum(axis=1, keepdims=True))
    return out


def _f64(a: Any) -> np.ndarray:
    return np.asarray(a, WIDE)


def sphere_hits(o: np.ndarray, d: np.ndarray, c: np.ndarray, r: np.ndarray,
                tmax: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray × sphere in float64: ``(t_near, t_far, grazing)`` arrays of shape (rays, spheres); +inf where a root
    is not in (0, ∞). Roots from ``|o + t d − c|² = r²`` with the numerically stable pair ``q/a``, ``c/q``."""
    o, d, c, r = _f64(o)[:, None, :], _f64(d)[:, None, :], _f64(c)[None, :, :], _f64(r)[None, :]
    f = o - c
    a = np.sum(d * d, axis=2)
    b = np.sum(f * d, axis=2)
    cc = np.sum(f * f, axis=2) - r * r
    disc = b * b - a * cc
    p = np.sqrt(np.maximum(np.sum(f * f, axis=2) - b * b / a, 0.0))  # distance of the centre from the line
    grazing = np.abs(p - r) <= GRAZING_REL * r
    sq = np.sqrt(np.maximum(disc, 0.0))
    q = -(b + np.copysign(sq, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1, r2 = q / a, cc / q
    lo, hi = np.minimum(r1, r2), np.maximum(r1, r2)
    hit = disc >= 0
    near = np.where(hit & (lo > 0), lo, np.where(hit & (hi > 0), hi, np.inf))
    far = np.where(hit & (hi > 0), hi, np.inf)
    return near, far, grazing


def cone_hits(o: np.ndarray, d: np.ndarray, b: Any, rb: float, a: Any, ra: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray × open cone in :data:`WIDE` (module doc): ``(t, grazing, scale)``, ``t`` the nearest root in (0, ∞)
    on the lateral surface (+inf on a miss), ``scale`` the ulp yardstick of the check."""
    o, d, b, a = _f64(o), _f64(d), _f64(b), _f64(a)
    rb, ra = WIDE(rb), WIDE(ra)
    axis = a - b
    h = np.sqrt(np.sum(axis * axis))
    e = axis / h
    k = (ra - rb) / h
    w = o - b
    s0, ds = w @ e, d @ e
    wp, dp = w - s0[:, None] * e, d - ds[:, None] * e
    rho0 = rb + k * s0
    A = np.sum(dp * dp, axis=1) - k * k * ds * ds
    B = np.sum(wp * dp, axis=1) - k * ds * rho0
    C = np.sum(wp * wp, axis=1) - rho0 * rho0
    disc = B * B - A * C
    q = -(B + np.copysign(np.sqrt(np.maximum(disc, 0.0)), B))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.stack([C / q, q / A], axis=1)
    s = s0[:, None] + roots * ds[:, None]
    on = (disc >= 0)[:, None] & np.isfinite(roots) & (roots > 0) & (s >= 0) & (s <= h)
    t = np.where(on, roots, np.inf).min(axis=1)
    rim = (np.isfinite(roots) & ((np.abs(s) <= GRAZING_REL * h) | (np.abs(s - h) <= GRAZING_REL * h))).any(axis=1)
    grazing = rim | (np.abs(disc) <= GRAZING_REL * (B * B + np.abs(A * C)))
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    pp = (p - b) - ((p - b) @ e)[:, None] * e
    n = pp / np.maximum(np.sqrt(np.sum(pp * pp, axis=1)), 1e-300)[:, None] - k * e
    cos = np.abs(np.sum(n * d, axis=1)) / np.sqrt(1.0 + k * k) / np.sqrt(np.sum(d * d, axis=1))
    size = np.sqrt(np.sum(w * w, axis=1)) + h + max(ra, rb)
    scale = (np.where(np.isfinite(t), t, 0.0) + size) / np.maximum(cos, 1e-3)
    return t, grazing, scale


def plane_t(o: np.ndarray, d: np.ndarray, q: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, grazing)`` of rays with the plane through ``q`` with normal ``n``."""
    o, d, q, n = _f64(o), _f64(d), _f64(q), _f64(n)
    dn = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((q - o) @ n) / dn
    t = np.where(np.isfinite(t) & (t > 0), t, WIDE(np.inf))
    return t, np.abs(dn) <= GRAZING_REL


def polygon_t(o: np.ndarray, d: np.ndarray, verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, grazing)`` of rays with a planar polygon (even–odd rule in the plane, by 2-D projection on the two
    axes the normal is least aligned with); grazing = hit point within ``GRAZING_REL``·size of the boundary."""
    verts = _f64(verts)
    n = np.zeros(3, WIDE)
    for i in range(len(verts)):  # Newell's normal (vertex order, right-hand rule)
        a, b = verts[i], verts[(i + 1) % len(verts)]
        n += np.array([(a[1] - b[1]) * (a[2] + b[2]), (a[2] - b[2]) * (a[0] + b[0]),
                       (a[0] - b[0]) * (a[1] + b[1])], WIDE)
    n /= np.sqrt(np.sum(n * n))
    t, graze_plane = plane_t(o, d, verts[0], n)
    p = _f64(o) + np.where(np.isfinite(t), t, 0.0)[:, None] * _f64(d)
    drop = int(np.argmax(np.abs(n)))
    keep = [k for k in range(3) if k != drop]
    px, py = p[:, keep[0]][:, None], p[:, keep[1]][:, None]
    vx, vy = verts[:, keep[0]][None, :], verts[:, keep[1]][None, :]
    wx, wy = np.roll(vx, -1, axis=1), np.roll(vy, -1, axis=1)
    crosses = ((vy > py) != (wy > py)) & (px < (wx - vx) * (py - vy) / np.where(wy != vy, wy - vy, 1.0) + vx)
    inside = (np.count_nonzero(crosses, axis=1) % 2) == 1
    # distance from the hit point to every edge segment (in the projection: the ratio test needs only a scale)
    ex, ey = wx - vx, wy - vy
    s = np.clip(((px - vx) * ex + (py - vy) * ey) / np.maximum(ex * ex + ey * ey, 1e-300), 0.0, 1.0)
    dist = np.hypot(px - (vx + s * ex), py - (vy + s * ey)).min(axis=1)
    size = np.ptp(verts, axis=0).max()
    grazing = graze_plane | (dist <= GRAZING_REL * size)
    return np.where(inside, t, np.inf), grazing


def expected(kernel: str, inputs: dict[str, Any], index: np.ndarray) -> dict[str, Any]:
    """The oracle's answer for the rays at ``index``: ``t`` (and ``obj`` / ``occluded``) plus ``grazing``."""
    o, d = inputs["origins"][index], inputs["dirs"][index]
    if kernel == "mesh-smooth-closest":
        want = expected("mesh-closest", inputs, index)  # t, obj, grazing as a flat mesh, and the triangle hit
        verts = np.asarray(inputs["vertices"]).astype(inputs["origins"].dtype).astype(np.float64)
        want["n"] = smooth_normal_oracle(_f64(o), _f64(d), want["t"], want["tri"], verts,
                                         np.asarray(inputs["triangles"], np.int64), np.asarray(inputs["normals"]))
        return want
    if kernel in ("mesh-closest", "mesh-any-hit"):
        # the vertices as the kernel stores them (rounded to the rays' precision), then float64
        verts = np.asarray(inputs["vertices"]).astype(inputs["origins"].dtype).astype(np.float64)
        tmax = inputs["tmax"][index] if "tmax" in inputs else None
        m = mesh_hits(o, d, verts, inputs["triangles"], tmax)
        # t's rounding error scales with the ray-space coordinates |v − o|, not with t (a hit at t ≪ the
        # mesh's size carries the absolute error of the coordinates): ulps are counted at max(t, scale)
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        scale = np.maximum(np.abs(lo - o), np.abs(hi - o)).max(axis=1).astype(WIDE)
        base = {"grazing": m["grazing"], "edge": m["edge"], "scale": scale}
        if kernel == "mesh-any-hit":
            return {"occluded": np.isfinite(m["t"]), **base}
        return {"t": m["t"].astype(WIDE), "obj": np.where(np.isfinite(m["t"]), 0, -1),
                "second": np.full(len(o), np.inf, WIDE), "tri": m["tri"], **base}
    if kernel == "sphere":
        near, _, graze = sphere_hits(o, d, np.asarray([inputs["center"]]), np.asarray([inputs["radius"]]))
        return {"t": near[:, 0], "grazing": graze[:, 0]}
    if kernel == "plane":
        t, graze = plane_t(o, d, inputs["point"], inputs["normal"])
        return {"t": t, "grazing": graze}
    if kernel in ("polygon", "triangle"):
        t, graze = polygon_t(o, d, inputs["vertices"])
        return {"t": t, "grazing": graze}
    if kernel == "cone":
        t, graze, scale = cone_hits(o, d, inputs["base"], inputs["base_radius"], inputs["apex"], inputs["apex_radius"])
        return {"t": t, "grazing": graze, "scale": scale}
    centers, radii = inputs["centers"], inputs["radii"]
    near, far, graze = sphere_hits(o, d, centers, radii)
    if kernel == "closest-hit":
        obj = np.where(np.isfinite(near.min(axis=1)), np.argmin(near, axis=1), -1)
        srt = np.sort(near, axis=1)
        second = srt[:, 1] if srt.shape[1] > 1 else np.full(len(srt), np.inf, WIDE)
        return {"t": near.min(axis=1), "obj": obj, "grazing": graze.any(axis=1), "second": second}
    if kernel == "any-hit":
        tmax = _f64(inputs["tmax"][index])[:, None]
        roots = np.stack([near, far], axis=2)
        occluded = ((roots > 0) & (roots < tmax[:, :, None])).any(axis=(1, 2))
        near_tmax = (np.abs(roots - tmax[:, :, None]) <= GRAZING_REL * tmax[:, :, None]).any(axis=(1, 2))
        return {"occluded": occluded, "grazing": graze.any(axis=1) | near_tmax}
    raise ValueError(f"no oracle for kernel {kernel!r}")


def check(kernel: str, inputs: dict[str, Any], index: np.ndarray, got: dict[str, np.ndarray],
          dtype: str) -> dict[str, Any]:
    """Compare a kernel's outputs at ``index`` with the oracle. Returns ``ok``, the counts of rays checked,
    grazing, hit/miss disagreements, t errors over the bound, object-id disagreements, the worst t error in ulp
    and the first bad ray's index (in the timed array) with what each side said."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return _check(kernel, inputs, index, got, dtype)


def _check(kernel: str, inputs: dict[str, Any], index: np.ndarray, got: dict[str, np.ndarray],
           dtype: str) -> dict[str, Any]:
    want = expected(kernel, inputs, index)
    graze = want["grazing"]
    firm = ~graze
    key = kernel
    if kernel == "sphere" and bool(inputs.get("textbook")):
        key = "sphere-textbook"
    bound = ULP_BOUND[key]
    report: dict[str, Any] = {"checked": int(index.size), "grazing": int(graze.sum()), "ulp_bound": bound,
                              "grazing_rel": GRAZING_REL, "grazing_t_rel": GRAZING_T_REL}
    bad = np.zeros(index.size, bool)
    if "occluded" in want:
        occ = np.asarray(got["occluded"], bool)
        bad |= firm & (occ != want["occluded"])
        report["occlusion_mismatch"] = int(bad.sum())
    else:
        t = _f64(got["t"])
        hit_k, hit_o = np.isfinite(t), np.isfinite(want["t"])
        miss_bad = firm & (hit_k != hit_o)
        both = hit_k & hit_o
        scale = np.maximum(np.abs(want["t"]), want["scale"]) if "scale" in want else np.abs(want["t"])
        ulp = np.spacing(scale.astype(np.dtype(dtype))).astype(WIDE)
        err_abs = np.where(both, np.abs(t - want["t"]), 0.0)
        err_ulp = err_abs / np.where(both, ulp, 1.0)
        rel = err_abs / np.where(both, np.abs(want["t"]), 1.0)
        t_bad = both & ((firm & (err_ulp > bound)) | (graze & (rel > GRAZING_T_REL)))
        report.update(hit_mismatch=int(miss_bad.sum()), t_over_bound=int(t_bad.sum()),
                      worst_ulp=float(err_ulp[firm & both].max()) if (firm & both).any() else 0.0)
        bad |= miss_bad | t_bad
        if "obj" in want:
            obj = np.asarray(got["obj"])
            ambiguous = np.abs(want["second"] - want["t"]) <= bound * ulp
            obj_bad = firm & hit_o & hit_k & ~ambiguous & (obj != want["obj"])
            report["obj_mismatch"] = int(obj_bad.sum())
            bad |= obj_bad
    if "n" in want:  # smooth meshes: the shading normal where both found the same triangle, off the band
        n = _f64(got["n"])
        same = firm & np.isfinite(want["t"]) & np.isfinite(_f64(got["t"]))
        same &= np.asarray(got["tri"]) == want["tri"]
        err = np.sqrt(((n - want["n"]) ** 2).sum(axis=1))
        n_bad = same & (err > NORMAL_BOUND[dtype])
        report.update(normal_bound=NORMAL_BOUND[dtype], normal_over_bound=int(n_bad.sum()),
                      worst_normal=float(err[same].max()) if same.any() else 0.0)
        bad |= n_bad
    if "edge" in want:  # meshes: rays through (or next to) a shared edge or vertex, and how many were lost
        got_hit = np.asarray(got["occluded"], bool) if "occluded" in want else np.isfinite(_f64(got["t"]))
        report["edge_rays"] = int(want["edge"].sum())
        report["edge_lost"] = int((want["edge"] & ~got_hit).sum())
        lost = (np.asarray(want["occluded"], bool) if "occluded" in want else np.isfinite(want["t"])) & ~got_hit
        report["lost"] = int(lost.sum())
    report["ok"] = not bad.any()
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        report["first_bad"] = {"ray": int(index[i]),
                               "kernel": {k: _py(v[i]) for k, v in got.items()},
                               "oracle": {k: _py(v[i]) for k, v in want.items()}}
    return report


def _py(x: Any) -> Any:
    if isinstance(x, np.ndarray) and x.ndim:
        return [_py(v) for v in x]  # a row (a normal)
    if isinstance(x, np.floating):
        return float(x)  # longdouble's .item() stays a longdouble, which JSON cannot hold
    return x.item() if hasattr(x, "item") else x
