"""Scene → Mitsuba 3 scene description, for the two Mitsuba modes, with the deviations of each mapping.

The output is a small tree of :class:`Node` s (a Mitsuba scene dict in XML shape) that is written as a readable
Mitsuba XML file (``scene.xml``) plus one ASCII PLY file of triangles per polygon material
(``polygons_<material>.ply``): exactly the files
the worker process loads, so what the user reads is what was rendered. Only what the scene uses is emitted:
no ambient/background/attenuation property at its default, no emitter in lecture mode, no refraction
parameters for an opaque material.

Shared geometry mapping
=======================

=================  ===================================================================================
lecture            Mitsuba
=================  ===================================================================================
camera             ``perspective`` sensor, ``fov_axis="y"``, ``to_world = lookat(eye, look_at, up)``
                   (Mitsuba's camera x axis is ``w × up``: the TEAM.md formula, not mirrored)
pixel centres      ``stratified`` sampler, ``sample_count=1``, ``jitter=false`` + ``box`` rfilter
samples = n        the film is n·W × n·H; the adapter box-filters n×n blocks back (images.box_downsample)
sphere             ``sphere`` (center, radius)
plane              ``rectangle`` scaled to ``PLANE_SCALE`` × the scene's extent, at most
                   ``RECTANGLE_HALF_MAX`` (float32 normals; finite: a Deviation, emulated by the same
                   rectangle as a 4-vertex polygon in the reference tracer)
polygon            ear-clipped triangles in a ``ply`` mesh, ``face_normals=true``, winding kept so the
                   normal follows the vertex order (right-hand rule); the canonical triangulation
                   (:mod:`harness.scene.triangulate`)
smooth polygon     (``normals``) its canonical triangles in ``smooth_<material>.ply`` with per-vertex
                   ``nx ny nz`` normalised in float64 (Mitsuba interpolates them as given), ``face_normals=
                   false``: ``si.sh_frame.n`` is the lecture N_s, ``si.n`` the geometric normal
cylinder           ``cylinder`` (p0 = base, p1 = apex, radius): open, no end caps, ``si.n`` outward (its
                   cylinder.cpp); also a cone with equal radii
cone               :func:`~harness.engines.mitsuba.cone_mesh.cone_mesh`: CONE_SEGMENTS planar facets in an ASCII
                   ``ply`` (``cone<k>.ply``, ``face_normals=true``, outward winding); a Deviation
                   (``cone-tessellation``), emulated by the same triangles as a mesh in the reference tracer
mesh               one ``ply`` shape per (mesh, material) (``mesh<k>_<material>.ply``, ASCII, world-space
                   vertices as float64 text, triangles in the scene's vertex order), ``face_normals=true``:
                   Mitsuba's ``si.n`` of triangle (a, b, c) is ``normalize((b − a) × (c − a))``, the scene's
                   geometric normal; per-triangle materials (the object-ID check) split it into sub-meshes
=================  ===================================================================================

Lecture mode (``mitsuba``): the ``rtbench_whitted`` integrator and ``rtbench_lecture_material`` BSDFs of
:mod:`harness.engines.mitsuba.whitted` (see there for the model). Physical mode (``mitsuba-physical``):
built-in plugins, see :func:`physical_scene` for the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from harness.engines.base import Deviation, RenderSettings
from harness.engines.mitsuba.cone_mesh import CONE_SEGMENTS, cone_mesh, emulation_edit
from harness.scene import Material, Mesh, OpenCone, Plane, Polygon, Scene, Sphere
from harness.scene.triangulate import triangulate  # the canonical ear clipping (re-exported)

#: A plane becomes a square rectangle of half-size PLANE_SCALE × (scene extent), centred on the camera's foot,
#: but never larger than RECTANGLE_HALF_MAX.
PLANE_SCALE = 1e4
#: Largest half-size of a ``rectangle`` whose normal Mitsuba (float32 variants) still computes: it normalises
#: ``dp_du × dp_dv`` with ``|dp_du| = |dp_dv| = 2h``, whose squared norm (2h)⁴ overflows FLT_MAX (3.4e38) from
#: h ≈ 2.15e9 on — then ``si.n = 0``, the mirror direction is garbage and the reflected ray misses (measured with
#: mitsuba 3.9.1 llvm_ad_rgb: n = (0, 0, 1) at h = 2.14e9, (0, 0, 0) at 2.16e9; the ray-attenuation stability
#: case at segment 1e6 rendered black). 2³⁰ ≈ 1.07e9, half of that limit: (2h)⁴ = 2¹²⁴ ≈ FLT_MAX / 16.
RECTANGLE_HALF_MAX = 2.0**30
ENGINE_LECTURE = "mitsuba"
ENGINE_PHYSICAL = "mitsuba-physical"

Vec = tuple[float, float, float]


# ---------------------------------------------------------------------------------------------------------
# A tiny XML tree


@dataclass
class Node:
    """One Mitsuba XML element: ``<tag name=... value=.../>`` or an object ``<tag type=... id=...>``."""

    tag: str
    attrs: dict[str, str] = field(default_factory=dict)
    children: list[Node] = field(default_factory=list)
    comment: str = ""

    def add(self, *nodes: Node) -> Node:
        self.children.extend(nodes)
        return self

    def to_xml(self, indent: int = 0) -> str:
        pad = "    " * indent
        out = []
        if self.comment:
            out.append(f"{pad}<!-- {self.comment} -->")
        attrs = "".join(f' {k}="{_xml_escape(v)}"' for k, v in self.attrs.items())
        if not self.children:
            out.append(f"{pad}<{self.tag}{attrs}/>")
        else:
            out.append(f"{pad}<{self.tag}{attrs}>")
            out.extend(c.to_xml(indent + 1) for c in self.children)
            out.append(f"{pad}</{self.tag}>")
        return "\n".join(out)


def _xml_escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _num(x: float) -> str:
    x = float(x)
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    short = f"{x:.12g}"  # 0.7 × 0.75 prints 0.525, not 0.5249999999999999 (float32 renders either way)
    return short if abs(float(short) - x) <= 1e-12 * abs(x) else repr(x)


def _vec(v: Any) -> str:
    return ", ".join(_num(x) for x in v)


def f(name: str, x: float) -> Node:
    return Node("float", {"name": name, "value": _num(x)})


def i(name: str, x: int) -> Node:
    return Node("integer", {"name": name, "value": str(int(x))})


def b(name: str, x: bool) -> Node:
    return Node("boolean", {"name": name, "value": "true" if x else "false"})


def s(name: str, x: str) -> Node:
    return Node("string", {"name": name, "value": x})


def vector(name: str, v: Any) -> Node:
    return Node("vector", {"name": name, "value": _vec(v)})


def point(name: str, v: Any) -> Node:
    return Node("point", {"name": name, "value": _vec(v)})


def rgb(name: str, v: Any) -> Node:
    return Node("rgb", {"name": name, "value": _vec(v)})


def obj(tag: str, type_: str, *children: Node, id: str | None = None, comment: str = "") -> Node:
    attrs = {"type": type_}
    if id is not None:
        attrs["id"] = id
    return Node(tag, attrs, list(children), comment)


def ref(id_: str) -> Node:
    return Node("ref", {"id": id_})


# ---------------------------------------------------------------------------------------------------------
# The converted scene


@dataclass
class MitsubaScene:
    """A converted scene: the XML tree, extra files (PLY meshes), deviations and the render parameters."""

    root: Node
    files: dict[str, str]
    deviations: list[Deviation]
    mode: str
    max_depth: int
    samples: int = 1  # lecture: n (film is n·W × n·H)
    spp: int = 1  # physical: samples per pixel
    width: int = 0
    height: int = 0

    def xml(self) -> str:
        return '<?xml version="1.0" encoding="utf-8"?>\n' + self.root.to_xml() + "\n"

    def engine_inputs(self) -> dict[str, str]:
        return {"scene.xml": self.xml(), **self.files}


def effective_max_depth(scene: Scene, settings: RenderSettings) -> int:
    return int(settings.max_depth if settings.max_depth is not None else scene.max_depth)


def scene_extent(scene: Scene) -> tuple[Vec, float]:
    """(centre, diagonal) of the bounding box of the objects' defining points, the eye and the lights."""
    pts: list[Vec] = [scene.camera.eye, scene.camera.look_at]
    pts += [li.position for li in scene.lights]
    for o in scene.objects:
        if isinstance(o, Sphere):
            r = o.radius
            pts += [tuple(c - r for c in o.center), tuple(c + r for c in o.center)]  # type: ignore[misc]
        elif isinstance(o, Plane):
            pts.append(o.point)
        elif isinstance(o, Mesh):
            lo_, hi_ = o.geometry.bounds()
            pts += [tuple(lo_.tolist()), tuple(hi_.tolist())]
        elif isinstance(o, OpenCone):
            r = max(o.base_radius, o.apex_radius)
            pts += [tuple(c + s_ * r for c in p) for p in (o.base, o.apex) for s_ in (-1.0, 1.0)]  # type: ignore[misc]
        else:
            pts += list(o.vertices)
    lo = [min(p[k] for p in pts) for k in range(3)]
    hi = [max(p[k] for p in pts) for k in range(3)]
    centre = tuple((a + b_) / 2 for a, b_ in zip(lo, hi, strict=True))
    diag = math.sqrt(sum((b_ - a) ** 2 for a, b_ in zip(lo, hi, strict=True)))
    return centre, max(diag, 1e-6)  # type: ignore[return-value]


