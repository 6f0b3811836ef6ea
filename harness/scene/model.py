"""The scene model: the immutable dataclasses a validated scene is made of (:class:`Scene` and its parts), what a
scene requires (``uses_*``), its canonical dict (``to_dict``, the reference tracer's input) and content hash.

Conventions (decided once, see README "Conventions"):

* right-handed world, y up; lengths in scene units; angles in degrees;
* colours and intensities are **linear RGB** radiance/reflectance triples;
* ``camera.fov`` is the *vertical* field of view;
* pixel ``(px, py)``, row 0 at the top, has its centre at
  ``x = (2(px+½)/W − 1)·tan(fov/2)·W/H``, ``y = (1 − 2(py+½)/H)·tan(fov/2)``; the primary ray direction is
  ``normalize(w + x·u + y·v)`` with ``w = normalize(look_at − eye)``, ``u = normalize(w × up)``, ``v = u × w``;
* geometric normals: a sphere's points outward, a plane's is ``normal``, a polygon's follows its vertex order
  by the right-hand rule, an open cylinder's or cone's points away from its axis; a ray travelling against the
  geometric normal enters the material.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from harness.scene import mesh_store
from harness.scene.mesh import MeshGeometry, build_geometry
from harness.scene.polygons import ObjectList, PolygonSet
from harness.scene.vectors import Vec3, _newell_normal, _unit


@dataclass(frozen=True)
class Camera:
    """A pinhole camera; ``fov`` is the vertical field of view in degrees."""

    eye: Vec3
    look_at: Vec3
    up: Vec3
    fov: float
    width: int
    height: int
    samples: int = 1


@dataclass(frozen=True)
class Light:
    """A point light of intensity ``I_p``; ``f_att = min(1, 1/(c1 + c2 d + c3 d²))``."""

    position: Vec3
    intensity: Vec3
    attenuation: Vec3 = (1.0, 0.0, 0.0)

    def f_att(self, d: float) -> float:
        c1, c2, c3 = self.attenuation
        denom = c1 + c2 * d + c3 * d * d
        return 1.0 if denom <= 1.0 else 1.0 / denom


@dataclass(frozen=True)
class Material:
    """Lecture-model material: ``I = I_a ka O_d + Σ S f_att I_p [kd O_d N·L + ks (N·H)^n] + kr I_r + kt I_t``."""

    name: str
    color: Vec3
    ka: float = 0.1
    kd: float = 0.7
    ks: float = 0.0
    n: float = 10.0
    kr: float = 0.0
    kt: float = 0.0
    ior: float = 1.0


@dataclass(frozen=True)
class Sphere:
    center: Vec3
    radius: float
    material: str
    type: str = field(default="sphere", init=False)


@dataclass(frozen=True)
class Plane:
    """The infinite plane through ``point`` with geometric normal ``normal`` (unit length after validation)."""

    point: Vec3
    normal: Vec3
    material: str
    type: str = field(default="plane", init=False)


@dataclass(frozen=True)
class Polygon:
    """A planar simple polygon (convex or concave); its normal follows the vertex order (right-hand rule).

    ``normals`` (one non-zero vector per vertex, stored as given, or None: flat) makes it a smooth patch: the
    triangles of its canonical triangulation (:mod:`harness.scene.triangulate`), each shaded with the
    normalised barycentric blend of its unit vertex normals (README "Smooth patches"); every engine normalises
    them itself."""

    vertices: tuple[Vec3, ...]
    material: str
    normals: tuple[Vec3, ...] | None = None
    type: str = field(default="polygon", init=False)

    @property
    def normal(self) -> Vec3:
        return _unit(_newell_normal(self.vertices))


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh (:mod:`harness.scene.mesh`): world-space geometry, each triangle a polygon of the lecture model
    with normal ``(b − a) × (c − a)``, flat shaded unless its geometry has vertex normals (``smooth``).
    ``triangle_materials`` (one name per triangle, or None: all ``material``) is what the object-ID check's
    per-triangle pass sets; with it, ``material`` is the first triangle's (so every converter's per-object lookup
    names a used material). ``file`` is the path as the scene gave it (provenance), ``path`` the file it resolved to
    (None when the geometry came inline or by digest)."""

    geometry: MeshGeometry
    material: str
    triangle_materials: tuple[str, ...] | None = None
    file: str | None = None
    path: Path | None = field(default=None, compare=False)
    type: str = field(default="mesh", init=False)

    @property
    def materials(self) -> tuple[str, ...]:
        """The distinct materials its triangles use (first use first)."""
        return tuple(dict.fromkeys(self.triangle_materials)) if self.triangle_materials else (self.material,)


