"""Scene → POV-Ray 3.7 scene description language (SDL), plus the list of :class:`Deviation` s.

The converter writes only numbers and identifiers it generates itself (``rtb_tex0``, ``rtb_int0``): no
string from the scene file (name, description, material names) ever reaches the ``.pov`` text, so a scene
cannot inject SDL (``#include``, ``#system``, ``#fopen``...). Every number goes through :func:`num`, which
refuses non-finite values and writes ``repr`` (17 significant digits, POV-Ray parses doubles).

An open cylinder or cone (the scene's ``cylinder``/``cone``: no end caps) becomes POV-Ray's ``cylinder { base, apex,
r open }`` / ``cone { base, base_radius, apex, apex_radius open }`` (centres mirrored in z like every point;
POV-Ray flips the normal to face the ray as the lecture does, and with ``open`` draws no caps).

A mesh becomes one ``mesh2`` (``vertex_vectors`` mirrored in z like every point, ``face_indices`` in the
scene's vertex order: POV-Ray's left-handed mirror turns each triangle's winding with the world, and neither
its shading nor its interior stack reads the winding; ``normal_vectors`` only for a smooth mesh). A polygon
with ``normals`` becomes the ``smooth_triangle`` s of its canonical triangulation (:func:`smooth_patch`).
Per-triangle materials (the object-ID check's per-triangle pass) are a ``texture_list`` with one texture index
per face. A
transmissive mesh gets the material's ``interior`` and, when it is closed, an ``inside_vector``.

It emits only what the scene uses: no ``interior`` without refraction, no ``reflection`` block where kr = 0 or
max_depth = 1, no fade where a light has no attenuation. See :mod:`harness.engines.povray.adapter` for the mapping
table and the facts read from POV-Ray's source.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from harness.engines.base import Deviation
from harness.scene import Light, Material, Mesh, OpenCone, Plane, Polygon, Scene, Sphere
from harness.scene.triangulate import triangulate

ENGINE = "povray"

#: pigment transmit used for kt = 1: exactly representable in float32, so POV-Ray's opacity 1 − transmit is
#: exactly 2⁻²⁰ and ka, kd can still be compensated (transmission is short by 2⁻²⁰ ≈ 1e-6 relative).
KT_ONE = 1.0 - 2.0 ** -20
#: POV-Ray treats |ior_ratio − 1| < 1e-10 as "no interface" and then does not count the transmitted ray as a
#: new trace level (continued ray); ior = 1 is therefore written as 1 + 2⁻²⁰ (direction change ≈ 1e-6 rad).
IOR_ONE = 1.0 + 2.0 ** -20
#: fade_distance used for pure inverse-power attenuation, as a fraction of the nearest light–surface distance.
TINY_FADE = 1e-6
#: POV-Ray ignores every intersection nearer than MIN_ISECT_DEPTH = 1e-4 scene units (core/configcore.h), which
#: drops real hits, e.g. a ray reflected 1e-5 above a mirror/floor corner that meets the floor 4e-5 later. The
#: whole world (points, radii, plane offsets, fade distances) is therefore written scaled by a power of two
#: (exact in binary floating point; the lecture model is scale-invariant once fade distances scale too), so that
#: the world's extent is about WORLD_EXTENT, well inside POV's MAX_DISTANCE 1e7 (not with infinite planes).
WORLD_EXTENT = 1.0e4
MAX_WORLD_SCALE_LOG2 = 10
#: Relative tolerance under which an approximation counts as exact (float32 precision of POV-Ray's colours).
EXACT_REL = 1e-6


@dataclass(frozen=True)
class SdlConversion:
    text: str
    deviations: list[Deviation]


# ---------------------------------------------------------------------------------------------------------
# number formatting (the only way values enter the SDL)


def num(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write a non-finite number to POV-Ray SDL: {x!r}")
    if x == 0.0:
        return "0"
    return repr(x)


def vec(v: Sequence[float]) -> str:
    return "<" + ", ".join(num(c) for c in v) + ">"


def pov_point(p: Sequence[float]) -> tuple[float, float, float]:
    """Right-handed scene coordinates → POV-Ray's left-handed ones: mirror z."""
    return (float(p[0]), float(p[1]), -float(p[2]))


def world_scale(scene: Scene) -> float:
    """2^k (0 ≤ k ≤ 10) bringing the scene's finite extent (eye, look_at, lights, objects) near WORLD_EXTENT;
    1 when an infinite plane is present: POV-Ray also ignores hits farther than MAX_DISTANCE = 1e7, and scaling
    would move that cut-off towards the horizon of the plane (seen at an angle of ~height/1e7 unscaled)."""
    if any(isinstance(o, Plane) for o in scene.objects):
        return 1.0
    pts = [scene.camera.eye, scene.camera.look_at, *(li.position for li in scene.lights)]
    extent = 0.0
    for obj in scene.objects:
        if isinstance(obj, Sphere):
            extent = max(extent, max(abs(c) for c in obj.center) + obj.radius)
        elif isinstance(obj, Plane):
            pts.append(obj.point)
        elif isinstance(obj, Mesh):
            extent = max(extent, float(np.abs(obj.geometry.vertices).max()))
        elif isinstance(obj, OpenCone):
            r = max(obj.base_radius, obj.apex_radius)
            extent = max(extent, max(abs(c) for c in (*obj.base, *obj.apex)) + r)
        else:
            pts.extend(obj.vertices)
    extent = max([extent, *(abs(float(c)) for p in pts for c in p)])
    if extent <= 0.0:
        return 1.0
    k = math.floor(math.log2(WORLD_EXTENT / extent))
    return 2.0 ** max(0, min(MAX_WORLD_SCALE_LOG2, k))


