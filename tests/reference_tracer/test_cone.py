"""Open cones and cylinders (``reference_tracer/cone.py``) against an exact oracle, in float32 and float64.

**The oracle** (:func:`exact`) shares no code and no formulation with the kernel: mpmath at 50 digits on the
float inputs exactly as given, the axis as ``v = a − b`` (no unit vector, no basis, no midpoint), the axial
coordinate as the fraction ``s = (p − b)·v/|v|²``, the quadric ``F(t) = |q_⊥|² − (rb + (ra − rb)s)²`` expanded
into ``α t² + 2β t + γ`` and solved by the textbook formula (50 digits leave ≥ 25 correct even at a double
root). A root is on the primitive iff ``0 ≤ s ≤ 1`` and ``r(s) ≥ 0`` (the second nappe stated on its own); it
is an entry iff ``F′ = 2(αt + β) < 0``. The normal and the incidence cosine come from ``∇F``.

**The grazing band** (hit or miss may differ only there): a ray is grazing when a move of the size of its
inputs' rounding (``G·S``, ``S = |o − m| + h/2 + max(ra, rb)`` the local scale, ``G`` = :data:`GRAZE` · ε) could
take it across a tangent, a rim or its origin: the tangent clearance ``D/(ρ + √(ρ² + D))``,
``D = |Δ|/((1 + k²)|d|²)`` (about ``ρ cos²θ/2`` at a hit, the gap ``p − ρ`` for a line passing a circle of radius
``ρ`` at ``p``; ``ρ`` the radius at a root or at the closest approach, where that is within half a height of the
segment; ``k`` the slope), the axial distance ``min(|s|, |1 − s|)·h`` of any root of the infinite quadric
(either nappe) to a rim plane, or the normal distance ``|t|·|d|·cos θ`` of the origin from a crossing, is below
``G·S``.

**The t bound** (outside the band): ``|t − t*| ≤`` :data:`ULP_BOUND` ulps of ``T = max(|t*|, S/|d|)/cos θ*`` —
the hit point's error is a few ulps of the local coordinates, divided by the incidence cosine (a surface moved
by ``η`` moves the hit by ``η/(|d| cos θ)``: the geometric problem's own conditioning, pbrt-v4's error model).
Beside it the tests report the plain error in ulps of ``max(|t*|, S/|d|)`` for hits at ``cos θ ≥ 0.1``.

Measured (this file's rays, 7 920 per precision; ``test_zz_report`` prints the table of a run):

=============================================  ===========================  ===========================
                                               float32                      float64
=============================================  ===========================  ===========================
crossings compared (outside the band)          4 479                        5 294
rays in the band: random families / all        3 of 3 600 / 1 194           0 of 3 600 / 208
worst hit/miss flip (inside the band)          clearance 0.56 εS            clearance 0.21 εS
worst t error, ulps of T                       2.6                          12 (near an apex, see cone.py)
worst t error, ulps of max(t, S/|d|), cos≥0.1  9.2                          14
=============================================  ===========================  ===========================

The bounds (:data:`GRAZE`, :data:`ULP_BOUND`, :data:`ULP_PLAIN`) leave a margin of ×2.5 or more over these.
The constructed families (axis, apex, grazing) put many rays in the band on purpose: rays through an apex,
tangents moved off by 10⁻⁹ of the radius.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mpmath
import numpy as np
import pytest
from device import python_callable
from mpmath import mpf
from numba import njit

from reference_tracer import cone, offset
from reference_tracer.geometry import ray_sphere_t
from reference_tracer.offset import offset_ray_origin, point_error

# offset.py's functions are device functions (no Python entry point): called from Python through a trampoline
offset_ray_origin_py = python_callable(offset.offset_ray_origin)
point_error_py = python_callable(offset.point_error)

INF = math.inf
DTYPES = (np.float32, np.float64)
#: The grazing band's half-width in units of ε (half an ulp of 1) times the local scale S: 32ε is 1.9·10⁻⁶ S in
#: float32 and 3.6·10⁻¹⁵ S in float64; the hit/miss flips measured inside it were all within 0.6 εS (the module
#: docstring's table), so the band is 50× wider than what rounding did.
GRAZE = 2.0**5
#: The t bound, ulps of T (module docstring).
ULP_BOUND = 32
#: The plain bound for well-conditioned hits (cos θ ≥ 0.1): ulps of max(|t*|, S/|d|).
ULP_PLAIN = 64
#: A ray through a true cone's apex that hits there: |t − t_apex|·|d| ≤ APEX_BOUND·ε·S.
APEX_BOUND = 32


def eps(dtype: type[np.floating]) -> float:
    return float(np.finfo(dtype).eps) / 2


def ulp(x: float, dtype: type[np.floating]) -> float:
    return float(np.spacing(dtype(min(abs(x), float(np.finfo(dtype).max)))))


# ---------------------------------------------------------------------------------------------------------
# The oracle


@dataclass
class Exact:
    """The exact answer for one ray (module docstring)."""

    t_in: float = INF
    t_out: float = INF
    cos_in: float = 1.0
    cos_out: float = 1.0
    n_in: tuple[float, float, float] | None = None
    n_out: tuple[float, float, float] | None = None
    clear_tan: float = INF  # the band's three lengths over S: tangent, rim, origin
    clear_rim: float = INF
    clear_org: float = INF
    mirror: bool = False  # some root lies on the second nappe (r(s) < 0)
    outside: bool = False  # some root of the primitive's nappe lies outside 0 ≤ s ≤ 1
    rejected_first: bool = False  # the nearest root ahead (t > 0) is one of those: the kernel must skip it
    scale: float = 1.0  # S
    dlen: float = 1.0  # |d|

    @property
    def clearance(self) -> float:
        return min(self.clear_tan, self.clear_rim, self.clear_org)

    @property
    def nearest(self) -> float:
        c = [t for t in (self.t_in, self.t_out) if t > 0.0]
        return min(c) if c else INF


def exact(o, d, b, rb, a, ra) -> Exact:
    """mpmath, 50 digits, on the float inputs as given (module docstring)."""
    with mpmath.workdps(50):
        o, d, b, a = ([mpf(float(x)) for x in v] for v in (o, d, b, a))
        rb, ra = mpf(float(rb)), mpf(float(ra))

        def dot(x, y):
            return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]

        ob = [o[i] - b[i] for i in range(3)]
        v = [a[i] - b[i] for i in range(3)]
        vv = dot(v, v)
        h = mpmath.sqrt(vv)
        dr = ra - rb
        k = dr / h
        big_r = max(ra, rb)
        s0, s1 = dot(ob, v), dot(d, v)
        g0, g1 = rb + dr * s0 / vv, dr * s1 / vv  # r(s) at the origin, and its rate along d
        al = dot(d, d) - s1 * s1 / vv - g1 * g1
        be = dot(ob, d) - s0 * s1 / vv - g0 * g1
        ga = dot(ob, ob) - s0 * s0 / vv - g0 * g0
        disc = be * be - al * ga
        dlen = mpmath.sqrt(dot(d, d))
        mid = [ob[i] - v[i] / 2 for i in range(3)]
        scale = mpmath.sqrt(dot(mid, mid)) + h / 2 + big_r
        if al == 0:
            roots = [-ga / (2 * be)] if be != 0 else []
        elif disc >= 0:
            sq = mpmath.sqrt(disc)
            roots = [(-be - sq) / al, (-be + sq) / al]
        else:
            roots = []
        res = Exact(scale=float(scale), dlen=float(dlen))
        # The tangent clearance: how far the ray is from touching the surface, D/(ρ + √(ρ² + D)) with
        # D = |Δ|/((1 + k²)|d|²) (= ρ² cos²θ at a hit; (p² − ρ²) for a line passing a circle of radius ρ at p) and
        # ρ the radius at a root or, for a miss, at the parabola's vertex; counted where that point is within half
        # a height of the segment (a tangent far beyond a rim cannot move onto the primitive by rounding).
        big_d = abs(disc) / ((1 + k * k) * dlen * dlen)
        cands = list(roots) + ([-be / al] if al != 0 else [])
        for t in cands:
            s = (s0 + t * s1) / vv
            if al != 0 and -0.5 <= s <= 1.5:
                r = abs(rb + dr * s)
                res.clear_tan = min(res.clear_tan, float(big_d / (r + mpmath.sqrt(r * r + big_d)) / scale))
        for t in roots:
            s = (s0 + t * s1) / vv
            r = rb + dr * s
            res.clear_rim = min(res.clear_rim, float(min(abs(s), abs(1 - s)) * h / scale))
            if r < 0:
                res.mirror = True
                continue
            if not 0 <= s <= 1:
                res.outside = True
                continue
            q = [ob[i] + t * d[i] for i in range(3)]
            qv = dot(q, v) / vv
            grad = [q[i] - qv * v[i] - r * dr / vv * v[i] for i in range(3)]  # ∇F / 2
            gl = mpmath.sqrt(dot(grad, grad))
            cos = abs(dot(grad, d)) / (gl * dlen) if gl > 0 else mpmath.mpf(0)
            n = tuple(float(g / gl) for g in grad) if gl > 0 else None
            res.clear_org = min(res.clear_org, float(abs(t) * dlen * cos / scale))  # the origin's normal distance
            if al * t + be < 0:
                res.t_in, res.cos_in, res.n_in = float(t), float(cos), n
            else:
                res.t_out, res.cos_out, res.n_out = float(t), float(cos), n
        ahead = [t for t in roots if t > 0]
        if ahead:
            t = min(ahead)
            s = (s0 + t * s1) / vv
            res.rejected_first = not (0 <= s <= 1 and rb + dr * s >= 0)
        return res


# ---------------------------------------------------------------------------------------------------------
# Primitives and rays


@dataclass
class Cone:
    b: np.ndarray
    rb: float
    a: np.ndarray
    ra: float

    def cast(self, dtype) -> Cone:
        return Cone(self.b.astype(dtype), dtype(self.rb), self.a.astype(dtype), dtype(self.ra))

    def row(self, dtype, same_source: bool = False) -> np.ndarray:
        """The packed row: computed in float64 and cast (the pack path), or in ``dtype`` itself."""
        if same_source:
            return frame_row(*self.args())
        return cone.cone_row(tuple(self.b), self.rb, tuple(self.a), self.ra, dtype)

    def args(self):
        return tuple(self.b), self.rb, tuple(self.a), self.ra

    @property
    def axis(self) -> np.ndarray:
        v = self.a.astype(np.float64) - self.b.astype(np.float64)
        return v / np.linalg.norm(v)

    @property
    def size(self) -> float:
        return max(float(np.linalg.norm(self.a.astype(np.float64) - self.b)), float(self.rb), float(self.ra))


@njit(cache=False)
def frame_row(b, rb, a, ra):
    fr = cone.cone_frame(b, rb, a, ra)
    row = np.empty(cone.CONE_ROW, type(rb))
    for j in range(3):
        row[cone.C_B + j] = fr[0][j]
        row[cone.C_E1 + j] = fr[1][j]
        row[cone.C_E2 + j] = fr[2][j]
        row[cone.C_E + j] = fr[3][j]
    row[cone.C_HH] = fr[4]
    row[cone.C_RM] = fr[5]
    row[cone.C_K] = fr[6]
    return row


def unit(rng, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def perp_basis(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([1.0, 0.0, 0.0]) if abs(e[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(e, t)
    u /= np.linalg.norm(u)
    return u, np.cross(e, u)


def surface_points(c: Cone, s: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points at axial fraction ``s`` and angle ``phi`` of the (infinite) surface, and the unit outward normals
    (float64)."""
    b, a = c.b.astype(np.float64), c.a.astype(np.float64)
    e = c.axis
    u, w = perp_basis(e)
    h = np.linalg.norm(a - b)
    k = (float(c.ra) - float(c.rb)) / h
    r = float(c.rb) + (float(c.ra) - float(c.rb)) * s
    radial = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w
    p = b + (s * h)[:, None] * e + r[:, None] * radial
    n = (radial - k * e) / math.sqrt(1 + k * k)
    return p, n