@dataclass(frozen=True)
class Cylinder:
    """An open cylinder (NFF's ``c`` with equal radii; no end caps): the points at distance ``radius`` from the
    segment ``base``–``apex`` whose projection onto its line falls within it. Its geometric normal points away
    from the axis, so a ray seeing its inside is leaving. ``base_radius``/``apex_radius`` make it usable
    wherever a :class:`Cone` is (both are "open cones" to the engines)."""

    base: Vec3
    apex: Vec3
    radius: float
    material: str
    type: str = field(default="cylinder", init=False)

    @property
    def base_radius(self) -> float:
        return self.radius

    @property
    def apex_radius(self) -> float:
        return self.radius


@dataclass(frozen=True)
class Cone:
    """An open truncated cone (NFF's ``c``; no end caps): radius ``base_radius`` at ``base``, ``apex_radius`` at
    ``apex``, linear in between (``apex_radius = 0``: a true cone; equal radii: a cylinder's surface, still a
    cone). Radii ≥ 0, not both 0 (validated). Geometric normal away from the axis (tilted towards the narrower
    end)."""

    base: Vec3
    base_radius: float
    apex: Vec3
    apex_radius: float
    material: str
    type: str = field(default="cone", init=False)


SceneObject = Sphere | Plane | Polygon | Mesh | Cylinder | Cone
#: The open quadrics (every engine handles a cylinder as the cone with equal radii).
OpenCone = Cylinder | Cone