# ---------------------------------------------------------------------------------------------------------
# small vector helpers


def _sub(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a: Sequence[float]) -> float:
    return math.sqrt(_dot(a, a))


def _unit(a: Sequence[float]) -> tuple[float, float, float]:
    n = _norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def _scale(a: Sequence[float], s: float) -> tuple[float, float, float]:
    return (a[0] * s, a[1] * s, a[2] * s)


def _point_segment_distance(p, a, b) -> float:
    ab = _sub(b, a)
    t = max(0.0, min(1.0, _dot(_sub(p, a), ab) / _dot(ab, ab)))
    return _norm(_sub(p, (a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2])))


def _point_in_polygon(p, poly: Polygon) -> bool:
    n = poly.normal
    ax = max(range(3), key=lambda k: abs(n[k]))
    i, j = [k for k in range(3) if k != ax]
    inside = False
    vs = poly.vertices
    for k in range(len(vs)):
        a, b = vs[k], vs[(k + 1) % len(vs)]
        if (a[j] > p[j]) != (b[j] > p[j]):
            xc = a[i] + (p[j] - a[j]) * (b[i] - a[i]) / (b[j] - a[j])
            if xc > p[i]:
                inside = not inside
    return inside


def mesh_distance(p: Sequence[float], mesh: Mesh) -> float:
    """The distance from ``p`` to the nearest triangle of ``mesh`` (numpy over all triangles: the foot of the
    perpendicular when it falls inside the triangle, else the nearest edge)."""
    v, t = mesh.geometry.vertices, mesh.geometry.triangles
    q = np.asarray(p, np.float64)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    h = ((q - a) * n).sum(axis=1)
    foot = q - h[:, None] * n
    inside = np.ones(len(t), bool)
    for e0, e1 in ((a, b), (b, c), (c, a)):
        inside &= (np.cross(e1 - e0, foot - e0) * n).sum(axis=1) >= 0.0
    best = np.where(inside, np.abs(h), np.inf)
    for e0, e1 in ((a, b), (b, c), (c, a)):
        d = e1 - e0
        s = np.clip(((q - e0) * d).sum(axis=1) / (d * d).sum(axis=1), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(q - (e0 + s[:, None] * d), axis=1))
    return float(best.min())


def cone_distance(p: Sequence[float], obj: OpenCone) -> float:
    """The distance from ``p`` to the open cone's lateral surface: in the plane of ``p`` and the axis the surface
    is the generator segment from ``(0, rb)`` to ``(h, ra)`` (axial, radial coordinates), so the distance is
    that of the point ``(s, ρ)`` to the segment."""
    h_vec = _sub(obj.apex, obj.base)
    h = _norm(h_vec)
    e = _scale(h_vec, 1.0 / h)
    q = _sub(p, obj.base)
    s = _dot(q, e)
    rho = _norm(_sub(q, _scale(e, s)))
    return _point_segment_distance((s, rho, 0.0), (0.0, obj.base_radius, 0.0), (h, obj.apex_radius, 0.0))


def min_distance(p: Sequence[float], obj: Sphere | Plane | Polygon | Mesh | OpenCone) -> float:
    """The distance from point ``p`` to the surface of ``obj`` (the nearest a lit point can be to a light)."""
    if isinstance(obj, Mesh):
        return mesh_distance(p, obj)
    if isinstance(obj, OpenCone):
        return cone_distance(p, obj)
    if isinstance(obj, Sphere):
        return abs(_norm(_sub(p, obj.center)) - obj.radius)
    if isinstance(obj, Plane):
        return abs(_dot(_sub(p, obj.point), obj.normal))
    n = obj.normal
    h = _dot(_sub(p, obj.vertices[0]), n)
    foot = _sub(p, _scale(n, h))
    if _point_in_polygon(foot, obj):
        return abs(h)
    vs = obj.vertices
    return min(_point_segment_distance(p, vs[k], vs[(k + 1) % len(vs)]) for k in range(len(vs)))


