"""One pixel of the reference tracer, explained: its Whitted ray tree, term by term, in plain Python.

    I = I_a ka O_d + Σ_i S_i f_att,i I_p,i [kd O_d (N·L_i) + ks (N·H_i)^n] + kr I_r + kt I_t

:func:`trace_pixel` walks the same tree as the render kernel (:mod:`.whitted`) for one pixel and records every
step: for each ray its generation, kind, weight and (with ``[scene] ray_attenuation``) its ``w(d)``; at each
hit the object, ``t``, the point, the geometric and the shading normal, entering or leaving; per light
``N·L``, ``N·H``, ``S_i`` with the blockers its shadow segment crosses, ``f_att`` and its distance, the diffuse
and specular terms; then ``kr·I_r``, ``kt·I_t`` or the total-internal-reflection ray, and the totals. With
``samples = n`` the pixel is the mean of its n×n sub-pixel rays, each traced.

**Same numerics as the kernel** (tests/reference_tracer/test_pixel_trace.py: equal to ``api.render``'s pixel):

* the scene queries are the kernel's own: :func:`~.scene_query.closest_hit`, :func:`~.scene_query.any_hit`
  and :func:`~.scene_query.transmittance`, compiled, called from Python through one-line compiled entry points
  (:func:`closest_hit_entry`, …: the queries are device functions, with no Python entry point of their own;
  the first call per precision compiles them, then numba's disk cache has them);
* every per-ray helper (:mod:`.vecmath`, :mod:`.shading`, :mod:`.offset`, :func:`~.camera.primary_direction`)
  runs as plain Python through :func:`plain`: the helper's own source (``py_func``), with the numba functions
  it calls made plain in turn and ``math.sqrt`` typed as numba types it (float32 in, float32 out). All values
  are numpy scalars of the working precision, so each operation rounds as the compiled kernel's does;
* the tree walk, :func:`surface_point` and :func:`direct_light` re-state :mod:`.whitted`'s in the same order
  of operations, and the pixel sums ``w·(local terms)`` over the rays in the kernel's order (depth-first, the
  mirror ray's subtree before the refracted ray's), then over the sub-pixel samples.

The blockers of a shadow segment are found by walking it with :func:`~.scene_query.closest_hit` from crossing
to crossing (the same ray, the lower bound moved to each crossing and that primitive excluded as the kernel
excludes the primitive a ray leaves); ``S_i`` itself is always the kernel's value.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numba import njit
from numba.core.registry import CPUDispatcher

from reference_tracer import camera, cone, offset, shading, smooth, vecmath
from reference_tracer.camera import camera_array
from reference_tracer.offset import OFFSET_MODES
from reference_tracer.pack import (
    CONE,
    M_IOR,
    M_KA,
    M_KD,
    M_KR,
    M_KS,
    M_KT,
    M_N,
    PLANE,
    SPHERE,
    PackedScene,
    pack_scene,
    prim_object,
)
from reference_tracer.precision import JIT_OPTIONS, dtype_of, lit
from reference_tracer.scene_query import any_hit, closest_hit, transmittance


@njit(**JIT_OPTIONS)
def closest_hit_entry(ps: PackedScene, o: Vec, d: Vec, tmin: float, tmax: float, self_obj: int,
                      self_inward: bool, textbook: bool) -> tuple[float, int]:
    """:func:`~.scene_query.closest_hit`, callable from Python."""
    return closest_hit(ps, o, d, tmin, tmax, self_obj, self_inward, textbook)


@njit(**JIT_OPTIONS)
def any_hit_entry(ps: PackedScene, o: Vec, d: Vec, tmin: float, tmax: float, self_obj: int, self_inward: bool,
                  textbook: bool) -> bool:
    """:func:`~.scene_query.any_hit`, callable from Python."""
    return any_hit(ps, o, d, tmin, tmax, self_obj, self_inward, textbook)


@njit(**JIT_OPTIONS)
def transmittance_entry(ps: PackedScene, o: Vec, d: Vec, tmin: float, tmax: float, self_obj: int,
                        self_inward: bool, textbook: bool) -> float:
    """:func:`~.scene_query.transmittance`, callable from Python."""
    return transmittance(ps, o, d, tmin, tmax, self_obj, self_inward, textbook)


QUADRATICS = ("robust", "textbook")
#: More crossings than this on one shadow segment are not listed (S_i is still the kernel's).
MAX_LISTED_BLOCKERS = 64

# ---------------------------------------------------------------------------------------------------------
# The kernels' helpers as plain Python

#: ``math`` as numba types it: ``sqrt`` keeps the float type of its argument (numpy's ``sqrt`` of a numpy
#: scalar; Python's ``math.sqrt`` would return a float64 from a float32) and gives NaN for a negative
#: argument (numba's numpy error model), not ValueError.
_NUMBA_MATH = types.SimpleNamespace(**{k: getattr(math, k) for k in dir(math) if not k.startswith("_")})
_NUMBA_MATH.sqrt = np.sqrt
_plain: dict[Any, Callable[..., Any]] = {}


def plain(fn: Any) -> Callable[..., Any]:
    """The numba function ``fn`` as plain Python: its own source (``py_func``) with the numba functions it calls
    replaced by their plain versions and ``math`` by :data:`_NUMBA_MATH` (memoised)."""
    if fn in _plain:
        return _plain[fn]
    py = fn.py_func
    g = dict(py.__globals__)
    f = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    _plain[fn] = f
    for name in py.__code__.co_names:
        value = g.get(name)
        if isinstance(value, CPUDispatcher):
            g[name] = plain(value)
        elif value is math:
            g[name] = _NUMBA_MATH
    return f


dot = plain(vecmath.dot)
sub = plain(vecmath.sub)
madd = plain(vecmath.madd)
scale = plain(vecmath.scale)
neg = plain(vecmath.neg)
length = plain(vecmath.length)
normalize = plain(vecmath.normalize)
f_att = plain(shading.f_att)
facing_normal = plain(shading.facing_normal)
specular_term = plain(shading.specular_term)
reflect = plain(shading.reflect)
refract = plain(shading.refract)
smooth_normal = plain(smooth.smooth_normal)
reproject_sphere = plain(offset.reproject_sphere)
reproject_plane = plain(offset.reproject_plane)
reproject_cone = plain(cone.reproject_cone)
cone_normal = plain(cone.cone_normal)
frame_of_row = plain(cone.frame_of_row)
point_error = plain(offset.point_error)
offset_ray_origin = plain(offset.offset_ray_origin)
shadow_tmax = plain(offset.shadow_tmax)
primary_direction = plain(camera.primary_direction)

# ---------------------------------------------------------------------------------------------------------
# The record

Vec = tuple[float, float, float]


@dataclass
class Blocker:
    """One surface crossing of a shadow segment: the object, its ``t`` along the shadow ray, its ``kt``."""

    object: int
    material: str
    t: float
    kt: float
    entering: bool


@dataclass
class LightTerm:
    """Light ``index`` at a hit: ``S_i f_att,i I_p,i [kd O_d (N·L_i) + ks (N·H_i)^n]``; ``skipped`` says why a
    light adds nothing before its shadow ray (``I_p = 0``, ``N·L ≤ 0``), ``blocked`` when ``S_i = 0``."""

    index: int
    position: Vec
    intensity: Vec
    distance: float
    l_dir: Vec
    n_dot_l: float
    skipped: str | None = None
    n_dot_h: float | None = None
    shadow_origin: Vec | None = None
    shadow_dir: Vec | None = None
    shadow_tmin: float | None = None
    shadow_tmax: float | None = None
    s: float | None = None
    blockers: list[Blocker] = field(default_factory=list)
    blocked: bool = False
    f_att: float | None = None
    diffuse: float | None = None  # kd (N·L): times O_d per channel
    specular: float | None = None  # ks (N·H)^n
    contribution: Vec | None = None  # S f_att I_p [kd O_d (N·L) + ks (N·H)^n]


@dataclass
class Hit:
    """The closest hit of a ray: object index (file order), type, material, ``t``, point, normals; for a mesh
    (kind "mesh") ``triangle`` is the index of the triangle hit in the mesh's ``triangles`` (else None)."""

    object: int
    kind: str
    material: str
    t: float
    point: Vec
    n_geo: Vec
    n_shading: Vec
    entering: bool
    point_error: float
    triangle: int | None = None