KINDS = ("cylinder", "cone", "truncated")


def random_cone(rng, kind: str, scale: float = 1.0, shift: float = 0.0) -> Cone:
    e = unit(rng, 1)[0]
    h = 10 ** rng.uniform(-0.5, 0.5)
    rb = h * 10 ** rng.uniform(-1.3, 0.7)  # aspect h/r from 0.2 to 20
    trunc = rb * (rng.uniform(0.1, 0.9) if rng.random() < 0.5 else rng.uniform(1.1, 3.0))
    ra = {"cylinder": rb, "cone": 0.0, "truncated": trunc}[kind]
    b = rng.uniform(-1, 1, 3)
    return Cone(b * scale + shift, rb * scale, (b + h * e) * scale + shift, ra * scale)


def random_rays(rng, c: Cone, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Origins in a ball of 3 sizes about the midpoint (a fifth of them near the axis, inside), directions half
    towards points near the surface, half uniform; a tenth with |d| from 1e-3 to 1e3."""
    m = (c.a.astype(np.float64) + c.b) / 2
    size = c.size
    o = m + size * 3 * unit(rng, n) * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    k = n // 5
    s = rng.uniform(-0.2, 1.2, k)
    o[:k] = c.b + s[:, None] * (c.a.astype(np.float64) - c.b) + 0.3 * min(float(c.ra), float(c.rb)) * unit(rng, k)
    p, _ = surface_points(c, rng.uniform(-0.1, 1.1, n), rng.uniform(0, 2 * math.pi, n))
    p += 0.05 * size * unit(rng, n)
    d = p - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    half = n // 2
    d[half:] = unit(rng, n - half)
    j = rng.random(n) < 0.1
    d[j] *= 10 ** rng.uniform(-3, 3, (int(j.sum()), 1))
    return o, d


# ---------------------------------------------------------------------------------------------------------
# Checking a family


@dataclass
class Stats:
    rays: int = 0
    hits: int = 0
    band: int = 0
    worst_cond: float = 0.0  # ulps of T, outside the band
    worst_plain: float = 0.0  # ulps of max(t, S/|d|), cos ≥ 0.1
    worst_flip: float = 0.0  # largest clearance/(ε S) of a hit/miss disagreement (inside the band)
    mirror: int = 0  # rays with a root on the second nappe
    outside: int = 0  # rays with a root of the infinite surface beyond a rim
    rejected_first: int = 0  # rays whose nearest root ahead is one of those


STATS: dict[tuple[str, str], Stats] = {}
TIMES: dict[str, float] = {}


@dataclass
class Check:
    """Kernel answers for rays, compared with the oracle's."""

    dtype: type
    family: str
    failures: list[str] = field(default_factory=list)

    def run(self, c: Cone, o: np.ndarray, d: np.ndarray, same_source: bool = False,
            from_surface: bool = False) -> list[Exact]:
        """Compare the kernel's ``t_in``, ``t_out`` and nearest ``t > 0`` with the oracle's on these rays. With
        ``from_surface`` the origins lie on the surface (rounded): the origin's own crossing is expected, so the
        origin clearance is not part of the band and the nearest ``t > 0`` (whose answer is that crossing's
        sign) is not compared."""
        dt = self.dtype
        c = c.cast(dt)
        o = np.ascontiguousarray(o, dt)
        d = np.ascontiguousarray(d, dt)
        row = c.row(dt, same_source)
        t_in = np.empty(len(o), dt)
        t_out = np.empty(len(o), dt)
        t_near = np.empty(len(o), dt)
        cone.cone_roots_batch(o, d, row, t_in, t_out)
        cone.cone_t_batch(o, d, row, dt(0.0), dt(np.inf), t_near)
        st = STATS.setdefault((dt.__name__, self.family + (" (frame in float32)" if same_source else "")), Stats())
        ex = [exact(o[i], d[i], *c.args()) for i in range(len(o))]
        e = eps(dt)
        for i, x in enumerate(ex):
            st.rays += 1
            st.mirror += x.mirror
            st.outside += x.outside
            st.rejected_first += x.rejected_first
            clearance = min(x.clear_tan, x.clear_rim) if from_surface else x.clearance
            grazing = clearance <= GRAZE * e
            st.band += grazing
            pairs = [(float(t_in[i]), x.t_in, x.cos_in, "t_in"), (float(t_out[i]), x.t_out, x.cos_out, "t_out")]
            if not from_surface:
                pairs.append((float(t_near[i]), x.nearest, None, "nearest"))
            for got, want, cos, name in pairs:
                if math.isnan(got):
                    self.failures.append(f"ray {i}: {name} is NaN")
                    continue
                if (got == INF) != (want == INF):
                    st.worst_flip = max(st.worst_flip, clearance / e) if grazing else st.worst_flip
                    if not grazing:
                        self.failures.append(f"ray {i}: {name} = {got!r}, exact {want!r} (clearance "
                                             f"{clearance:.3g} S, band {GRAZE * e:.3g} S) o={o[i]!r} d={d[i]!r} "
                                             f"cone={c.args()!r}")
                    continue
                if want == INF or grazing or cos is None:
                    continue
                st.hits += 1
                base = max(abs(want), x.scale / x.dlen)
                err = abs(got - want)
                cond = err / ulp(base / max(cos, 1e-300), dt)
                st.worst_cond = max(st.worst_cond, cond)
                if cos >= 0.1:
                    st.worst_plain = max(st.worst_plain, err / ulp(base, dt))
                    if err > ULP_PLAIN * ulp(base, dt):
                        self.failures.append(f"ray {i}: {name} = {got!r}, exact {want!r}: "
                                             f"{err / ulp(base, dt):.1f} ulp of max(t, S/|d|) > {ULP_PLAIN}")
                if cond > ULP_BOUND:
                    self.failures.append(f"ray {i}: {name} = {got!r}, exact {want!r} (cos {cos:.3g}): "
                                         f"{cond:.1f} ulp of T > {ULP_BOUND}")
        return ex

    def done(self) -> None:
        assert not self.failures, f"{len(self.failures)} disagreements, first: " + "; ".join(self.failures[:5])


# ---------------------------------------------------------------------------------------------------------
# Exact values


def test_simple_values() -> None:
    fr = cone.cone_frame((0.0, 0.0, 0.0), 1.0, (0.0, 2.0, 0.0), 1.0)  # cylinder r = 1 along y, 0 ≤ y ≤ 2
    assert cone.cone_roots((5.0, 1.0, 0.0), (-1.0, 0.0, 0.0), fr) == (4.0, 6.0)
    assert cone.cone_roots((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), fr) == (-1.0, 1.0)  # from the axis: out at 1
    assert cone.cone_roots((5.0, 3.0, 0.0), (-1.0, 0.0, 0.0), fr) == (INF, INF)  # beyond the apex rim
    assert cone.ray_cone_t((5.0, 1.0, 0.0), (-2.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, (0.0, 2.0, 0.0), 1.0,
                           0.0, INF) == 2.0
    assert cone.ray_cone_t((5.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, (0.0, 2.0, 0.0), 1.0,
                           0.0, 3.9) == INF
    # True cone, base r = 1 at z = 0, apex at z = 1 (k = −1): a ray parallel to a generator (A = 0 exactly)
    # crosses once: (t − 2)² + 0.09 = (2.5 − t)², t = 2.16, leaving the inside.
    fr = cone.cone_frame((0.0, 0.0, 0.0), 1.0, (0.0, 0.0, 1.0), 0.0)
    t_in, t_out = cone.cone_roots((-2.0, 0.3, -1.5), (1.0, 0.0, 1.0), fr)
    assert t_in == INF and t_out == pytest.approx(2.16, rel=1e-15)
    # The same line from z = 0 crosses at t = 1.545, z > 1, on the second nappe: rejected.
    assert cone.cone_roots((-2.0, 0.3, 0.0), (1.0, 0.0, 1.0), fr) == (INF, INF)
    # Down the axis through the apex: a double root at the apex (t = 2), on the rim point.
    assert cone.cone_roots((0.0, 0.0, 3.0), (0.0, 0.0, -1.0), fr) == (2.0, 2.0)
    # A 45° cone seen side-on at z = 0.5 (radius 0.5): enters at x = −0.5.
    assert cone.cone_t((-3.0, 0.0, 0.5), (1.0, 0.0, 0.0), fr, 0.0, INF) == 2.5
    # Normals: outward, tilted towards the apex by the slope; on the axis, out through the apex.
    n = cone.cone_normal((0.5, 0.0, 0.5), fr)
    assert n == pytest.approx((math.sqrt(0.5), 0.0, math.sqrt(0.5)), rel=1e-15)
    assert cone.cone_normal((0.0, 0.0, 1.0), fr) == (0.0, 0.0, 1.0)
    assert cone.cone_normal((0.0, 0.0, 0.0), cone.cone_frame((0.0, 0.0, 1.0), 0.0, (0.0, 0.0, 0.0), 1.0)) == (
        0.0, 0.0, 1.0)


def test_float32_stays_float32() -> None:
    f = np.float32
    t = cone.ray_cone_t((f(5), f(1), f(0)), (f(-1), f(0), f(0)), (f(0), f(0), f(0)), f(1), (f(0), f(2), f(0)), f(1),
                        f(0), f(np.inf))
    assert t == 4.0
    sig = [s for s in cone.ray_cone_t.nopython_signatures if s.args[3].name == "float32"]
    assert sig and sig[0].return_type.name == "float32"


def test_nan_is_a_miss() -> None:
    fr = cone.cone_frame((0.0, 0.0, 0.0), 1.0, (0.0, 2.0, 0.0), 1.0)
    assert cone.cone_roots((math.nan, 1.0, 0.0), (-1.0, 0.0, 0.0), fr) == (INF, INF)
    assert cone.cone_roots((5.0, 1.0, 0.0), (math.nan, 0.0, 0.0), fr) == (INF, INF)


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
def test_frame_orthonormal_within_the_stated_bound(dtype) -> None:
    """cone.py's stated frame bounds, against mpmath: ``(e1, e2, e)`` orthonormal within γ(6), ``e`` within γ(3)
    of the exact unit axis (random axes, a quarter of them nearly axis-aligned)."""
    rng = np.random.default_rng(20)
    e = eps(dtype)
    g3, g6 = 3 * e / (1 - 3 * e), 6 * e / (1 - 6 * e)
    for i in range(300):
        v = rng.normal(size=3)
        if i % 4 == 0:
            v[rng.integers(3)] *= 1e-5
        b = rng.uniform(-1, 1, 3).astype(dtype)
        a = (b + v).astype(dtype)
        _, e1, e2, ax, _, _, _ = cone.cone_frame(tuple(b), dtype(1), tuple(a), dtype(0.5))
        with mpmath.workdps(40):
            m = [[mpf(float(x)) for x in u] for u in (e1, e2, ax)]
            for j in range(3):
                for k in range(3):
                    assert abs(sum(m[j][i] * m[k][i] for i in range(3)) - (j == k)) <= g6
            w = [mpf(float(a[i])) - mpf(float(b[i])) for i in range(3)]
            n = mpmath.sqrt(sum(x * x for x in w))
            assert max(abs(m[2][i] - w[i] / n) for i in range(3)) <= g3


def test_axis_aligned_frame_is_exact() -> None:
    for e in ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)):
        e1, e2 = cone.orthonormal_basis(e)
        assert np.array_equal(np.abs(np.array([e1, e2, e])) @ np.ones(3), np.ones(3))  # a signed permutation
        assert np.allclose(np.cross(e1, e2), e, rtol=0, atol=0)  # right-handed


# ---------------------------------------------------------------------------------------------------------
# Random rays against the oracle


FAMILIES = {"unit": (1.0, 0.0), "far-1e6": (1.0, 1e6), "tiny-1e-6": (1e-6, 0.0), "huge-1e6": (1e6, 0.0)}


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("kind", KINDS)
def test_random_rays(kind: str, family: str, dtype) -> None:
    """Cylinders, true cones and truncated cones (10 each, 30 rays each), at unit scale, translated by 10⁶, and
    scaled by 10⁻⁶ and 10⁶: hit/miss outside the band, both crossings, the nearest t."""
    scale, shift = FAMILIES[family]
    rng = np.random.default_rng([KINDS.index(kind), list(FAMILIES).index(family), 7])
    chk = Check(dtype, family)
    for j in range(10):
        c = random_cone(rng, kind, scale, shift)
        o, d = random_rays(rng, c, 30)
        chk.run(c, o, d, same_source=(dtype is np.float32 and j % 2 == 1))
    chk.done()


# ---------------------------------------------------------------------------------------------------------
# Special rays


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
def test_axis_rays(dtype) -> None:
    """Rays along the axis (and tilted by 10⁻⁷…10⁻¹ rad), from inside and outside the segment: inside a cylinder
    no hit unless tilted enough to reach the wall within the segment; through a cone's apex."""
    rng = np.random.default_rng(11)
    chk = Check(dtype, "axis")
    for kind in KINDS:
        for _ in range(8):
            c = random_cone(rng, kind)
            e = c.axis
            u, w = perp_basis(e)
            n = 40
            s = rng.uniform(-1.0, 2.0, n)
            off = np.where(rng.random(n) < 0.5, 0.0, min(c.rb, c.ra or c.rb) * 10 ** rng.uniform(-6, -0.5, n))
            phi = rng.uniform(0, 2 * math.pi, n)
            side = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w
            o = c.b + (s * np.linalg.norm(c.a - c.b))[:, None] * e + off[:, None] * side
            tilt = np.where(rng.random(n) < 0.3, 0.0, 10 ** rng.uniform(-7, -1, n))
            psi = rng.uniform(0, 2 * math.pi, n)
            sgn = np.where(rng.random(n) < 0.5, 1.0, -1.0)
            d = sgn[:, None] * e + tilt[:, None] * (np.cos(psi)[:, None] * u + np.sin(psi)[:, None] * w)
            chk.run(c, o, d)
    chk.done()


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
def test_exactly_along_a_cylinder_axis_misses(dtype) -> None:
    """A ray exactly along an axis-aligned cylinder's axis, inside it, never hits; tilted so that it meets the
    wall at y = 1.5, it hits there (t exact to rounding)."""
    f = dtype
    b, a = (f(0), f(0), f(0)), (f(0), f(2), f(0))
    for o in ((0.0, -1.0, 0.0), (0.3, 0.5, -0.2), (0.0, 5.0, 0.0)):
        for sgn in (1.0, -1.0):
            oo = tuple(f(x) for x in o)
            assert cone.ray_cone_t(oo, (f(0), f(sgn), f(0)), b, f(1), a, f(1), f(0), f(np.inf)) == INF
    # From (0, 0, 0) tilted: d = (0.5, 1.5, 0) reaches x = 1 at t = 2, y = 3 > 2: miss; (1, 1.5, 0): t = 1, y = 1.5.
    z = f(0)
    assert cone.ray_cone_t((z, z, z), (f(0.5), f(1.5), z), b, f(1), a, f(1), z, f(np.inf)) == INF
    assert cone.ray_cone_t((z, z, z), (f(1.0), f(1.5), z), b, f(1), a, f(1), z, f(np.inf)) == 1.0


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
def test_rays_through_and_near_the_apex(dtype) -> None:
    """True cones: rays through the apex (as far as rounding lets a ray pass through a point: in the band, either
    answer, never NaN, and a hit is at the apex — within :data:`APEX_BOUND` ε·S/|d| of it in t, not √ε: the
    discriminant's terms vanish there too) and passing it at 10⁻⁶…10⁻¹ of the height, from beyond the apex
    (through the second nappe first) and from the side."""
    rng = np.random.default_rng(12)
    chk = Check(dtype, "apex")
    worst = 0.0
    through = hits = 0
    for _ in range(12):
        c = random_cone(rng, "cone")
        n = 40
        apex = c.a.astype(np.float64)
        h = np.linalg.norm(c.a - c.b)
        far = apex + 3 * c.size * np.where(rng.random((n, 1)) < 0.5, c.axis, unit(rng, n))
        miss = np.where(rng.random(n) < 0.25, 0.0, h * 10 ** rng.uniform(-6, -1, n))
        target = apex + miss[:, None] * unit(rng, n)
        d = target - far
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        ex = chk.run(c, far, d)
        cc = c.cast(dtype)
        od, dd = np.ascontiguousarray(far, dtype), np.ascontiguousarray(d, dtype)
        t_in, t_out = np.empty(n, dtype), np.empty(n, dtype)
        cone.cone_roots_batch(od, dd, cc.row(dtype), t_in, t_out)
        for i in np.flatnonzero(miss == 0.0):
            through += 1
            hits += min(t_in[i], t_out[i]) < INF
            ap = cc.a.astype(np.float64) - od[i]
            dl = float(np.linalg.norm(dd[i].astype(np.float64)))
            t_apex = float(ap @ dd[i]) / dl**2  # the closest approach to the apex
            for t in (float(t_in[i]), float(t_out[i])):
                if t < INF:
                    worst = max(worst, abs(t - t_apex) * dl / (eps(dtype) * ex[i].scale))
    chk.done()
    TIMES[f"rays through the apex ({dtype.__name__}): {hits} of {through} hit; worst |t − t_apex|·|d|, εS"] = worst
    assert worst <= APEX_BOUND


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
def test_second_nappe_and_beyond_the_rims_rejected(dtype) -> None:
    """Rays aimed at points of the mirror cone beyond the vertex, and of the infinite surface beyond either rim:
    the kernel must agree with the oracle, which rejects them (and the family must actually contain such
    roots, nearer than the primitive's for some rays)."""
    rng = np.random.default_rng(13)
    chk = Check(dtype, "nappe")
    for kind in ("cone", "truncated", "cylinder"):
        for _ in range(8):
            c = random_cone(rng, kind)
            n = 40
            rb, ra = float(c.rb), float(c.ra)
            if ra != rb:
                sv = rb / (rb - ra)  # the vertex's axial fraction
                s = np.where(rng.random(n) < 0.6, sv + rng.uniform(0.05, 2.0, n) * np.sign(sv - 0.5) * abs(sv),
                             np.where(rng.random(n) < 0.5, rng.uniform(-1.0, -0.01, n), rng.uniform(1.01, 2.0, n)))
            else:
                s = np.where(rng.random(n) < 0.5, rng.uniform(-1.0, -0.01, n), rng.uniform(1.01, 2.0, n))
            p, nrm = surface_points(c, s, rng.uniform(0, 2 * math.pi, n))
            o = p + c.size * (2 * nrm + unit(rng, n))
            d = p - o
            chk.run(c, o, d / np.linalg.norm(d, axis=1, keepdims=True))
    st = STATS[(dtype.__name__, "nappe")]
    assert st.mirror > 300 and st.outside > 300 and st.rejected_first > 300
    chk.done()


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
def test_grazing_rays(dtype) -> None:
    """Tangent rays (a surface point, a direction in its tangent plane) moved off the tangent by ±10⁻⁹…10⁻¹ of
    the radius along the normal: outside the band the kernel agrees; the band is narrow (counted)."""
    rng = np.random.default_rng(14)
    chk = Check(dtype, "grazing")
    for kind in KINDS:
        for _ in range(8):
            c = random_cone(rng, kind)
            n = 40
            p, nrm = surface_points(c, rng.uniform(0.05, 0.95, n), rng.uniform(0, 2 * math.pi, n))
            tau = np.cross(nrm, unit(rng, n))
            tau /= np.linalg.norm(tau, axis=1, keepdims=True)
            sgn = np.where(rng.random(n) < 0.5, 1.0, -1.0)
            delta = sgn * max(float(c.rb), float(c.ra)) * 10 ** rng.uniform(-9, -1, n)
            o = p - 2 * c.size * tau + delta[:, None] * nrm
            chk.run(c, o, tau)
    chk.done()
    st = STATS[(dtype.__name__, "grazing")]
    assert st.rays - st.band > 50


# ---------------------------------------------------------------------------------------------------------
# A ray leaving the surface: the other side, and the self-hit rule


@njit(cache=False)
def _leave(origins, dirs, row, inward, out_t):
    """The render kernel's steps for a ray leaving a hit: re-project, offset (offset.py), then :func:`cone_hit`
    with the primitive as ``self`` (tmin = 0)."""
    fr = cone.frame_of_row(row)
    zero = row[0] - row[0]
    for i in range(out_t.shape[0]):
        p = (origins[i, 0], origins[i, 1], origins[i, 2])
        w = (dirs[i, 0], dirs[i, 1], dirs[i, 2])
        p = cone.reproject_cone(p, fr)
        n = cone.cone_normal(p, fr)
        o = offset_ray_origin(p, point_error(p, cone.cone_scale(fr)), n, w)
        out_t[i] = cone.cone_hit(o, w, fr, zero, zero + np.inf, True, inward[i])


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
def test_ray_from_the_surface_finds_the_other_side(dtype) -> None:
    """Origins on the surface (rounded), directions into the inside: the open cylinder's (cone's) far wall is
    found — the oracle's t_out — both straight from the surface point and after the render kernel's re-projection
    and offset with the self rule of :func:`cone.cone_hit`; leaving outward, the primitive is never hit again
    (and the oracle agrees that nothing of it is ahead)."""
    rng = np.random.default_rng(15)
    chk = Check(dtype, "surface")
    far_walls = 0
    for kind in KINDS:
        for _ in range(8):
            c = random_cone(rng, kind)
            n = 40
            p, nrm = surface_points(c, rng.uniform(0.0, 1.0, n), rng.uniform(0, 2 * math.pi, n))
            w = unit(rng, n)
            inward = np.einsum("ij,ij->i", w, nrm) < 0
            ex = chk.run(c, p, w, from_surface=True)
            cc = c.cast(dtype)
            pd, wd = np.ascontiguousarray(p, dtype), np.ascontiguousarray(w, dtype)
            got = np.empty(n, dtype)
            _leave(pd, wd, cc.row(dtype), inward, got)
            for i in range(n):
                x = ex[i]
                band = GRAZE * eps(dtype)
                if min(x.clear_tan, x.clear_rim) <= band:
                    continue
                if not inward[i]:
                    assert got[i] == INF, (i, got[i])
                    ahead = any(band * x.scale < t * x.dlen * cos and t < INF
                                for t, cos in ((x.t_in, x.cos_in), (x.t_out, x.cos_out)))
                    assert not ahead, "the oracle sees a re-hit ahead of a ray leaving outward"
                    continue
                want = x.t_out if x.t_out > 0 else INF
                # the far crossing is a well-separated root: same hit/miss (outside the band), t to the bound
                if abs(x.t_out) * x.dlen <= band * x.scale:  # the origin's own crossing: leaving a funnel inward
                    continue
                assert (got[i] == INF) == (want == INF), (i, got[i], want, x)
                if want < INF:
                    far_walls += 1
                    base = max(want, x.scale / x.dlen) / max(x.cos_out, 1e-300)
                    tol = ULP_BOUND * ulp(base, dtype) + point_error_len(pd[i], cc, dtype) / max(x.cos_out, 1e-300)
                    assert abs(float(got[i]) - want) <= tol
    chk.done()
    assert far_walls > 200


def point_error_len(p, c: Cone, dtype) -> float:
    """How far re-projection and offset move the origin at most: the re-projection within the offset's bound
    γ(8)(‖p‖∞ + s), the offset by that bound times the normal's L1 norm (≤ √3), plus the nextafter (doubling it,
    generously). A move η of the origin moves the far hit by ≤ η/cos θ there (the caller divides)."""
    g8 = 8 * eps(dtype) / (1 - 8 * eps(dtype))
    s = float(np.max(np.abs(c.b))) + 2 * float(np.linalg.norm(c.a - c.b)) + max(float(c.ra), float(c.rb))
    return 2 * math.sqrt(3) * g8 * (float(np.max(np.abs(p))) + s) * 2


def test_inside_an_open_cylinder_bounces() -> None:
    """A ray from the axis of an open cylinder hits the wall from inside; its mirror ray leaves the wall inward
    (into the inside) and hits the opposite wall exactly where geometry says; leaving outward it would not."""
    b, a = (0.0, 0.0, 0.0), (0.0, 10.0, 0.0)
    fr = cone.cone_frame(b, 1.0, a, 1.0)
    o, d = (0.0, 0.0, 0.0), (1.0, 1.0, 0.0)
    t = cone.cone_t(o, d, fr, 0.0, INF)
    p = (o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2])
    assert p == pytest.approx((1.0, 1.0, 0.0), abs=1e-15)
    n = cone.cone_normal(p, fr)
    w = (-d[0], d[1], d[2])  # mirror about the normal (1, 0, 0): back into the inside
    assert n == (1.0, 0.0, 0.0) and w[0] * n[0] < 0
    p2 = cone.reproject_cone(p, fr)
    o2 = offset_ray_origin_py(p2, point_error_py(p2, cone.cone_scale(fr)), n, w)
    t2 = cone.cone_hit(o2, w, fr, 0.0, INF, True, True)
    assert t2 == pytest.approx(2.0, rel=1e-14)  # (1, 1) → (−1, 3)
    assert cone.cone_hit(o2, w, fr, 0.0, INF, True, False) == INF
    assert cone.cone_crossings(o2, w, fr, 0.0, INF, True, True) == 1
    assert cone.cone_crossings((5.0, 1.0, 0.0), (-1.0, 0.0, 0.0), fr, 0.0, INF, False, False) == 2