def max_distance(p: Sequence[float], scene: Scene) -> float:
    """An upper bound for light–surface distances that matter: finite objects' far side, or a generous
    multiple of the scene extent when an infinite plane is present."""
    far = 0.0
    for obj in scene.objects:
        if isinstance(obj, Sphere):
            far = max(far, _norm(_sub(p, obj.center)) + obj.radius)
        elif isinstance(obj, Polygon):
            far = max(far, max(_norm(_sub(p, v)) for v in obj.vertices))
        elif isinstance(obj, Mesh):
            far = max(far, float(np.linalg.norm(obj.geometry.vertices - np.asarray(p), axis=1).max()))
        elif isinstance(obj, OpenCone):
            far = max(far, _norm(_sub(p, obj.base)) + obj.base_radius, _norm(_sub(p, obj.apex)) + obj.apex_radius)
    if any(isinstance(o, Plane) for o in scene.objects):
        far = max(far, 4.0 * (_norm(_sub(p, scene.camera.eye)) + _norm(_sub(scene.camera.look_at,
                                                                             scene.camera.eye))))
    return max(far, 1e-9)


# ---------------------------------------------------------------------------------------------------------
# light attenuation


@dataclass(frozen=True)
class Fade:
    """POV-Ray ``I·scale · 2/(1 + (d/fade_distance)^fade_power)`` (no fade when ``power`` is None)."""

    scale: float
    distance: float | None = None
    power: float | None = None


def convert_attenuation(light: Light, scene: Scene, index: int) -> tuple[Fade, Deviation | None]:
    """Express ``min(1, 1/(c1 + c2 d + c3 d²))`` as a POV-Ray fade; a Deviation where it is not exact."""
    c1, c2, c3 = (float(c) for c in light.attenuation)
    p = light.position
    d_min = min(min_distance(p, o) for o in scene.objects)
    d_max = max_distance(p, scene)
    where = f"light[{index}]"

    def dev(why: str, effect: str, emulate: dict[str, object]) -> Deviation:
        return Deviation(feature="attenuation", engine=ENGINE, why=f"{where}: {why}", expected_effect=effect,
                         terms=("attenuation",), scope={"lights": [index]},
                         emulation=[{"light": index, "set": emulate}])

    if c2 == 0.0 and c3 == 0.0:
        if c1 <= 0.0:
            return Fade(1.0), dev("attenuation [0, 0, 0] (infinite 1/0) cannot be expressed",
                                  "POV-Ray renders the light unattenuated (f_att = 1)",
                                  {"attenuation": [1.0, 0.0, 0.0], "attenuation_law": "lecture"})
        return Fade(min(1.0, 1.0 / c1)), None
    if c2 != 0.0 and c3 != 0.0:
        return _fit_fade(c1, c2, c3, d_min, d_max, dev)
    ck, k = (c2, 1.0) if c2 != 0.0 else (c3, 2.0)
    # clamp min(1, ·) active where c1 + ck d^k < 1, i.e. d < d_clamp
    d_clamp = ((1.0 - c1) / ck) ** (1.0 / k) if c1 < 1.0 else 0.0
    if c1 > 0.0:
        fade = Fade(scale=1.0 / (2.0 * c1), distance=(c1 / ck) ** (1.0 / k), power=k)
    else:
        fd = TINY_FADE * max(d_min, 1e-6)
        fade = Fade(scale=1.0 / (2.0 * ck * fd ** k), distance=fd, power=k)
    if d_clamp > d_min * (1.0 + EXACT_REL):
        worst = 1.0 / (c1 + ck * d_min ** k) if d_min > 0 else math.inf
        return fade, dev(
            f"f_att = min(1, 1/({c1:g} + {ck:g}·d^{k:g})) clamps at 1 for d < {d_clamp:.4g}; POV-Ray's "
            "fade 2/(1 + (d/fade_distance)^fade_power) has no clamp",
            f"surfaces closer than {d_clamp:.4g} to the light (nearest {d_min:.4g}) are brighter in POV-Ray, "
            f"by up to ×{worst:.4g} in that light's diffuse and specular terms",
            # the lecture law without its clamp, from the scene's own coefficients (not from ``fade``: a wrong
            # fade mapping must not be copied into its own proof)
            {"attenuation_law": "unclamped"})
    return fade, None