@dataclass
class RayNode:
    """One ray of the tree. ``kind``: primary | reflected | refracted | tir (the mirror ray of weight 1 that
    replaces kr·I_r + kt·I_t under total internal reflection). ``weight`` is the ray's weight in the pixel
    (the product of the k's above it, times ``attenuation`` when the scene sets ray_attenuation);
    ``radiance`` = what the ray returns, ``local + Σ children's terms``; ``term`` = the ray's share in its
    parent, ``k · attenuation · radiance`` (k = kr, kt or 1)."""

    generation: int
    kind: str
    origin: Vec
    direction: Vec
    tmin: float
    k: float
    weight: float
    attenuation: float | None = None
    attenuation_distance: float | None = None
    hit: Hit | None = None
    background: Vec | None = None
    ambient: Vec | None = None  # I_a ka O_d
    lights: list[LightTerm] = field(default_factory=list)
    direct: Vec | None = None  # Σ_i of the light contributions
    local: Vec | None = None
    tir: bool = False
    depth_limited: bool = False
    children: list[RayNode] = field(default_factory=list)
    radiance: Vec = (0.0, 0.0, 0.0)
    term: Vec = (0.0, 0.0, 0.0)


@dataclass
class Sample:
    """One sub-pixel ray: its image point ``(fx, fy)`` (pixel units, row 0 top), its tree, its radiance."""

    fx: float
    fy: float
    root: RayNode
    radiance: Vec