@dataclass(frozen=True)
class Scene:
    """A validated scene. ``source`` is the file it came from (None for generated scenes)."""

    name: str
    camera: Camera
    materials: Mapping[str, Material]
    #: the objects in order: an :class:`~harness.scene.polygons.ObjectList` (any sequence given is made one), whose
    #: runs of consecutive polygons are held as arrays (``objects.parts``: spheres, planes, meshes and
    #: :class:`~harness.scene.polygons.PolygonSet` s); indexing and iteration give Polygon objects as before
    objects: Sequence[SceneObject]
    lights: tuple[Light, ...] = ()
    description: str = ""
    max_depth: int = 4
    ambient: Vec3 = (0.0, 0.0, 0.0)
    background: Vec3 = (0.0, 0.0, 0.0)
    thresholds: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    source: Path | None = None
    #: ``[scene] ray_attenuation = [c1, c2, c3]``: the radiance a reflected or refracted ray returns is weighted
    #: by ``w(d) = min(1, 1/(c1 + c2 d + c3 d²))`` (d its segment length to its hit; a miss is at d = ∞:
    #: :func:`ray_attenuation_at_infinity`); primary and shadow rays are not. None (the default): off.
    ray_attenuation: Vec3 | None = None
    #: The reader's warnings (NFF: objects nearer the eye than ``hither``, a non-square image); not part of the
    #: scene's content (``to_dict``, ``content_hash``). ``rtbench validate`` prints them.
    notes: tuple[str, ...] = field(default=(), compare=False)
    #: The text of the file the scene was read from when that is another format than TOML (``{"nff": text}``),
    #: for programs that read that format themselves (a command engine with ``input = "nff"`` gets the user's own
    #: file when it is exactly this scene). Not part of the scene's content; cells carry it (CellJob.origin).
    origin: Mapping[str, str] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.objects, ObjectList):
            object.__setattr__(self, "objects", ObjectList(self.objects))

    # -- what the scene requires (converters and tracers model only this) ------------------------------
    def used_materials(self) -> list[Material]:
        seen: dict[str, Material] = {}
        for obj in self.objects.parts:  # type: ignore[attr-defined]
            names = (obj.materials if isinstance(obj, Mesh) else obj.used_materials if isinstance(obj, PolygonSet)
                     else (obj.material,))
            for name in names:
                seen.setdefault(name, self.materials[name])
        return list(seen.values())

    def meshes(self) -> list[tuple[int, Mesh]]:
        """(object index, mesh) of every mesh object."""
        return [(k, o) for k, o in self.objects.indexed_parts() if isinstance(o, Mesh)]  # type: ignore[attr-defined]

    def referenced_files(self) -> list[Path]:
        """The files besides the scene file that it reads (its meshes' files), resolved, each once."""
        return list(dict.fromkeys(o.path for _, o in self.meshes() if o.path is not None))

    @property
    def triangle_count(self) -> int:
        """Triangles of all its meshes (polygons not counted)."""
        return sum(o.geometry.triangle_count for _, o in self.meshes())

    @property
    def uses_reflection(self) -> bool:
        return self.max_depth > 1 and any(m.kr > 0 for m in self.used_materials())

    @property
    def uses_refraction(self) -> bool:
        return self.max_depth > 1 and any(m.kt > 0 for m in self.used_materials())

    @property
    def uses_transparent_shadows(self) -> bool:
        return bool(self.lights) and any(m.kt > 0 for m in self.used_materials())

    @property
    def uses_attenuation(self) -> bool:
        return any(tuple(light.attenuation) != (1.0, 0.0, 0.0) for light in self.lights)

    @property
    def uses_smooth_shading(self) -> bool:
        """Some object is a smooth patch (a polygon with ``normals``): shading normals differ from geometric."""
        return any((isinstance(o, Polygon) and o.normals is not None) or (isinstance(o, Mesh) and o.geometry.smooth)
                   for o in self.objects)

    @property
    def uses_ray_attenuation(self) -> bool:
        """Secondary rays are distance-attenuated (``ray_attenuation`` set and some reflection/refraction)."""
        return self.ray_attenuation is not None and (self.uses_reflection or self.uses_refraction)

    # -- serialisation -----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The canonical, fully defaulted form: the same schema as the TOML file (the tracer's input)."""
        return self._dict(expand=True)

    def _dict(self, expand: bool) -> dict[str, Any]:
        """``to_dict``; ``expand=False`` keeps each polygon set as one ``{"type": "polygon-set", "count",
        "digest"}`` entry (the content hash's form: no Python object per polygon)."""
        objects: list[dict[str, Any]] = []
        for obj in self.objects.parts:  # type: ignore[attr-defined]
            if isinstance(obj, PolygonSet):
                if expand:
                    objects.extend(obj.polygon_dicts())
                else:
                    objects.append({"type": "polygon-set", "count": len(obj), "digest": obj.digest})
            elif isinstance(obj, Sphere):
                objects.append({"type": "sphere", "center": list(obj.center), "radius": obj.radius,
                                "material": obj.material})
            elif isinstance(obj, Plane):
                objects.append({"type": "plane", "point": list(obj.point), "normal": list(obj.normal),
                                "material": obj.material})
            elif isinstance(obj, Mesh):
                objects.append(_mesh_dict(obj))
            elif isinstance(obj, Cylinder):
                objects.append({"type": "cylinder", "base": list(obj.base), "apex": list(obj.apex),
                                "radius": obj.radius, "material": obj.material})
            elif isinstance(obj, Cone):
                objects.append({"type": "cone", "base": list(obj.base), "base_radius": obj.base_radius,
                                "apex": list(obj.apex), "apex_radius": obj.apex_radius, "material": obj.material})
            else:
                pd: dict[str, Any] = {"type": "polygon", "vertices": [list(v) for v in obj.vertices],
                                      "material": obj.material}
                if obj.normals is not None:  # absent when flat: existing polygons keep their dict and hash
                    pd["normals"] = [list(v) for v in obj.normals]
                objects.append(pd)
        d: dict[str, Any] = {
            "scene": {"name": self.name, "description": self.description, "max_depth": self.max_depth,
                      "ambient": list(self.ambient), "background": list(self.background)},
            "camera": {"eye": list(self.camera.eye), "look_at": list(self.camera.look_at),
                       "up": list(self.camera.up), "fov": self.camera.fov, "width": self.camera.width,
                       "height": self.camera.height, "samples": self.camera.samples},
            "light": [{"position": list(li.position), "intensity": list(li.intensity),
                       "attenuation": list(li.attenuation)} for li in self.lights],
            "material": {m.name: {"color": list(m.color), "ka": m.ka, "kd": m.kd, "ks": m.ks, "n": m.n,
                                  "kr": m.kr, "kt": m.kt, "ior": m.ior} for m in self.materials.values()},
            "object": objects,
        }
        if self.ray_attenuation is not None:  # absent when off: every existing scene keeps its dict and hash
            d["scene"]["ray_attenuation"] = list(self.ray_attenuation)
        if self.thresholds:
            d["thresholds"] = {k: dict(v) for k, v in self.thresholds.items()}
        return d

    def to_toml(self) -> str:
        """The scene as a TOML scene file that :func:`load_scene` reads back to an equal scene (meshes by digest:
        in a process that holds them, :mod:`harness.scene.mesh_store`)."""
        from harness.scene.toml_format import dict_to_toml  # the writer imports this module

        return dict_to_toml(self.to_dict())

    def content_hash(self) -> str:
        """SHA-256 of the canonical form (independent of formatting, comments and key order in the file); a run of
        consecutive polygons counts by its set's digest (:mod:`harness.scene.polygons`: canonical runs, so the same
        polygons hash the same from any format)."""
        d = self._dict(expand=False)
        d.pop("thresholds", None)
        d["object"] = [_mesh_by_digest(o, provenance=False) if o["type"] == "mesh" else o for o in d["object"]]
        blob = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(blob.encode()).hexdigest()

    def with_camera(self, **changes: Any) -> Scene:
        return replace(self, camera=replace(self.camera, **changes))