def _sensor(scene: Scene, film_w: int, film_h: int, sampler: Node, extent: float) -> Node:
    cam = scene.camera
    return obj(
        "sensor", "perspective",
        f("fov", cam.fov), s("fov_axis", "y"),
        f("near_clip", 1e-6 * extent), f("far_clip", 1e8 * extent),
        Node("transform", {"name": "to_world"}, [Node("lookat", {
            "origin": _vec(cam.eye), "target": _vec(cam.look_at), "up": _vec(cam.up)})]),
        obj("film", "hdrfilm", i("width", film_w), i("height", film_h), s("pixel_format", "rgb"),
            s("component_format", "float32"), obj("rfilter", "box")),
        sampler,
    )


def plane_half_size(extent: float) -> float:
    """The half-size of the rectangle standing in for a plane in a scene of ``extent`` (RECTANGLE_HALF_MAX)."""
    return min(PLANE_SCALE * extent, RECTANGLE_HALF_MAX)


def _plane_frame(plane: Plane, centre: Vec, extent: float) -> tuple[Vec, Vec, Vec, Vec, float]:
    """``(origin, t, bt, n, half)``: the square rectangle standing in for ``plane``, centred on the projection
    of the scene centre, half-size ``min(PLANE_SCALE · extent, RECTANGLE_HALF_MAX)``, ``(t, bt, n)``
    right-handed."""
    n = plane.normal
    t = _unit(_cross((0.0, 1.0, 0.0) if abs(n[1]) < 0.9 else (1.0, 0.0, 0.0), n))
    bt = _cross(n, t)  # (t, bt, n) right-handed: the rectangle's +z normal maps to n
    dist = sum((centre[k] - plane.point[k]) * n[k] for k in range(3))
    origin = tuple(centre[k] - dist * n[k] for k in range(3))
    return origin, t, bt, n, plane_half_size(extent)  # type: ignore[return-value]