@dataclass
class PixelTrace:
    """The pixel ``(x, y)``: ``value`` (what the kernel writes: the mean of the samples' radiances), the
    samples' trees, the ray counts by kind and the settings traced with."""

    x: int
    y: int
    width: int
    height: int
    value: Vec
    samples: list[Sample]
    rays: dict[str, int]
    settings: dict[str, Any]
    objects: list[dict[str, Any]]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (plain floats; non-finite numbers as strings "inf", "-inf", "nan")."""
        return _jsonable(asdict(self))


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else str(v)
    return x


# ---------------------------------------------------------------------------------------------------------
# The walk


@dataclass
class _Context:
    ps: PackedScene
    max_depth: int
    fixed: bool
    eps: Any
    textbook: bool
    material_names: list[str]
    rays: dict[str, int]
    object_types: list[str]  # the scene dict's "type" of each object (a cylinder packs as a cone)


def _vec(v: Any) -> Vec:
    return (v[0], v[1], v[2])


def _material(ps: PackedScene, prim: int) -> int:
    """:func:`.scene_query.prim_material`: the material row of primitive ``prim``."""
    return int(ps.tri_mat[prim - ps.tri_base]) if prim >= ps.tri_base else int(ps.obj_mat[prim])


def surface_point(ps: PackedScene, obj: int, o: Vec, d: Vec, t: Any, reproject: bool) -> tuple[Vec, Vec, Any]:
    """:func:`.whitted.surface_point`: hit point (re-projected onto the surface when ``reproject``), unit
    geometric normal, the point's error bound."""
    p = madd(o, d, t)
    if obj >= ps.tri_base:
        k = obj - ps.tri_base
        q = _vec(ps.tri_verts[ps.tri_index[k, 0]])
        n = _vec(ps.tri_normal[k])
        if reproject:
            p = reproject_plane(p, q, n)
        return p, n, point_error(p, ps.obj_scale[ps.tri_obj[k]])
    kind = ps.obj_type[obj]
    idx = ps.obj_index[obj]
    if kind == SPHERE:
        c = _vec(ps.spheres[idx])
        r = ps.spheres[idx, 3]
        if reproject:
            p = reproject_sphere(p, c, r)
        n = normalize(sub(p, c))
    elif kind == PLANE:
        q = _vec(ps.planes[idx])
        n = (ps.planes[idx, 3], ps.planes[idx, 4], ps.planes[idx, 5])
        if reproject:
            p = reproject_plane(p, q, n)
    elif kind == CONE:
        fr = frame_of_row(ps.cones[idx])
        if reproject:
            p = reproject_cone(p, fr)
        n = cone_normal(p, fr)
    else:
        s = ps.poly_start[idx]
        q = _vec(ps.poly_verts[s])
        n = _vec(ps.poly_normal[idx])
        if reproject:
            p = reproject_plane(p, q, n)
    return p, n, point_error(p, ps.obj_scale[obj])