def _fit_fade(c1, c2, c3, d_min, d_max, dev) -> tuple[Fade, Deviation]:
    """c1 + c2 d + c3 d² has two power terms: fit scale·2/(1 + (d/fd)^p) over [d_min, d_max] in log space."""
    lo = max(d_min, 1e-6 * d_max, 1e-9)
    ds = lo * (d_max / lo) ** (np.arange(64) / 63.0)
    log_t = np.log(np.minimum(1.0, 1.0 / (c1 + c2 * ds + c3 * ds * ds)))
    powers = 1.0 + np.arange(101) / 100.0
    dists = math.sqrt(lo * d_max) * 10.0 ** (np.arange(-60, 61) / 20.0)
    # log g for every (fade_power, fade_distance, d): g = 2/(1 + (d/fd)^p)
    log_g = np.log(2.0 / (1.0 + (ds[None, None, :] / dists[None, :, None]) ** powers[:, None, None]))
    log_s = (log_t - log_g).mean(axis=-1)  # best scale in log space: mean log ratio
    errs = np.abs(log_s[..., None] + log_g - log_t).max(axis=-1)
    pi, fi = np.unravel_index(int(np.argmin(errs)), errs.shape)  # first minimum, as the old loops
    best = (float(errs[pi, fi]), Fade(scale=math.exp(float(log_s[pi, fi])), distance=float(dists[fi]),
                                      power=float(powers[pi])))
    err, fade = best
    return fade, dev(
        f"f_att = min(1, 1/({c1:g} + {c2:g}·d + {c3:g}·d²)) has two distance terms; POV-Ray's fade "
        "2/(1 + (d/fade_distance)^fade_power) has one; fitted fade_power "
        f"{fade.power:.3g}, fade_distance {fade.distance:.4g} over d ∈ [{lo:.3g}, {d_max:.3g}]",
        f"that light's diffuse and specular terms differ by up to {100.0 * (math.exp(err) - 1.0):.3g} % "
        "(relative) over the scene's distances",
        {"attenuation_law": "povray-fade", "attenuation": [fade.scale, fade.distance, fade.power]})


# ---------------------------------------------------------------------------------------------------------
# refraction: where POV-Ray's interior stack agrees with the lecture model's "against the normal" rule


def _inside_sphere(p, s: Sphere) -> bool:
    return _norm(_sub(p, s.center)) < s.radius


def closed_solid(polys: Sequence[Polygon], eye: Sequence[float]) -> bool:
    """True when ``polys`` bound one closed solid with outward (right-hand rule) normals and ``eye`` outside:
    then POV-Ray's enter/leave alternation (one shared interior) equals the lecture's normal rule."""
    edges: dict[tuple, int] = {}
    for poly in polys:
        vs = poly.vertices
        for k in range(len(vs)):
            a, b = tuple(vs[k]), tuple(vs[(k + 1) % len(vs)])
            edges[(a, b)] = edges.get((a, b), 0) + 1
    # every directed edge used once and its reverse once: closed and consistently oriented
    if any(c != 1 or edges.get((b, a), 0) != 1 for (a, b), c in edges.items()):
        return False
    volume = sum(_dot(p.vertices[0], _newell(p.vertices)) for p in polys) / 6.0
    if volume <= 0.0:
        return False
    # eye outside: parity of crossings along an arbitrary direction
    d = _unit((0.5772156649, 0.7071067812, 0.4142135624))
    crossings = 0
    for poly in polys:
        n = poly.normal
        den = _dot(n, d)
        if abs(den) < 1e-12:
            continue
        t = _dot(_sub(poly.vertices[0], eye), n) / den
        if t > 0 and _point_in_polygon((eye[0] + t * d[0], eye[1] + t * d[1], eye[2] + t * d[2]), poly):
            crossings += 1
    return crossings % 2 == 0


def closed_mesh(mesh: Mesh, eye: Sequence[float]) -> bool:
    """:func:`closed_solid` for a mesh, in numpy: every directed edge once and its reverse once, positive
    volume (outward normals), ``eye`` outside (parity of the triangles a ray from it crosses)."""
    v, t = mesh.geometry.vertices, mesh.geometry.triangles
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]).astype(np.int64)
    key, rev = e[:, 0] * len(v) + e[:, 1], e[:, 1] * len(v) + e[:, 0]
    uniq = np.unique(key)
    if len(uniq) != len(key) or not np.isin(rev, uniq).all():
        return False
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() <= 0.0:
        return False
    d = np.asarray(_unit((0.5772156649, 0.7071067812, 0.4142135624)))
    o = np.asarray(eye, np.float64)
    e1, e2 = b - a, c - a
    pv = np.cross(d, e2)
    det = (e1 * pv).sum(axis=1)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s_ = o - a
    u = (s_ * pv).sum(axis=1) * inv
    qv = np.cross(s_, e1)
    w = (qv @ d) * inv
    tt = (qv * e2).sum(axis=1) * inv
    hits = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (tt > 0)
    return int(hits.sum()) % 2 == 0


def _newell(vs: Sequence[Sequence[float]]) -> tuple[float, float, float]:
    nx = ny = nz = 0.0
    for i, a in enumerate(vs):
        b = vs[(i + 1) % len(vs)]
        nx += (a[1] - b[1]) * (a[2] + b[2])
        ny += (a[2] - b[2]) * (a[0] + b[0])
        nz += (a[0] - b[0]) * (a[1] + b[1])
    return (nx, ny, nz)