# ---------------------------------------------------------------------------------------------------------
# Normals, re-projection, bounds


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
def test_normals(dtype) -> None:
    """At the kernel's hits of random rays (outside the band): unit length, within a bounded angle of the
    oracle's normal at the exact hit, and ``d·n < 0`` at t_in, ``> 0`` at t_out (the labels and the normal
    agree)."""
    rng = np.random.default_rng(16)
    e = eps(dtype)
    worst = 0.0
    for kind in KINDS:
        for _ in range(6):
            c = random_cone(rng, kind)
            o, d = random_rays(rng, c, 30)
            cc = c.cast(dtype)
            o, d = np.ascontiguousarray(o, dtype), np.ascontiguousarray(d, dtype)
            row = cc.row(dtype)
            fr = tuple_frame(row)
            for i in range(len(o)):
                x = exact(o[i], d[i], *cc.args())
                if x.clearance <= GRAZE * e:
                    continue
                t_in, t_out = cone.cone_roots(tuple(o[i]), tuple(d[i]), fr)
                for t, nx, cos, sign in ((t_in, x.n_in, x.cos_in, -1), (t_out, x.n_out, x.cos_out, 1)):
                    if t == INF or nx is None:
                        continue
                    p = tuple(dtype(o[i, j] + dtype(t) * d[i, j]) for j in range(3))
                    n = np.array(cone.cone_normal(p, fr), np.float64)
                    assert abs(np.linalg.norm(n) - 1) <= 8 * e
                    assert sign * float(np.dot(n, d[i])) > 0
                    # angle error: the hit point's error (S ε / cos) over the radius at the hit, and the frame's
                    rho = max(float(np.linalg.norm(np.cross(np.array(p, np.float64) - cc.b, cc.axis))), 1e-300)
                    ang = float(np.linalg.norm(n - np.array(nx)))
                    rel = ang / (e * (1 + x.scale / (rho * max(cos, 1e-300))))
                    worst = max(worst, rel)
                    assert rel <= 64, (kind, ang, rho, cos)
    TIMES[f"normal worst ({dtype.__name__}), units of ε(1 + S/(ρ cos θ))"] = worst