def _blockers(cx: _Context, so: Vec, sd: Vec, tmin: Any, tmax: Any, self_obj: int, inward: bool) -> list[Blocker]:
    """The crossings of the shadow segment ``(tmin, tmax)``, nearest first (see the module docstring)."""
    ps = cx.ps
    out: list[Blocker] = []
    while len(out) < MAX_LISTED_BLOCKERS:
        t, obj = closest_hit_entry(ps, so, sd, tmin, tmax, self_obj, inward, cx.textbook)
        if obj < 0:
            break
        t = tmin.dtype.type(t)
        _, n_geo, _ = surface_point(ps, obj, so, sd, t, not cx.fixed)
        m = _material(ps, obj)
        entering = bool(dot(sd, n_geo) < lit(0.0, t))
        out.append(Blocker(object=prim_object(ps, int(obj)), material=cx.material_names[m], t=t,
                           kt=ps.materials[m, M_KT], entering=entering))
        tmin, self_obj, inward = t, int(obj), entering
    return out


def direct_light(cx: _Context, obj: int, p: Vec, err: Any, n_geo: Vec, n: Vec, v: Vec,
                 terms: list[LightTerm]) -> Vec:
    """:func:`.whitted.direct_light`: ``Σ_i S_i f_att,i I_p,i [kd O_d (N·L_i) + ks (N·H_i)^n]``, each light's
    steps appended to ``terms``."""
    ps = cx.ps
    m = _material(ps, obj)
    mat = ps.materials
    kd = mat[m, M_KD]
    ks = mat[m, M_KS]
    zero = lit(0.0, err)
    r = zero
    g = zero
    b = zero
    if kd == zero and ks == zero:
        return (r, g, b)
    for li in range(ps.lights.shape[0]):
        lp = _vec(ps.lights[li])
        ipr = ps.lights[li, 3]
        ipg = ps.lights[li, 4]
        ipb = ps.lights[li, 5]
        to_light = sub(lp, p)
        dist = length(to_light)
        l_dir = scale(to_light, lit(1.0, dist) / dist)
        ndl = dot(n, l_dir)
        term = LightTerm(index=li, position=lp, intensity=(ipr, ipg, ipb), distance=dist, l_dir=l_dir,
                         n_dot_l=ndl)
        terms.append(term)
        if ipr == zero and ipg == zero and ipb == zero:
            term.skipped = "I_p = 0"
            continue
        if ndl <= zero:
            term.skipped = "N·L ≤ 0"
            continue
        term.n_dot_h = dot(n, normalize((l_dir[0] + v[0], l_dir[1] + v[1], l_dir[2] + v[2])))
        cx.rays["shadow"] += 1
        if cx.fixed:
            so = p
            sd = l_dir
            tmin = cx.eps
            tmax = dist
            self_obj = -1
        else:
            so = offset_ray_origin(p, err, n_geo, l_dir)
            sv = sub(lp, so)
            sdist = length(sv)
            sd = scale(sv, lit(1.0, sdist) / sdist)
            tmin = zero
            tmax = shadow_tmax(sdist)
            self_obj = obj
        inward = bool(dot(sd, n_geo) < zero)
        term.shadow_origin, term.shadow_dir, term.shadow_tmin, term.shadow_tmax = so, sd, tmin, tmax
        term.blockers = _blockers(cx, so, sd, tmin, tmax, self_obj, inward)
        if ps.transparent:
            s = lit(transmittance_entry(ps, so, sd, tmin, tmax, self_obj, inward, cx.textbook), dist)
            term.s = s
            if s == zero:
                term.blocked = True
                continue
        else:
            if any_hit_entry(ps, so, sd, tmin, tmax, self_obj, inward, cx.textbook):
                term.s = zero
                term.blocked = True
                continue
            s = lit(1.0, dist)
            term.s = s
        fa = f_att(ps.lights[li, 6], ps.lights[li, 7], ps.lights[li, 8], ps.lights[li, 9], dist)
        spec = zero
        if ks > zero:
            spec = ks * specular_term(n, l_dir, v, mat[m, M_N])
        dif = kd * ndl
        k = s * fa
        cr = k * ipr * (dif * mat[m, 0] + spec)
        cg = k * ipg * (dif * mat[m, 1] + spec)
        cb = k * ipb * (dif * mat[m, 2] + spec)
        term.f_att, term.diffuse, term.specular, term.contribution = fa, dif, spec, (cr, cg, cb)
        r += cr
        g += cg
        b += cb
    return (r, g, b)