def refraction_deviations(scene: Scene, depth: int) -> list[Deviation]:
    """Where POV-Ray's interior stack (one interior per object; transmissive polygons of one material share
    one, see :func:`convert`) disagrees with the lecture's "entering = against the geometric normal" rule.

    Total internal reflection needs no deviation: POV-Ray 3.7 (trace.cpp ``ComputeLightedTexture`` /
    ``TraceRefractionRay``) replaces the transmitted ray by the mirror ray, adds it unfiltered (weight 1) and
    skips the finish's ``reflection`` at that hit, which is exactly the team's TIR rule (docs/TEAM.md)."""
    out: list[Deviation] = []
    if depth <= 1 or not any(scene.materials[o.material].kt > 0 for o in scene.objects):
        return out
    # Neither deviation can be emulated (the reference tracer has no interior stack): they excuse nothing and
    # are reported as probable causes when a cell fails.
    trans = [o for o in scene.objects if scene.materials[o.material].kt > 0]
    bending = [o for o in trans if scene.materials[o.material].ior != 1.0]
    eye = scene.camera.eye
    single_plane = len(trans) == 1 and isinstance(trans[0], Plane) and \
        _dot(_sub(eye, trans[0].point), trans[0].normal) > 0
    open_sets = []
    if not single_plane:
        for name in sorted({o.material for o in bending if not isinstance(o, Sphere | Mesh)}):
            group = [o for o in bending if o.material == name and not isinstance(o, Sphere | Mesh)]
            if not (all(isinstance(o, Polygon) for o in group) and closed_solid(group, eye)):  # type: ignore[arg-type]
                open_sets.append(name)
        for o in bending:  # a mesh is one POV-Ray object with its own interior
            if isinstance(o, Mesh) and not closed_mesh(o, eye) and o.material not in open_sets:
                open_sets.append(o.material)
    if open_sets:
        out.append(Deviation(
            feature="refraction-interface", engine=ENGINE,
            why="POV-Ray decides entering/leaving from its per-ray stack of interiors, not from the "
                f"geometric normal; the transmissive planes/polygons/open cylinders or cones of material(s) "
                f"{', '.join(open_sets)} do not bound one closed, outward-oriented solid with the camera "
                "outside (an open cylinder or cone bounds none: a ray through its open end enters no wall), "
                "so the rules differ",
            expected_effect="refracted rays through those surfaces bend differently",
            terms=("refraction",), scope={"materials": open_sets}))
    nested = nested_transmissive(scene)
    if nested:
        objs = sorted({k for pair in nested for k in pair})
        out.append(Deviation(
            feature="refraction-nested", engine=ENGINE,
            why="overlapping or nested transmissive objects (objects "
                + ", ".join(f"{a} and {b}" for a, b in nested)
                + "): POV-Ray uses the ratio of the two interiors' iors at an inner interface, the lecture "
                  "model 1/ior or ior",
            expected_effect="refraction inside the overlap differs", terms=("refraction",),
            scope={"objects": objs}))
    return out


# A transmissive solid as POV-Ray's interior stack sees it: ("sphere", centre, radius), ("half", point,
# normal) — a plane's inside is the side its normal points away from — or ("box", lo, hi), the bounding box
# of the polygons of one material (one union, one interior; conservative: a box overlap may be a near miss).
_Solid = tuple[str, tuple[float, ...], object, list[int], float]


def _solids(scene: Scene) -> list[_Solid]:
    out: list[_Solid] = []
    groups: dict[str, list[int]] = {}
    for k, o in enumerate(scene.objects):
        m = scene.materials[o.material]
        if m.kt <= 0:
            continue
        if isinstance(o, Sphere):
            out.append(("sphere", tuple(o.center), o.radius, [k], m.ior))
        elif isinstance(o, Plane):
            out.append(("half", tuple(o.point), tuple(_unit(o.normal)), [k], m.ior))
        elif isinstance(o, Mesh):
            lo_, hi_ = o.geometry.bounds()
            out.append(("box", tuple(lo_.tolist()), tuple(hi_.tolist()), [k], m.ior))
        elif isinstance(o, OpenCone):  # POV-Ray's interior of an open cone is its (capless) volume: box it
            r = max(o.base_radius, o.apex_radius)
            lo = tuple(min(o.base[a], o.apex[a]) - r for a in range(3))
            hi = tuple(max(o.base[a], o.apex[a]) + r for a in range(3))
            out.append(("box", lo, hi, [k], m.ior))
        else:
            groups.setdefault(o.material, []).append(k)
    for name, ks in groups.items():
        vs = [v for k in ks for v in scene.objects[k].vertices]  # type: ignore[union-attr]
        lo = tuple(min(v[a] for v in vs) for a in range(3))
        hi = tuple(max(v[a] for v in vs) for a in range(3))
        out.append(("box", lo, hi, ks, scene.materials[name].ior))
    return out


def _box_corners(lo, hi) -> list[tuple[float, float, float]]:
    return [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]