def tuple_frame(row: np.ndarray):
    """A frame tuple of numpy scalars of the row's dtype (so that a Python call keeps float32)."""
    r = [row.dtype.type(x) for x in row]
    return (tuple(r[0:3]), tuple(r[3:6]), tuple(r[6:9]), tuple(r[9:12]), r[12], r[13], r[14])


def exact_surface_distance(p, c: Cone) -> float:
    """Distance from ``p`` to the infinite surface's primitive nappe, in the meridian half-plane: the distance of
    ``(s, ρ_p)`` from the generator line ``ρ = rb + (ra − rb) s/h`` (mpmath)."""
    with mpmath.workdps(50):
        p, b, a = ([mpf(float(x)) for x in v] for v in (p, c.b, c.a))
        q = [p[i] - b[i] for i in range(3)]
        v = [a[i] - b[i] for i in range(3)]
        h = mpmath.sqrt(sum(x * x for x in v))
        s = sum(q[i] * v[i] for i in range(3)) / h
        rho = mpmath.sqrt(sum(x * x for x in q) - s * s)
        k = (mpf(float(c.ra)) - mpf(float(c.rb))) / h
        return float(abs(rho - (mpf(float(c.rb)) + k * s)) / mpmath.sqrt(1 + k * k))


@pytest.mark.parametrize("dtype", DTYPES, ids=lambda t: t.__name__)
@pytest.mark.parametrize("family", FAMILIES)
def test_reproject_within_the_offset_bound(family: str, dtype) -> None:
    """Points near the surface (a surface point rounded, moved by up to 10⁴ ulps of the scale) re-projected
    by :func:`cone.reproject_cone` lie within ``point_error(p, cone_scale)`` (offset.py's γ(8)(‖p‖∞ + s)) of
    the exact surface: the bound the render kernel's offset will use."""
    scale, shift = FAMILIES[family]
    rng = np.random.default_rng(17)
    worst = 0.0
    for kind in KINDS:
        for _ in range(6):
            c = random_cone(rng, kind, scale, shift).cast(dtype)
            cf = Cone(c.b.astype(np.float64), float(c.rb), c.a.astype(np.float64), float(c.ra))
            p, nrm = surface_points(cf, rng.uniform(0, 1, 20), rng.uniform(0, 2 * math.pi, 20))
            p = p + nrm * (rng.uniform(-1e4, 1e4, (20, 1)) * eps(dtype) * c.size)
            fr = tuple_frame(c.row(dtype))
            for q in p.astype(dtype):
                r = cone.reproject_cone(tuple(q), fr)
                bound = float(point_error_py(tuple(dtype(x) for x in r), dtype(cone.cone_scale(fr))))
                dist = exact_surface_distance(r, c)
                worst = max(worst, dist / bound)
                assert dist <= bound, (dist, bound)
    TIMES[f"reproject worst ({dtype.__name__}, {family}), share of the offset bound"] = max(
        worst, TIMES.get(f"reproject worst ({dtype.__name__}, {family}), share of the offset bound", 0.0))