def _trace(cx: _Context, o: Vec, d: Vec, w: Any, k: Any, tmin: Any, depth: int, self_obj: int, inward: bool,
           kind: str, acc: list[Any]) -> RayNode:
    """:func:`.whitted.trace_ray` for one ray and its subtree; adds ``w·(local terms)`` of every ray of the
    subtree to ``acc`` in the kernel's order."""
    ps = cx.ps
    mat = ps.materials
    zero = lit(0.0, cx.eps)
    inf = lit(np.inf, cx.eps)
    t, obj = closest_hit_entry(ps, o, d, tmin, inf, self_obj, inward, cx.textbook)
    t = lit(t, cx.eps)
    node = RayNode(generation=depth, kind=kind, origin=o, direction=d, tmin=tmin, k=k, weight=w)
    if ps.ray_attenuated and depth > 1:
        a = ps.ray_att[3] if obj < 0 else f_att(ps.ray_att[0], ps.ray_att[1], ps.ray_att[2], lit(0.0, t), t)
        w = w * a
        node.attenuation, node.attenuation_distance, node.weight = a, t, w
    if obj < 0:
        bg = _vec(ps.background)
        node.background = bg
        acc[0] += w * bg[0]
        acc[1] += w * bg[1]
        acc[2] += w * bg[2]
        node.radiance = bg
        return node
    p, n_geo, err = surface_point(ps, obj, o, d, t, not cx.fixed)
    m = _material(ps, obj)
    n_s = n_geo
    if ps.smooth and obj >= ps.tri_base and ps.tri_smooth[obj - ps.tri_base]:
        n_s = smooth_normal(ps.tri_verts, ps.tri_index, ps.tri_vnormal, obj - ps.tri_base, p, n_geo)
    n = facing_normal(n_s, d)
    v = neg(d)
    ka = mat[m, M_KA]
    ob = prim_object(ps, int(obj))
    node.hit = Hit(object=ob, kind=cx.object_types[ob],
                   material=cx.material_names[m], t=t, point=p, n_geo=n_geo, n_shading=n,
                   entering=bool(dot(d, n_geo) < zero), point_error=err,
                   triangle=int(ps.tri_local[obj - ps.tri_base]) if obj >= ps.tri_base else None)
    lr, lg, lb = direct_light(cx, obj, p, err, n_geo, n, v, node.lights)
    amb = (ps.ambient[0] * ka * mat[m, 0], ps.ambient[1] * ka * mat[m, 1], ps.ambient[2] * ka * mat[m, 2])
    local = (amb[0] + lr, amb[1] + lg, amb[2] + lb)
    node.ambient, node.direct, node.local = amb, (lr, lg, lb), local
    acc[0] += w * local[0]
    acc[1] += w * local[1]
    acc[2] += w * local[2]
    if depth >= cx.max_depth:
        node.depth_limited = bool(mat[m, M_KT] > zero or mat[m, M_KR] > zero)
        node.radiance = local
        return node
    child_tmin = cx.eps if cx.fixed else zero
    child_self = -1 if cx.fixed else int(obj)
    kt = mat[m, M_KT]
    kr = mat[m, M_KR]
    # The kernel pushes the refracted ray before the mirror ray and pops the mirror ray first: the mirror
    # ray's subtree is summed before the refracted ray's. Directions are computed in the kernel's order.
    refracted = None
    if kt > zero:
        td, tir = refract(d, n_geo, n_s, mat[m, M_IOR])
        to = p if cx.fixed else offset_ray_origin(p, err, n_geo, td)
        if tir:
            # Total internal reflection: ONE mirror ray of weight 1 replaces kr·I_r and kt·I_t here.
            node.tir = True
            cx.rays["reflected"] += 1
            child = _trace(cx, to, td, w, lit(1.0, w), child_tmin, depth + 1, child_self,
                           bool(dot(td, n_geo) < zero), "tir", acc)
            node.children.append(child)
            return _close(node, child)
        cx.rays["refracted"] += 1
        refracted = (to, td)
    if kr > zero:
        rdir = reflect(d, n)
        ro2 = p if cx.fixed else offset_ray_origin(p, err, n_geo, rdir)
        cx.rays["reflected"] += 1
        node.children.append(_trace(cx, ro2, rdir, w * kr, kr, child_tmin, depth + 1, child_self,
                                    bool(dot(rdir, n_geo) < zero), "reflected", acc))
    if refracted is not None:
        to, td = refracted
        node.children.append(_trace(cx, to, td, w * kt, kt, child_tmin, depth + 1, child_self,
                                    bool(dot(td, n_geo) < zero), "refracted", acc))
    return _close(node, *node.children)