def _mesh_dict(obj: Mesh) -> dict[str, Any]:
    """A mesh in the tracer's input form (TEAM.md): world arrays, material, per-triangle materials, provenance."""
    d: dict[str, Any] = {"type": "mesh", "vertices": obj.geometry.vertices, "triangles": obj.geometry.triangles,
                         "material": obj.material, "geometry": obj.geometry.digest}
    if obj.geometry.vertex_normals is not None:  # smooth: the raw world normals (V, 3), part of the digest
        d["normals"] = obj.geometry.vertex_normals
    if obj.triangle_materials is not None:
        d["triangle_materials"] = list(obj.triangle_materials)
    if obj.file is not None:
        d["file"] = obj.file
    return d


def _mesh_by_digest(o: Mapping[str, Any], provenance: bool = True) -> dict[str, Any]:
    """A mesh object of the dict schema with its arrays replaced by their digest (the TOML form); arrays that
    were edited are validated and registered in the mesh store under their new digest."""
    out: dict[str, Any] = {"type": "mesh"}
    held = mesh_store.get(o["geometry"]) if isinstance(o.get("geometry"), str) else None
    if held is not None and o.get("vertices") is held.vertices and o.get("triangles") is held.triangles and \
            o.get("normals") is held.vertex_normals:
        out["geometry"] = held.digest  # to_dict()'s own arrays, unedited: no second hash
        tm = o.get("triangle_materials")
    elif "vertices" in o or "triangles" in o:
        geo, keep = build_geometry(o.get("vertices", ()), o.get("triangles", ()), normals=o.get("normals"))
        geo = mesh_store.put(geo)
        out["geometry"] = geo.digest
        tm = o.get("triangle_materials")
        if tm is not None and not keep.all():
            tm = [m for m, k in zip(tm, keep, strict=True) if k]
    else:
        out["geometry"] = o["geometry"]
        tm = o.get("triangle_materials")
    out["material"] = o["material"]
    if tm is not None:
        out["triangle_materials"] = list(tm)
    if provenance and o.get("file") is not None:
        out["file"] = o["file"]
    return out


def ray_attenuation_weight(c: Vec3, d: float) -> float:
    """``w(d) = min(1, 1/(c1 + c2 d + c3 d²))``, the lights' f_att form, for a secondary ray's segment ``d``;
    ``d = inf`` (a miss) gives :func:`ray_attenuation_at_infinity`."""
    if math.isinf(d):
        return ray_attenuation_at_infinity(c)
    denom = c[0] + c[1] * d + c[2] * d * d
    return 1.0 if denom <= 1.0 else 1.0 / denom


def ray_attenuation_at_infinity(c: Vec3) -> float:
    """The weight of a secondary ray that misses (d = ∞): 0 when c2 or c3 > 0, else min(1, 1/c1)."""
    if c[1] > 0 or c[2] > 0:
        return 0.0
    return 1.0 if c[0] <= 1.0 else 1.0 / c[0]