@pytest.mark.parametrize("family", FAMILIES)
def test_bounds_contain_the_surface_and_are_tight(family: str) -> None:
    """Against the exact box (mpmath: ``c_i ± r·√(1 − e_i²)`` at both rims): it contains it (compared exactly)
    and is larger by at most γ(12)·(|face| + size) + 2 ulp per face; dense float64 surface samples (4096 angles
    × 65 heights) lie in it (up to their own rounding, 8ε of their coordinates) and reach its faces within the
    chord error of 4096 angles. Axis-aligned cones included (a flat extent on the axis)."""
    scale, shift = FAMILIES[family]
    rng = np.random.default_rng(18)
    e64 = eps(np.float64)
    for kind in KINDS:
        for _ in range(5):
            c = random_cone(rng, kind, scale, shift)
            if rng.random() < 0.3:
                ax = np.zeros(3)
                ax[rng.integers(3)] = rng.choice([-1.0, 1.0])
                c = Cone(c.b, c.rb, c.b + ax * np.linalg.norm(c.a - c.b), c.ra)
            lo, hi = (np.array(x) for x in cone.cone_bounds(*c.args()))
            with mpmath.workdps(40):
                b, a = [mpf(float(x)) for x in c.b], [mpf(float(x)) for x in c.a]
                v = [a[i] - b[i] for i in range(3)]
                vv = sum(x * x for x in v)
                for i in range(3):
                    si = mpmath.sqrt(1 - v[i] ** 2 / vv)
                    elo = min(b[i] - mpf(float(c.rb)) * si, a[i] - mpf(float(c.ra)) * si)
                    ehi = max(b[i] + mpf(float(c.rb)) * si, a[i] + mpf(float(c.ra)) * si)
                    assert mpf(float(lo[i])) <= elo and mpf(float(hi[i])) >= ehi
                    for face, ex in ((lo[i], elo), (hi[i], ehi)):
                        tol = 12 * e64 * (abs(float(ex)) + c.size) + 2 * float(np.spacing(abs(float(ex))))
                        assert float(abs(mpf(float(face)) - ex)) <= tol
            s, phi = np.meshgrid(np.linspace(0, 1, 65), np.linspace(0, 2 * math.pi, 4096, endpoint=False))
            p, _ = surface_points(c, s.ravel(), phi.ravel())
            own = 8 * e64 * (np.abs(p) + c.size)
            assert (p >= lo - own).all() and (p <= hi + own).all()
            chord = (1 - math.cos(math.pi / 4096)) * max(c.rb, c.ra) + 16 * e64 * (np.abs(lo) + c.size)
            assert (p.min(axis=0) - lo <= chord).all() and (hi - p.max(axis=0) <= chord).all()