def plane_rectangle_corners(plane: Plane, centre: Vec, extent: float) -> list[list[float]]:
    """The four corners of the rectangle Mitsuba renders for ``plane``, counter-clockwise around its normal
    (a polygon with the plane's normal by the right-hand rule): the finite-plane emulation."""
    o, t, bt, _n, h = _plane_frame(plane, centre, extent)
    return [[o[k] + a * h * t[k] + b_ * h * bt[k] for k in range(3)]
            for a, b_ in ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0))]


def _plane_rectangle(plane: Plane, centre: Vec, extent: float, bsdf: Node) -> Node:
    """A square ``rectangle`` in the plane (:func:`_plane_frame`)."""
    origin, t, bt, n, half = _plane_frame(plane, centre, extent)
    rows = [[half * t[r], half * bt[r], n[r], origin[r]] for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]
    matrix = " ".join(_num(x) for row in rows for x in row)
    return obj("shape", "rectangle", Node("transform", {"name": "to_world"}, [Node("matrix", {"value": matrix})]),
               bsdf, comment=f"plane point={_vec(plane.point)} normal={_vec(n)}")


def _polygons_ply(polys: list[Polygon], smooth: bool = False) -> str:
    """One ASCII PLY holding the ear-clipped triangles of ``polys`` (vertices not shared between polygons); with
    ``smooth`` (polygons with normals) also each vertex's unit normal ``nx ny nz`` (Mitsuba then shades with their
    interpolation: ``si.sh_frame.n``)."""
    verts: list[Any] = []
    normals: list[Any] = []
    faces: list[tuple[int, int, int]] = []
    for poly in polys:
        base = len(verts)
        faces += [(base + a, base + b_, base + c) for a, b_, c in triangulate(poly)]
        verts += list(poly.vertices)
        if smooth:
            normals += unit_vertex_normals(poly.normals).tolist()
    lines = ["ply", "format ascii 1.0", f"element vertex {len(verts)}",
             "property float x", "property float y", "property float z",
             *(["property float nx", "property float ny", "property float nz"] if smooth else []),
             f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    rows = [(*v, *nv) for v, nv in zip(verts, normals, strict=True)] if smooth else verts
    lines += [" ".join(repr(float(x)) for x in row) for row in rows]
    lines += [f"3 {a} {b_} {c}" for a, b_, c in faces]
    return "\n".join(lines) + "\n"


def has_smooth(scene: Scene) -> bool:
    """Whether some object is smooth shaded (a polygon with ``normals``)."""
    return scene.uses_smooth_shading


def unit_vertex_normals(normals: Any) -> np.ndarray:
    """(V, 3) vertex normals normalised in float64 (README "Smooth patches": each engine normalises them).
    Mitsuba's PLY loader normalises each vertex normal again on load (in float32), then interpolates
    ``normalize(b0 n_a + b1 n_b + b2 n_c)``; normalising here keeps the file unit whatever loader reads it."""
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def mesh_ply(vertices: np.ndarray, triangles: np.ndarray, normals: np.ndarray | None = None) -> str:
    """An ASCII PLY of ``triangles`` (only the vertices they use, renumbered in index order),
    coordinates as float64 ``repr`` text (Mitsuba rounds them to float32 as the scene's float32 engines do);
    with ``normals`` (a smooth mesh) also their unit vertex normals ``nx ny nz``."""
    used, tri = np.unique(triangles, return_inverse=True)
    tri = tri.reshape(-1, 3)
    v = vertices[used]
    props = ["x", "y", "z"]
    if normals is not None:
        v = np.concatenate([v, unit_vertex_normals(normals[used])], axis=1)
        props += ["nx", "ny", "nz"]
    lines = ["ply", "format ascii 1.0", f"element vertex {len(v)}", *(f"property float {p}" for p in props),
             f"element face {len(tri)}", "property list uchar int vertex_indices", "end_header"]
    lines += [" ".join(repr(c) for c in row) for row in v.tolist()]
    lines += [f"3 {a} {b_} {c}" for a, b_, c in tri.tolist()]
    return "\n".join(lines) + "\n"


def _mesh_shapes(k: int, o: Mesh, bsdf_ref: dict[str, Node]) -> tuple[list[Node], dict[str, str]]:
    """One ``ply`` shape per material of mesh ``k`` (module doc)."""
    g = o.geometry
    shapes, files = [], {}
    names = np.asarray(o.triangle_materials if o.triangle_materials is not None else [o.material] * g.triangle_count)
    for mat in o.materials:
        sel = g.triangles[names == mat]
        name = f"mesh{k}_{_material_id(mat)[4:]}.ply"
        files[name] = mesh_ply(g.vertices, sel, g.vertex_normals)
        shapes.append(obj("shape", "ply", s("filename", name), b("face_normals", not g.smooth), bsdf_ref[mat],
                          comment=f"object[{k}]: mesh, {len(sel)} triangles of material {mat}"
                                  + (f" ({o.file})" if o.file else "")))
    return shapes, files


def _geometry(scene: Scene, bsdf_ref: dict[str, Node]) -> tuple[list[Node], dict[str, str], list[Deviation]]:
    centre, extent = scene_extent(scene)
    shapes: list[Node] = []
    files: dict[str, str] = {}
    devs: list[Deviation] = []
    groups: dict[str, list[tuple[int, Polygon]]] = {}
    smooth: dict[str, list[tuple[int, Polygon]]] = {}
    for k, o in enumerate(scene.objects):
        bsdf = bsdf_ref[o.material]
        if isinstance(o, Mesh):
            mshapes, mfiles = _mesh_shapes(k, o, bsdf_ref)
            shapes += mshapes
            files.update(mfiles)
        elif isinstance(o, Sphere):
            shapes.append(obj("shape", "sphere", point("center", o.center), f("radius", o.radius), bsdf))
        elif isinstance(o, Plane):
            shapes.append(_plane_rectangle(o, centre, extent, bsdf))
        elif isinstance(o, OpenCone) and o.base_radius == o.apex_radius:
            shapes.append(obj("shape", "cylinder", point("p0", o.base), point("p1", o.apex),
                              f("radius", o.base_radius), bsdf, comment=f"object[{k}]: open {o.type}"))
        elif isinstance(o, OpenCone):
            name = f"cone{k}.ply"
            verts, tris = cone_mesh(o)
            files[name] = mesh_ply(verts, tris)
            shapes.append(obj("shape", "ply", s("filename", name), b("face_normals", True), bsdf,
                              comment=f"object[{k}]: open cone, {CONE_SEGMENTS} facets ({len(tris)} triangles)"))
        elif o.normals is not None:
            smooth.setdefault(o.material, []).append((k, o))
        else:
            groups.setdefault(o.material, []).append((k, o))
    for mat, items in smooth.items():
        name = f"smooth_{_material_id(mat)[4:]}.ply"
        files[name] = _polygons_ply([o for _, o in items], smooth=True)
        which = ", ".join(str(k) for k, _ in items)
        shapes.append(obj("shape", "ply", s("filename", name), b("face_normals", False), bsdf_ref[mat],
                          comment=f"object[{which}]: smooth polygons of material {mat}, ear-clipped, "
                                  "unit vertex normals"))
    for mat, items in groups.items():  # one mesh per material (Mitsuba merges them anyway)
        name = f"polygons_{_material_id(mat)[4:]}.ply"
        files[name] = _polygons_ply([o for _, o in items])
        which = ", ".join(str(k) for k, _ in items)
        shapes.append(obj("shape", "ply", s("filename", name), b("face_normals", True), bsdf_ref[mat],
                          comment=f"object[{which}]: polygons of material {mat}, ear-clipped"))
    planes = [(k, o) for k, o in enumerate(scene.objects) if isinstance(o, Plane)]
    if planes:
        devs.append(Deviation(
            feature="finite-plane", engine="",
            why=f"Mitsuba has no infinite plane; each plane is a rectangle of half-size "
                f"{plane_half_size(extent):.3g} (min of {PLANE_SCALE:g} × the scene extent {extent:.3g} and "
                f"{RECTANGLE_HALF_MAX:.3g}, where float32 normals still exist)",
            expected_effect="identical except rays that would hit the plane farther than the rectangle's edge "
                            "(at most a pixel row at the horizon sees background instead)",
            terms=("geometry",), scope={"objects": [k for k, _ in planes]},
            emulation=[{"object": k, "replace": {"type": "polygon", "material": o.material,
                                                  "vertices": plane_rectangle_corners(o, centre, extent)}}
                       for k, o in planes]))
    cones = [(k, o) for k, o in enumerate(scene.objects) if isinstance(o, OpenCone) and o.base_radius != o.apex_radius]
    if cones:
        devs.append(Deviation(
            feature="cone-tessellation", engine="",
            why=f"Mitsuba 3 has no cone shape; each open cone is {CONE_SEGMENTS} planar facets "
                "(harness/engines/mitsuba/cone_mesh.py; cylinders are Mitsuba's exact cylinder)",
            expected_effect=f"faceted shading (normals off by up to π/{CONE_SEGMENTS} = "
                            f"{math.pi / CONE_SEGMENTS:.3g} rad) and silhouettes up to "
                            f"{1.0 - math.cos(math.pi / CONE_SEGMENTS):.2g}·r inside the true cone",
            terms=("geometry",), scope={"objects": [k for k, _ in cones]},
            emulation=[emulation_edit(k, o) for k, o in cones]))
    return shapes, files, devs


# ---------------------------------------------------------------------------------------------------------
# Lecture mode


def lecture_scene(scene: Scene, settings: RenderSettings) -> MitsubaScene:
    """The lecture-model scene for ``rtbench_whitted``: exact apart from float32 and the finite plane."""
    samples = int(settings.samples if settings.samples is not None else scene.camera.samples)
    depth = effective_max_depth(scene, settings)
    _, extent = scene_extent(scene)
    root = Node("scene", {"version": "3.0.0"})

    integ = obj("integrator", "rtbench_whitted", i("max_depth", depth),
                comment="the lecture model (harness/engines/mitsuba/whitted.py)")
    if any(scene.ambient):
        integ.add(vector("ambient", scene.ambient))
    if any(scene.background):
        integ.add(vector("background", scene.background))
    integ.add(i("light_count", len(scene.lights)))
    for k, li in enumerate(scene.lights):
        integ.add(point(f"light_{k}_position", li.position), vector(f"light_{k}_intensity", li.intensity))
        if tuple(li.attenuation) != (1.0, 0.0, 0.0):
            integ.add(vector(f"light_{k}_attenuation", li.attenuation))
    if scene.ray_attenuation is not None:  # only then: a scene without it traces the unchanged kernel
        integ.add(vector("ray_attenuation", scene.ray_attenuation))
    if has_smooth(scene):  # only then: a flat scene shades with si.n, exactly as it always did
        integ.add(b("shading_normals", True))
    root.add(integ)

    sampler = obj("sampler", "stratified", i("sample_count", 1), b("jitter", False))
    cam = scene.camera
    root.add(_sensor(scene, cam.width * samples, cam.height * samples, sampler, extent))

    refs: dict[str, Node] = {}
    for m in scene.used_materials():
        mid = _material_id(m)
        root.add(_lecture_bsdf(m, mid))
        refs[m.name] = ref(mid)
    shapes, files, devs = _geometry(scene, refs)
    root.add(*shapes)
    devs = [replace(d, engine=ENGINE_LECTURE) for d in devs]
    # float32 is a note, not an excuse (terms=()): every canonical scene agrees with the float64 reference to
    # > 130 dB at 320×240 (the reference's own float32 mode differs from float64 by the same order), so no
    # scene needs a "float32-precision" deviation naming lecture terms. Declare one (with the terms whose
    # pixels flip) only for a scene where float32 is shown to matter.
    devs.append(Deviation(
        feature="float32", engine=ENGINE_LECTURE,
        why="Mitsuba's llvm/scalar rgb variants trace and shade in float32 (the reference tracer uses float64)",
        expected_effect="relative errors ~1e-6: > 130 dB PSNR on every canonical scene at 320×240; excuses no "
                        "failing term",
        terms=()))
    return MitsubaScene(root, files, devs, "lecture", depth, samples=samples, width=cam.width,
                        height=cam.height)


def _material_id(m: Material | str) -> str:
    name = m if isinstance(m, str) else m.name
    return "mat_" + "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in name)


def _lecture_bsdf(m: Material, mid: str) -> Node:
    node = obj("bsdf", "rtbench_lecture_material", vector("color", m.color), f("ka", m.ka), f("kd", m.kd),
               id=mid, comment=f"material {m.name}")
    if m.ks > 0:
        node.add(f("ks", m.ks), f("n", m.n))
    if m.kr > 0:
        node.add(f("kr", m.kr))
    if m.kt > 0:
        node.add(f("kt", m.kt), f("ior", m.ior))
    return node


# ---------------------------------------------------------------------------------------------------------
# Physical mode

#: Default samples per pixel of the physical mode.
DEFAULT_SPP = 64
#: The physical mode's integrators (``RenderSettings.options["integrator"]``): ``path`` traces backward from
#: the camera (the default), ``ptracer`` forward from the emitters (light paths splatted onto the film).
INTEGRATORS = ("path", "ptracer")
DEFAULT_INTEGRATOR = "path"
#: Physical BSDFs that are Dirac deltas: a light path cannot be connected from them to a pinhole camera.
DELTA_BSDFS = ("conductor", "dielectric", "plastic")


def blinn_phong_alpha(n: float) -> float:
    """Beckmann roughness with the same peak width as Blinn-Phong exponent ``n`` (Walter et al. 2007)."""
    return math.sqrt(2.0 / (n + 2.0))


def physical_scene(scene: Scene, settings: RenderSettings, spp: int | None = None) -> MitsubaScene:
    """The same scene on physically based plugins.

    ==================================  ============================================================
    lecture                             Mitsuba physical mode
    ==================================  ============================================================
    Whitted, max_depth generations      ``path`` integrator, ``max_depth = max_depth + 1`` (Mitsuba
                                        counts the emitter segment)
    point light I_p                     ``point`` emitter, ``intensity = I_p·π·d_ref²`` (1/d² falloff;
                                        d_ref = |light − camera.look_at|: physical and lecture diffuse
                                        radiance agree at the look-at distance, so the images are
                                        comparable in brightness)
    kt > 0 (glass)                      ``dielectric``, ``int_ior = ior`` (Fresnel-weighted)
    kr > 0, kr ≥ kd (mirror)            ``conductor``, ``material="none"``, ``specular_reflectance=kr``
    kr > 0, kr < kd                     ``plastic`` (smooth coating), ``diffuse_reflectance = kd O_d``
    ks > 0                              ``roughplastic``, Beckmann ``alpha = sqrt(2/(n+2))``,
                                        ``diffuse_reflectance = kd O_d``
    otherwise                           ``diffuse``, ``reflectance = kd O_d``
    ambient, background                 not emitted (no physical counterpart)
    pixel                               ``independent`` sampler, ``spp``, seed per render, box filter
    ``options["integrator"]``           ``path`` (default, backward) or ``ptracer`` (forward particle
                                        tracing: spp × pixels light paths from the emitters, each vertex
                                        connected to the camera and splatted; same ``max_depth`` convention
                                        as ``path``: 2 = direct light only)
    ==================================  ============================================================
    """
    spp = int(spp if spp is not None else (settings.spp if settings.spp is not None else DEFAULT_SPP))
    integrator = physical_integrator(settings)
    depth = effective_max_depth(scene, settings)
    _, extent = scene_extent(scene)
    E = ENGINE_PHYSICAL
    devs: list[Deviation] = [
        Deviation("path-tracing", E, "physical mode solves the rendering equation (path integrator) instead of "
                  "the Whitted lecture model",
                  "indirect diffuse light, caustics and glossy inter-reflection appear; Monte Carlo noise "
                  "(reported as noise)", ("diffuse", "specular", "reflection", "refraction", "sampling")),
    ]
    root = Node("scene", {"version": "3.0.0"})
    if integrator == "ptracer":
        delta = delta_materials(scene)
        devs.append(Deviation("particle-tracing", E, "forward (particle) tracing: light paths start at the "
                              "emitters and each vertex is connected to the pinhole camera; a delta BSDF "
                              "(mirror, smooth glass, smooth coating) cannot be connected to a point camera",
                              "noisier than path tracing at equal spp"
                              + (f"; what is seen through {', '.join(delta)} is missing (black)" if delta else ""),
                              ("sampling", "reflection", "refraction") if delta else ("sampling",)))
    root.add(obj("integrator", integrator, i("max_depth", depth + 1),
                 comment=f"lecture max_depth {depth} → {depth + 1} (Mitsuba counts the emitter segment)"))
    sampler = obj("sampler", "independent", i("sample_count", spp), i("seed", settings.seed))
    root.add(_sensor(scene, scene.camera.width, scene.camera.height, sampler, extent))
    for k, li in enumerate(scene.lights):
        d_ref2 = sum((a - b) ** 2 for a, b in zip(li.position, scene.camera.look_at, strict=True))
        scale = math.pi * d_ref2
        root.add(obj("emitter", "point", point("position", li.position),
                     rgb("intensity", tuple(c * scale for c in li.intensity)),
                     comment=f"light[{k}]: I_p × π·d_ref² = I_p × {scale:.6g} (d_ref = |light − look_at|)"))
    if scene.lights:
        devs.append(Deviation("point-light-falloff", E, "a physical point light of radiant intensity I falls "
                              "off as 1/d² and the diffuse BRDF is kd·O_d/π; the lecture model has f_att and "
                              "no 1/π; the emitter is scaled to I = I_p·π·d_ref² (d_ref = |light − look_at|, "
                              "per light) so that the diffuse terms agree at distance d_ref from the light "
                              "when f_att = 1 there",
                              "direct diffuse light × (d_ref/d)²/f_att(d) relative to the lecture model: "
                              "brighter nearer the light than d_ref, darker further away, and 1/f_att brighter "
                              "where the scene attenuates (f_att < 1); the highlight differs anyway "
                              "(microfacet coating)",
                              ("diffuse", "specular", "attenuation")))
    if any(scene.ambient):
        devs.append(Deviation("ambient", E, "the ambient term I_a ka O_d has no physical counterpart",
                              "darker unlit regions (no ambient floor); indirect light partly replaces it",
                              ("ambient",)))
    if any(scene.background):
        devs.append(Deviation("background", E, "the lecture background is a non-emitting colour for missed "
                              "rays; an environment emitter would light the scene", "missed rays are black",
                              ("reflection", "refraction")))
    if scene.ray_attenuation is not None:
        devs.append(Deviation("ray-attenuation", E, "the lecture's distance weight w(d) on reflected and "
                              "refracted rays has no physical counterpart (a participating medium would also "
                              "attenuate primary and shadow rays, exponentially): not converted",
                              "reflections and refractions are not dimmed by the distance they travel (the "
                              "image is the scene's without ray_attenuation)", ("reflection", "refraction")))
    refs: dict[str, Node] = {}
    for m in scene.used_materials():
        mid = _material_id(m)
        node, dev = _physical_bsdf(m, mid)
        root.add(node)
        devs.append(dev)
        refs[m.name] = ref(mid)
    shapes, files, gdevs = _geometry(scene, refs)
    root.add(*shapes)
    devs += [replace(d, engine=E) for d in gdevs]
    return MitsubaScene(root, files, devs, "physical", depth, spp=spp, width=scene.camera.width,
                        height=scene.camera.height)


def physical_integrator(settings: RenderSettings) -> str:
    """The physical mode's integrator from ``settings.options["integrator"]`` (one of :data:`INTEGRATORS`)."""
    name = str((settings.options or {}).get("integrator") or DEFAULT_INTEGRATOR)
    if name not in INTEGRATORS:
        raise ValueError(f"options.integrator: expected one of {', '.join(INTEGRATORS)}, got {name!r}")
    return name


def physical_bsdf_type(m: Material) -> str:
    """The Mitsuba plugin :func:`_physical_bsdf` maps ``m`` to (same decision order)."""
    if m.kt > 0:
        return "dielectric"
    if m.kr > 0:
        return "conductor" if m.kr >= m.kd else "plastic"
    return "roughplastic" if m.ks > 0 else "diffuse"


def delta_materials(scene: Scene) -> list[str]:
    """Names of the scene's used materials whose physical BSDF is a Dirac delta (:data:`DELTA_BSDFS`): the
    surfaces particle tracing cannot connect to a pinhole camera, nor see anything through."""
    return [m.name for m in scene.used_materials() if physical_bsdf_type(m) in DELTA_BSDFS]


def _clip_rgb(v: Any) -> tuple[float, ...]:
    return tuple(min(max(float(x), 0.0), 1.0) for x in v)


def _physical_bsdf(m: Material, mid: str) -> tuple[Node, Deviation]:
    E = ENGINE_PHYSICAL
    diffuse = _clip_rgb(tuple(m.kd * c for c in m.color))
    if m.kt > 0:
        ior = m.ior if abs(m.ior - 1.0) > 1e-6 else 1.0 + 1e-6
        node = obj("bsdf", "dielectric", f("int_ior", ior), f("ext_ior", 1.0), id=mid,
                   comment=f"material {m.name}: kt={_num(m.kt)} kr={_num(m.kr)} ior={_num(m.ior)}")
        dev = Deviation(f"material-{m.name}-dielectric", E,
                        "glass is a smooth dielectric: Fresnel decides reflection vs transmission instead of "
                        "fixed kr and kt; its diffuse/ambient/Phong terms are dropped; shadows through it are "
                        "caustics, not kt-weighted straight rays",
                        "different reflection/refraction weights, no diffuse tint on glass, "
                        "focused caustic light instead of kt² shadows",
                        ("refraction", "reflection", "shadow", "diffuse"))
    elif m.kr > 0 and m.kr >= m.kd:
        node = obj("bsdf", "conductor", s("material", "none"), rgb("specular_reflectance", _clip_rgb((m.kr,) * 3)),
                   id=mid, comment=f"material {m.name}: mirror kr={_num(m.kr)}")
        dev = Deviation(f"material-{m.name}-conductor", E,
                        "a mostly-mirror material is a perfect conductor with reflectance kr; its diffuse and "
                        "Phong terms are dropped", "no diffuse colour or highlight on the mirror",
                        ("reflection", "diffuse", "specular"))
    elif m.kr > 0:
        node = obj("bsdf", "plastic", rgb("diffuse_reflectance", diffuse), id=mid,
                   comment=f"material {m.name}: kd={_num(m.kd)} kr={_num(m.kr)}")
        dev = Deviation(f"material-{m.name}-plastic", E,
                        "diffuse + weak mirror is a smooth plastic: the mirror weight comes from Fresnel "
                        "(ior 1.49), not kr", "weaker reflection at normal incidence, stronger at grazing",
                        ("reflection", "diffuse"))
    elif m.ks > 0:
        alpha = blinn_phong_alpha(m.n)
        node = obj("bsdf", "roughplastic", s("distribution", "beckmann"), f("alpha", alpha),
                   rgb("diffuse_reflectance", diffuse), id=mid,
                   comment=f"material {m.name}: kd={_num(m.kd)} ks={_num(m.ks)} n={_num(m.n)}")
        dev = Deviation(f"material-{m.name}-roughplastic", E,
                        f"Blinn-Phong ks (N·H)^n is a Beckmann microfacet coating, alpha = sqrt(2/(n+2)) = "
                        f"{alpha:.3g}; its strength comes from Fresnel, not ks",
                        "highlight of similar width but different strength; energy-conserving diffuse",
                        ("specular", "diffuse"))
    else:
        node = obj("bsdf", "diffuse", rgb("reflectance", diffuse), id=mid,
                   comment=f"material {m.name}: kd={_num(m.kd)}")
        dev = Deviation(f"material-{m.name}-diffuse", E, "Lambert kd·O_d is a diffuse BRDF kd·O_d/π",
                        "diffuse scaled by 1/π (and the light's 1/d²)", ("diffuse",))
    return node, dev


def _sub(a: Any, b_: Any) -> Vec:
    return (a[0] - b_[0], a[1] - b_[1], a[2] - b_[2])


def _dot(a: Any, b_: Any) -> float:
    return a[0] * b_[0] + a[1] * b_[1] + a[2] * b_[2]


def _cross(a: Any, b_: Any) -> Vec:
    return (a[1] * b_[2] - a[2] * b_[1], a[2] * b_[0] - a[0] * b_[2], a[0] * b_[1] - a[1] * b_[0])


def _unit(a: Any) -> Vec:
    norm = math.sqrt(_dot(a, a))
    return (a[0] / norm, a[1] / norm, a[2] / norm)