def _close(node: RayNode, *children: RayNode) -> RayNode:
    """``radiance = local + Σ k·attenuation·I_child`` (for reading; the pixel is summed as the kernel does)."""
    rad = list(node.local or (0.0, 0.0, 0.0))
    for c in children:
        a = c.attenuation if c.attenuation is not None else 1.0
        c.term = tuple(c.k * a * x for x in c.radiance)  # type: ignore[assignment]
        rad = [x + y for x, y in zip(rad, c.term, strict=True)]
    node.radiance = (rad[0], rad[1], rad[2])
    return node


def _object_list(scene: Mapping[str, Any]) -> list[dict[str, Any]]:
    return [{"index": i, "type": o.get("type"), "material": o.get("material")}
            for i, o in enumerate(scene.get("object", []))]


def trace_pixel(scene: Mapping[str, Any], x: int, y: int, *, precision: str = "float64",
                quadratic: str = "robust", offset: str = "scale-aware", fixed_epsilon: float = 1e-4,
                samples: int | None = None, max_depth: int | None = None, accel: str = "auto") -> PixelTrace:
    """The ray tree of pixel ``(x, y)`` (column, row from the top) of ``scene`` rendered as
    :func:`reference_tracer.render` renders it with the same options; ``value`` equals that image's pixel."""
    dt = dtype_of(precision)
    if quadratic not in QUADRATICS:
        raise ValueError(f"quadratic must be one of {QUADRATICS}, got {quadratic!r}")
    if offset not in OFFSET_MODES:
        raise ValueError(f"offset must be one of {OFFSET_MODES}, got {offset!r}")
    cam_d = scene["camera"]
    width = int(cam_d["width"])
    height = int(cam_d["height"])
    if not (0 <= x < width and 0 <= y < height):
        raise ValueError(f"pixel ({x}, {y}) is outside the {width}×{height} image")
    n = int(samples if samples is not None else cam_d.get("samples", 1))
    depth = int(max_depth if max_depth is not None else scene.get("scene", {}).get("max_depth", 4))
    if n < 1 or depth < 1:
        raise ValueError(f"samples and max_depth must be ≥ 1, got samples={n}, max_depth={depth}")
    ps = pack_scene(scene, precision, accel=accel)
    cam = camera_array(cam_d, dt)
    eps = dt(fixed_epsilon)
    cx = _Context(ps=ps, max_depth=depth, fixed=offset == "fixed", eps=eps, textbook=quadratic == "textbook",
                  material_names=list(scene["material"]),
                  rays={"primary": 0, "shadow": 0, "reflected": 0, "refracted": 0},
                  object_types=[str(o.get("type")) for o in scene["object"]])
    half = lit(0.5, eps)
    inv_ns = lit(1.0, eps) / lit(n, eps)
    inv_n2 = inv_ns * inv_ns
    one = lit(1.0, eps)
    zero = lit(0.0, eps)
    eye = (cam[0], cam[1], cam[2])
    pix = [zero, zero, zero]
    out: list[Sample] = []
    with np.errstate(all="ignore"):  # numba's numpy error model: x/0 = inf, silently
        for j in range(n):
            fy = lit(y, eps) + (lit(j, eps) + half) * inv_ns
            for i in range(n):
                fx = lit(x, eps) + (lit(i, eps) + half) * inv_ns
                d = primary_direction(cam, width, height, fx, fy)
                cx.rays["primary"] += 1
                acc = [zero, zero, zero]
                root = _trace(cx, eye, d, one, one, zero, 1, -1, False, "primary", acc)
                out.append(Sample(fx=fx, fy=fy, root=root, radiance=(acc[0], acc[1], acc[2])))
                pix[0] += acc[0]
                pix[1] += acc[1]
                pix[2] += acc[2]
        value = (pix[0] * inv_n2, pix[1] * inv_n2, pix[2] * inv_n2)
    rays = dict(cx.rays)
    rays["total"] = sum(rays.values())
    settings = {"precision": precision, "quadratic": quadratic, "offset": offset,
                "fixed_epsilon": float(fixed_epsilon), "samples": n, "max_depth": depth, "accel": accel,
                "bvh": ps.use_bvh, "transparent_shadows": ps.transparent,
                "ray_attenuation": [float(c) for c in ps.ray_att[:3]] if ps.ray_attenuated else None}
    return PixelTrace(x=x, y=y, width=width, height=height, value=value, samples=out, rays=rays,
                      settings=settings, objects=_object_list(scene))