# ---------------------------------------------------------------------------------------------------------
# Throughput


@njit(cache=False)
def _sphere_batch(origins, dirs, c, r, tmin, tmax, out_t):
    """The same loop as :func:`cone.cone_t_batch`, around :func:`ray_sphere_t`."""
    for i in range(out_t.shape[0]):
        o = (origins[i, 0], origins[i, 1], origins[i, 2])
        d = (dirs[i, 0], dirs[i, 1], dirs[i, 2])
        out_t[i] = ray_sphere_t(o, d, c, r, tmin, tmax)


def throughput(n: int = 1_000_000, rounds: int = 7, seed: int = 19) -> dict[str, tuple[float, float, float]]:
    """Mrays/s of :func:`cone.cone_t` (a truncated cone) and :func:`ray_sphere_t` (the sphere about its midpoint
    with radius max(ra, rb)) on the same n random rays, one thread, best of ``rounds`` interleaved rounds; per
    precision ``(cone Mrays/s, sphere Mrays/s, sphere time / cone time)``."""
    rng = np.random.default_rng(seed)
    c = Cone(np.array([0.1, -0.2, 0.3]), 1.0, np.array([0.4, 1.6, 0.2]), 0.5)
    m = (c.a + c.b) / 2
    o = m + 4 * unit(rng, n)
    d = m + 1.2 * unit(rng, n) - o
    out = {}
    # float32 last: test_geometry's test_sphere_float32_stays_float32 reads ray_sphere_t's last compiled signature
    for dt in (np.float64, np.float32):
        od, dd = np.ascontiguousarray(o, dt), np.ascontiguousarray(d, dt)
        row = c.cast(dt).row(dt)
        ctr = tuple(dt(x) for x in m)
        t = np.empty(n, dt)
        best_c = best_s = INF
        cone.cone_t_batch(od[:8], dd[:8], row, dt(0), dt(np.inf), t[:8])
        _sphere_batch(od[:8], dd[:8], ctr, dt(1.0), dt(0), dt(np.inf), t[:8])
        for _ in range(rounds):
            t0 = time.perf_counter()
            cone.cone_t_batch(od, dd, row, dt(0), dt(np.inf), t)
            t1 = time.perf_counter()
            _sphere_batch(od, dd, ctr, dt(1.0), dt(0), dt(np.inf), t)
            t2 = time.perf_counter()
            best_c, best_s = min(best_c, t1 - t0), min(best_s, t2 - t1)
        out[dt.__name__] = (n / best_c / 1e6, n / best_s / 1e6, best_s / best_c)
    return out