def _overlap(a: _Solid, b: _Solid) -> bool:
    """Whether two solids' volumes may intersect (exact for spheres and half-spaces, by boxes otherwise)."""
    if a[0] > b[0]:  # order: box < half < sphere
        a, b = b, a
    ka, kb = a[0], b[0]
    if ka == kb == "sphere":
        return _norm(_sub(a[1], b[1])) < a[2] + b[2]  # type: ignore[operator]
    if ka == "half" and kb == "sphere":
        return _dot(_sub(b[1], a[1]), a[2]) < b[2]  # type: ignore[arg-type,operator]
    if ka == kb == "half":
        return True  # two half-spaces are disjoint only when exactly opposite and apart: not worth a case
    if ka == "box" and kb == "sphere":
        c, r = b[1], b[2]
        q = tuple(min(max(c[i], a[1][i]), a[2][i]) for i in range(3))  # type: ignore[index]
        return _norm(_sub(c, q)) < r  # type: ignore[operator]
    if ka == "box" and kb == "half":
        return any(_dot(_sub(p, b[1]), b[2]) < 0.0 for p in _box_corners(a[1], a[2]))  # type: ignore[arg-type]
    # box, box
    return all(a[1][i] < b[2][i] and b[1][i] < a[2][i] for i in range(3))  # type: ignore[index]


def nested_transmissive(scene: Scene) -> list[tuple[int, int]]:
    """Pairs of object indices (the first object of each solid) of transmissive solids whose volumes overlap
    or nest, at least one of them bending light (ior ≠ 1): spheres, planes (half-spaces) and each
    material's polygons (one interior, bounded by their box). There POV-Ray refracts by the ratio of the two
    interiors' iors."""
    solids = _solids(scene)
    pairs = []
    for i, a in enumerate(solids):
        for b in solids[i + 1:]:
            if (a[4] != 1.0 or b[4] != 1.0) and _overlap(a, b):
                pairs.append((a[3][0], b[3][0]))
    return pairs


# ---------------------------------------------------------------------------------------------------------
# the conversion


def ray_attenuation_deviation(scene: Scene) -> Deviation:
    """``[scene] ray_attenuation`` has no exact POV-Ray mapping: POV's ``fog`` (and media) attenuate
    exponentially, ``exp(−d/distance)``, and the primary ray too, where the lecture line is the rational
    ``min(1, 1/(c1 + c2 d + c3 d²))`` on reflected and refracted rays only. The converter writes nothing for it,
    so POV-Ray renders the scene as if the setting were off; the reference renders exactly that image when
    given the scene without ``ray_attenuation`` (the emulation a proof can render)."""
    used = scene.used_materials()
    terms = tuple(t for t, on in (("reflection", any(m.kr > 0 for m in used) or any(m.kt > 0 for m in used)),
                                  ("refraction", any(m.kt > 0 for m in used))) if on)
    c1, c2, c3 = scene.ray_attenuation or (1.0, 0.0, 0.0)
    return Deviation(
        feature="ray-attenuation", engine=ENGINE,
        why=(f"scene.ray_attenuation = [{c1:g}, {c2:g}, {c3:g}]: POV-Ray 3.7 has no rational distance "
             "attenuation of reflected/refracted rays (its fog is exponential and also dims the primary ray), "
             "so the setting is not converted: POV-Ray renders the scene without it"),
        expected_effect=("reflections and refractions brighter than the lecture model's by 1/w(d) per "
                         "secondary segment (rays that escape show the background instead of w(∞)·background)"),
        terms=terms, scope={"scene": ["ray_attenuation"]},
        emulation=[{"scene": {"remove": ["ray_attenuation"]}}])


def _camera_block(scene: Scene, ws: float = 1.0) -> str:
    cam = scene.camera
    eye = cam.eye
    w = _unit(_sub(cam.look_at, eye))
    u = _unit(_cross(w, cam.up))
    v = _cross(u, w)
    th = math.tan(math.radians(cam.fov) / 2.0)
    aspect = cam.width / cam.height
    # POV-Ray: dir = direction + x0·right + y0·up with x0, y0 ∈ [−½, ½] at pixel centres (tracepixel.cpp).
    # The lecture: w + x·u + y·v, x = 2·x0·tan·W/H, y = 2·y0·tan → right = 2·tan·(W/H)·u, up = 2·tan·v.
    right = _scale(u, 2.0 * th * aspect)
    up = _scale(v, 2.0 * th)
    return ("camera {\n  perspective\n"
            f"  location {vec(_scale(pov_point(eye), ws))}\n"
            f"  direction {vec(pov_point(w))}\n"
            f"  right {vec(pov_point(right))}\n"
            f"  up {vec(pov_point(up))}\n}}\n")


def _texture(m: Material, with_reflection: bool) -> str:
    kt = KT_ONE if m.kt >= 1.0 else m.kt
    opacity = 1.0 - kt  # POV-Ray scales ambient and diffuse by 1 − filter − transmit
    pigment = f"rgbt {vec((*m.color, kt))}" if m.kt > 0 else f"rgb {vec(m.color)}"
    finish = [f"ambient {num(m.ka / opacity)}", f"diffuse {num(m.kd / opacity)}"]
    if m.ks > 0:
        rough = 1e12 if m.n <= 0 else 1.0 / m.n
        finish.append(f"specular {num(m.ks)} roughness {num(rough)}")
    else:
        finish.append("specular 0")
    finish.append("emission 0")
    if with_reflection and m.kr > 0:
        finish.append(f"reflection {{ {num(m.kr)} }}")
    return f"texture {{ pigment {{ {pigment} }} finish {{ {' '.join(finish)} }} }}"