@pytest.mark.timing
def test_throughput_vs_sphere(capsys) -> None:
    """1 M random rays, one thread: the cone kernel's speed as a share of ray_sphere_t's on the same rays."""
    res = throughput()
    with capsys.disabled():
        for name, (mc, ms, ratio) in res.items():
            print(f"\ncone throughput {name}: cone {mc:.1f} Mrays/s, sphere {ms:.1f} Mrays/s, "
                  f"cone/sphere speed ×{ratio:.2f}")
    for _, _, ratio in res.values():
        assert ratio > 0.1  # a sanity floor: the cone is a few more dot products than a sphere, not 10×


def test_zz_report(capsys) -> None:
    """Print the measured figures of this run (every family that ran)."""
    with capsys.disabled():
        print("\ncone oracle: dtype, family, rays, crossings compared, rays in the band, worst ulp of T, worst plain "
              "ulp (cos ≥ 0.1), worst flip clearance/(εS), rays with a root on the second nappe, beyond a rim, "
              "nearest root ahead rejected")
        for (dt, fam), s in sorted(STATS.items()):
            print(f"  {dt:8s} {fam:30s} {s.rays:5d} {s.hits:5d} {s.band:4d} {s.worst_cond:7.2f} "
                  f"{s.worst_plain:7.2f} {s.worst_flip:9.2f} {s.mirror:4d} {s.outside:4d} {s.rejected_first:4d}")
        for k, v in TIMES.items():
            print(f"  {k}: {v:.3g}")