def mesh2(obj: Mesh, ws: float, ids: dict[str, int], mods: str, closed: bool = False) -> str:
    """A ``mesh2`` of ``obj`` (module doc): vertices scaled by ``ws`` and mirrored in z, faces in vertex order,
    a ``texture_list`` when its triangles have their own materials, ``inside_vector`` when ``closed``."""
    g = obj.geometry
    v = g.vertices * np.array([ws, ws, -ws])
    out = [f"mesh2 {{  // {g.triangle_count} triangles, {g.digest[:19]}",
           f"  vertex_vectors {{ {g.vertex_count},",
           ",\n".join(f"    <{num(x)}, {num(y)}, {num(z)}>" for x, y, z in v.tolist()), "  }"]
    if g.vertex_normals is not None:  # smooth: unit normals mirrored in z like the points (mesh2 normalises
        # them again; its normal_indices default to face_indices when the counts match: parse.cpp Parse_Mesh2)
        vn = g.vertex_normals / np.linalg.norm(g.vertex_normals, axis=1, keepdims=True) * np.array([1.0, 1.0, -1.0])
        out += [f"  normal_vectors {{ {g.vertex_count},",
                ",\n".join(f"    <{num(x)}, {num(y)}, {num(z)}>" for x, y, z in vn.tolist()), "  }"]
    faces = g.triangles.tolist()
    if obj.triangle_materials is not None:
        names = list(dict.fromkeys(obj.triangle_materials))
        slot = {n: i for i, n in enumerate(names)}
        out.append(f"  texture_list {{ {len(names)}, " + " ".join(f"texture {{ rtb_tex{ids[n]} }}" for n in names)
                   + " }")
        out += [f"  face_indices {{ {g.triangle_count},",
                ",\n".join(f"    <{a}, {b}, {c}>, {slot[m]}" for (a, b, c), m in
                           zip(faces, obj.triangle_materials, strict=True)), "  }"]
    else:
        out += [f"  face_indices {{ {g.triangle_count},",
                ",\n".join(f"    <{a}, {b}, {c}>" for a, b, c in faces), "  }"]
    if closed:
        out.append("  inside_vector <0.5772156649, 0.7071067812, 0.4142135624>")
    out.append(f"  {mods}\n}}")
    return "\n".join(out)


def unit_normals(poly: Polygon) -> list[tuple[float, float, float]]:
    """The polygon's vertex normals normalised in float64 (README "Smooth patches": every engine normalises
    them itself; POV-Ray's parser would too, so this is not what keeps POV-Ray right, only explicit)."""
    assert poly.normals is not None
    return [_unit(n) for n in poly.normals]


def straddles(normals: Sequence[Sequence[float]], face: Sequence[float]) -> bool:
    """Whether a ``smooth_triangle`` with these unit vertex normals and face normal would be dropped by
    POV-Ray 3.7: triangle.cpp Compute_Smooth_Triangle flags it DEGENERATE unless the three dots with the face
    normal are all > 0 or all < 0 ("Degenerate if smooth normals are more than 90 from actual normal")."""
    dots = [_dot(n, face) for n in normals]
    return not (all(x > 0.0 for x in dots) or all(x < 0.0 for x in dots))


def smooth_patch(poly: Polygon, ws: float) -> str:
    """A polygon with normals as the ``smooth_triangle`` s of its canonical triangulation (README "Smooth
    patches"): points scaled by ``ws`` and mirrored in z, unit normals mirrored in z (a normal of a mirrored
    surface is mirrored the same way: the mirror is its own inverse transpose). A triangle POV-Ray would drop
    (:func:`straddles`) goes into a ``mesh { }`` instead, which has no such test (float32 there)."""
    pts = [_scale(pov_point(v), ws) for v in poly.vertices]
    nrm = [pov_point(n) for n in unit_normals(poly)]
    kept, meshed = [], []
    for a, b, c in triangulate(poly):
        face = _cross(_sub(pts[b], pts[a]), _sub(pts[c], pts[a]))
        tri = (f"smooth_triangle {{ {vec(pts[a])}, {vec(nrm[a])}, {vec(pts[b])}, {vec(nrm[b])}, "
               f"{vec(pts[c])}, {vec(nrm[c])} }}")
        (meshed if straddles((nrm[a], nrm[b], nrm[c]), face) else kept).append("  " + tri)
    if meshed:
        kept.append("  mesh {  // vertex normals straddle the face: smooth_triangle would drop these\n  "
                    + "\n  ".join(meshed) + "\n  }")
    return "\n".join(kept)


def open_cone(obj: OpenCone, ws: float, mods: str) -> str:
    """POV-Ray's ``cylinder { base, apex, r open }`` (equal radii) or ``cone { base, rb, apex, ra open }``:
    centres scaled by ``ws`` and mirrored in z, radii scaled by ``ws``; ``open``: no end caps, as the scene's."""
    b = vec(_scale(pov_point(obj.base), ws))
    a = vec(_scale(pov_point(obj.apex), ws))
    if obj.base_radius == obj.apex_radius:
        return f"cylinder {{ {b}, {a}, {num(obj.base_radius * ws)} open {mods} }}"
    return f"cone {{ {b}, {num(obj.base_radius * ws)}, {a}, {num(obj.apex_radius * ws)} open {mods} }}"


def convert(scene: Scene, max_depth: int | None = None, extra_sdl: str = "") -> SdlConversion:
    """Scene → POV-Ray SDL text and the deviations. ``max_depth`` overrides the scene's (max_trace_level);
    ``extra_sdl`` is appended verbatim (tests only: it is code, never scene data)."""
    depth = int(max_depth if max_depth is not None else scene.max_depth)
    deviations: list[Deviation] = []
    lines = ["// generated by rtbench (harness/engines/povray/converter.py)", "#version 3.7;", ""]
    lines.append("global_settings {\n  assumed_gamma 1.0\n"
                 f"  max_trace_level {depth}\n  adc_bailout 0\n"
                 f"  ambient_light rgb {vec(scene.ambient)}\n}}\n")
    lines.append(f"background {{ rgb {vec(scene.background)} }}\n")
    ws = world_scale(scene)
    lines.append(f"// world scaled by {num(ws)} (POV-Ray ignores hits nearer than 1e-4)")
    lines.append(_camera_block(scene, ws))

    for i, light in enumerate(scene.lights):
        fade, dev = convert_attenuation(light, scene, i)
        if dev is not None:
            deviations.append(dev)
        body = [f"  {vec(_scale(pov_point(light.position), ws))}",
                f"  color rgb {vec(_scale(light.intensity, fade.scale))}"]
        if fade.power is not None:
            body.append(f"  fade_distance {num(fade.distance * ws)} fade_power {num(fade.power)}")
        lines.append("light_source {\n" + "\n".join(body) + "\n}\n")

    used = scene.used_materials()
    ids = {m.name: k for k, m in enumerate(used)}
    refr = depth > 1 and any(m.kt > 0 for m in used)
    refl = depth > 1
    for m in used:
        k = ids[m.name]
        lines.append(f"#declare rtb_tex{k} = {_texture(m, refl)};")
        if refr and m.kt > 0:
            ior = IOR_ONE if m.ior == 1.0 else m.ior
            lines.append(f"#declare rtb_int{k} = interior {{ ior {num(ior)} }};")
    lines.append("")

    # Transmissive polygons of one material go into one union with one interior: POV-Ray's interior stack then
    # sees a closed polygon solid as one object (enter at the first face, leave at the second).
    grouped: dict[int, list[str]] = {}
    smooth: dict[int, list[str]] = {}
    for obj in scene.objects:
        m = scene.materials[obj.material]
        k = ids[m.name]
        glass = refr and m.kt > 0
        mods = f"texture {{ rtb_tex{k} }}" + (f" interior {{ rtb_int{k} }}" if glass else "")
        if isinstance(obj, Sphere):
            lines.append(f"sphere {{ {vec(_scale(pov_point(obj.center), ws))}, {num(obj.radius * ws)} {mods} }}")
        elif isinstance(obj, Plane):
            n = pov_point(obj.normal)
            d = _dot(obj.normal, obj.point)
            lines.append(f"plane {{ {vec(n)}, {num(d * ws)} {mods} }}")
        elif isinstance(obj, Mesh):
            lines.append(mesh2(obj, ws, ids, mods, closed=glass and closed_mesh(obj, scene.camera.eye)))
        elif isinstance(obj, OpenCone):
            lines.append(open_cone(obj, ws, mods))
        elif obj.normals is not None:
            patch = smooth_patch(obj, ws)
            (grouped if glass else smooth).setdefault(k, []).append(patch)
        else:
            # closed: the first point repeated
            pts = [vec(_scale(pov_point(v), ws)) for v in (*obj.vertices, obj.vertices[0])]
            if glass:
                grouped.setdefault(k, []).append(f"  polygon {{ {len(pts)}, " + ", ".join(pts) + " }")
            else:
                lines.append(f"polygon {{ {len(pts)}, " + ", ".join(pts) + f" {mods} }}")
    for k, patches in smooth.items():  # the opaque smooth patches of one material: one union, one texture
        lines.append("union {\n" + "\n".join(patches) + f"\n  texture {{ rtb_tex{k} }}\n}}")
    for k, polys in grouped.items():
        lines.append("union {\n" + "\n".join(polys)
                     + f"\n  texture {{ rtb_tex{k} }} interior {{ rtb_int{k} }}\n}}")

    deviations.extend(refraction_deviations(scene, depth))
    if scene.ray_attenuation is not None and depth > 1 and scene.uses_ray_attenuation:
        deviations.append(ray_attenuation_deviation(scene))
    if extra_sdl:
        lines.append("")
        lines.append(extra_sdl)
    return SdlConversion(text="\n".join(lines) + "\n", deviations=deviations)
