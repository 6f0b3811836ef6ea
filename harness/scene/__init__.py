"""The rtbench scene model: a TOML scene file, validated into an immutable :class:`Scene`.

Conventions (decided once, see README "Conventions"):

* right-handed world, y up; lengths in scene units; angles in degrees;
* colours and intensities are **linear RGB** radiance/reflectance triples;
* ``camera.fov`` is the *vertical* field of view;
* pixel ``(px, py)``, row 0 at the top, has its centre at
  ``x = (2(px+½)/W − 1)·tan(fov/2)·W/H``, ``y = (1 − 2(py+½)/H)·tan(fov/2)``; the primary ray direction is
  ``normalize(w + x·u + y·v)`` with ``w = normalize(look_at − eye)``, ``u = normalize(w × up)``, ``v = u × w``;
* geometric normals: a sphere's points outward, a plane's is ``normal``, a polygon's follows its vertex order
  by the right-hand rule; a ray travelling against the geometric normal enters the material.

The file format (fields fixed by the scene-format contract; unknown keys are errors)::

    [scene]   name, description, max_depth, ambient, background, ray_attenuation = [c1, c2, c3] (optional)
    [camera]  eye, look_at, up, fov, width, height, samples
    [[light]] position, intensity, attenuation = [c1, c2, c3]   # f_att = min(1, 1/(c1 + c2 d + c3 d²))
    [material.NAME] color, ka, kd, ks, n, kr (= ks), kt, ior
    [[object]] type = "sphere" (center, radius) | "plane" (point, normal) | "polygon" (vertices)
               | "mesh" (file = "x.ply" | "x.obj" relative to the scene file; optional scale, rotate, translate or
                 matrix; optional triangle_materials), material
    [thresholds.RENDERER] psnr, flip_mean, ... (read by the comparison suite)

A mesh (:mod:`harness.scene.mesh`: reading, transform, validation, digest; :mod:`harness.scene.mesh_store`: by digest)
is held as world-space arrays; ``to_dict()`` gives them as ``vertices`` (V, 3) float64 and ``triangles`` (T, 3)
int32 (the reference tracer's input), ``to_toml()`` names them by digest (``geometry = "sha256:…"``), and
:func:`scene_from_dict` accepts all three forms (``file``, inline arrays, ``geometry``).

Every validation error names the file, the field (``object[2].radius``) and what was expected; all errors of a
file are collected and raised together as one :class:`SceneError`.

Upper bounds (so that a valid scene renders to a finite image in every engine, POV-Ray's half-float EXR with
its maximum 65 504 included): every coordinate, direction and radius |x| ≤ :data:`MAX_COORDINATE` (1e9),
every radiometric or material number ≤ :data:`MAX_SCALAR` (1e6), and the lecture model's largest possible
radiance (:func:`radiance_bound`, from background, ambient, light intensities, the used materials and
``max_depth``) ≤ :data:`MAX_RADIANCE` (1e4).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from harness.scene import mesh_store
from harness.scene.mesh import MeshError, MeshGeometry, build_geometry, load_mesh, transform_matrix

Vec3 = tuple[float, float, float]

# Used with fullmatch: re.match with "$" would accept a trailing newline ("abc\n").
SCENE_NAME_RE = re.compile(r"[a-z0-9-]+")
MATERIAL_NAME_RE = re.compile(r"[A-Za-z0-9_-]+")

MAX_IMAGE_SIDE = 16384
MAX_SAMPLES = 64
MAX_DEPTH = 32
#: Relative tolerance of the planarity test: every vertex lies within PLANAR_TOL·(polygon extent) of the plane.
PLANAR_TOL = 1e-6
#: Two vertices closer than COINCIDENT_TOL·(polygon extent) are coincident.
COINCIDENT_TOL = 1e-12

# Upper bounds that keep every engine's image finite. A scene that validates must not render to ±inf or NaN in
# any engine: the tightest store is POV-Ray's half-float EXR (largest finite value 65 504); the float32 engines
# (reference in float32, Mitsuba) overflow only at 3.4e38.
#: Largest |coordinate| of any point, direction or radius (scene units). The stability families reach 1e8
#: (coverage-far, sphere at D = 1e8) and 1e6·(eye offset) for the scale sweep; a squared distance then stays
#: ≤ (2·√3·1e9)² ≈ 1.2e19, 19 orders of magnitude below float32's 3.4e38, so no intersection test overflows.
MAX_COORDINATE = 1e9
#: Largest value of any single radiometric or material number (colours, intensities, ambient, background,
#: ka, kd, ks, kr, n, ior, attenuation). It keeps each value finite after the float32 conversion and keeps a
#: product of three of them (≤ 1e18) finite, so an unused huge coefficient cannot become inf·0 = NaN.
MAX_SCALAR = 1e6
#: Largest radiance the lecture model may reach in the scene (:func:`radiance_bound`). 1e4 is 6.5× below the
#: half-float maximum 65 504 of POV-Ray's EXR, so rounding in any engine's accumulation cannot approach it.
MAX_RADIANCE = 1e4

THRESHOLD_KEYS = {
    "psnr": "minimum PSNR in dB",
    "psnr_warn": "PSNR in dB below which the result is a warning",
    "flip_mean": "maximum mean FLIP",
    "flip_mean_warn": "mean FLIP above which the result is a warning",
    "fail_fraction": "maximum fraction of pixels over the per-pixel threshold",
    "fail_fraction_warn": "fraction of pixels over the per-pixel threshold that is a warning",
    "pixel_threshold": "per-pixel absolute error threshold (idiff -fail)",
    "delta_e2000_mean": "maximum mean CIE ΔE2000",
}


# ---------------------------------------------------------------------------------------------------------
# Errors


@dataclass(frozen=True)
class FieldError:
    """One problem in one field of one scene file."""

    file: str
    field: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}: {self.field}" if self.field else self.file
        return f"{where}: {self.message}"


class SceneError(Exception):
    """All validation errors of one scene file."""

    def __init__(self, errors: list[FieldError]):
        self.errors = errors
        super().__init__("\n".join(str(e) for e in errors))

    @property
    def file(self) -> str:
        return self.errors[0].file if self.errors else ""


# ---------------------------------------------------------------------------------------------------------
# The model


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
    """A planar simple polygon (convex or concave); its normal follows the vertex order (right-hand rule)."""

    vertices: tuple[Vec3, ...]
    material: str
    type: str = field(default="polygon", init=False)

    @property
    def normal(self) -> Vec3:
        return _unit(_newell_normal(self.vertices))


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh (:mod:`harness.scene.mesh`): world-space geometry, flat shaded, each triangle a polygon of the
    lecture model with normal ``(b − a) × (c − a)``. ``triangle_materials`` (one name per triangle, or None:
    all ``material``) is what the object-ID check's per-triangle pass sets; with it, ``material`` is the first
    triangle's (so every converter's per-object lookup names a used material). ``file`` is the path as the scene
    gave it (provenance), ``path`` the file it resolved to (None when the geometry came inline or by digest)."""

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


SceneObject = Sphere | Plane | Polygon | Mesh


@dataclass(frozen=True)
class Scene:
    """A validated scene. ``source`` is the file it came from (None for generated scenes)."""

    name: str
    camera: Camera
    materials: Mapping[str, Material]
    objects: tuple[SceneObject, ...]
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

    # -- what the scene requires (converters and tracers model only this) ------------------------------
    def used_materials(self) -> list[Material]:
        seen: dict[str, Material] = {}
        for obj in self.objects:
            for name in (obj.materials if isinstance(obj, Mesh) else (obj.material,)):
                seen.setdefault(name, self.materials[name])
        return list(seen.values())

    def meshes(self) -> list[tuple[int, Mesh]]:
        """(object index, mesh) of every mesh object."""
        return [(k, o) for k, o in enumerate(self.objects) if isinstance(o, Mesh)]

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
    def uses_ray_attenuation(self) -> bool:
        """Secondary rays are distance-attenuated (``ray_attenuation`` set and some reflection/refraction)."""
        return self.ray_attenuation is not None and (self.uses_reflection or self.uses_refraction)

    # -- serialisation -----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The canonical, fully defaulted form: the same schema as the TOML file (the tracer's input)."""
        objects: list[dict[str, Any]] = []
        for obj in self.objects:
            if isinstance(obj, Sphere):
                objects.append({"type": "sphere", "center": list(obj.center), "radius": obj.radius,
                                "material": obj.material})
            elif isinstance(obj, Plane):
                objects.append({"type": "plane", "point": list(obj.point), "normal": list(obj.normal),
                                "material": obj.material})
            elif isinstance(obj, Mesh):
                objects.append(_mesh_dict(obj))
            else:
                objects.append({"type": "polygon", "vertices": [list(v) for v in obj.vertices],
                                "material": obj.material})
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
        return dict_to_toml(self.to_dict())

    def content_hash(self) -> str:
        """SHA-256 of the canonical form (independent of formatting, comments and key order in the file)."""
        d = self.to_dict()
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
    if held is not None and o.get("vertices") is held.vertices and o.get("triangles") is held.triangles:
        out["geometry"] = held.digest  # to_dict()'s own arrays, unedited: no second hash
        tm = o.get("triangle_materials")
    elif "vertices" in o or "triangles" in o:
        geo, keep = build_geometry(o.get("vertices", ()), o.get("triangles", ()))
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


# ---------------------------------------------------------------------------------------------------------
# Loading and validation


def load_scene(path: str | Path) -> Scene:
    """Read and validate one scene file. Raises :class:`SceneError` listing every problem found."""
    path = Path(path)
    label = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError([FieldError(label, "", "file not found")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError([FieldError(label, "", f"cannot read the file: {exc}")]) from None
    return parse_scene(text, label, default_name=path.stem, source=path)


def parse_scene(text: str, label: str = "<scene>", default_name: str | None = None,
                source: Path | None = None) -> Scene:
    """Parse and validate scene TOML text; ``label`` names the file in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError([FieldError(label, "", f"not valid TOML: {exc}")]) from None
    return scene_from_dict(data, label, default_name=default_name, source=source)


def scene_from_dict(data: Mapping[str, Any], label: str = "<scene>", default_name: str | None = None,
                    source: Path | None = None) -> Scene:
    """Validate a scene given as nested dicts (the TOML schema) and build the :class:`Scene`."""
    v = _Validator(label, base=source.parent if source is not None else None)
    scene = v.build(data, default_name)
    if v.errors:
        raise SceneError(v.errors)
    assert scene is not None
    return replace(scene, source=source)


class _Validator:
    """Collects :class:`FieldError` s while building the scene; never raises on bad input."""

    def __init__(self, label: str, base: Path | None = None):
        self.label = label
        #: the directory mesh files are relative to (the scene file's; None for a scene given as text)
        self.base = base
        self.errors: list[FieldError] = []

    def err(self, where: str, message: str) -> None:
        self.errors.append(FieldError(self.label, where, message))

    # -- primitive readers: return None (and record an error) on bad input --------------------------------
    def number(self, table: Mapping[str, Any], key: str, where: str, default: float | None = None,
               minimum: float | None = None, strict_min: bool = False, required: bool = False,
               maximum: float | None = MAX_SCALAR) -> float | None:
        path = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                self.err(path, "missing; expected a number")
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.err(path, f"expected a number, got {_describe(value)}")
            return default
        x = float(value)
        if not math.isfinite(x):
            self.err(path, f"expected a finite number, got {value!r}")
            return default
        if minimum is not None:
            if strict_min and x <= minimum:
                self.err(path, f"expected a number > {minimum:g}, got {value!r}")
                return default
            if not strict_min and x < minimum:
                self.err(path, f"expected a number ≥ {minimum:g}, got {value!r}")
                return default
        if maximum is not None and abs(x) > maximum:
            self.err(path, f"expected |value| ≤ {maximum:g} (keeps every engine's image finite), got {value!r}")
            return default
        return x

    def integer(self, table: Mapping[str, Any], key: str, where: str, default: int | None, lo: int, hi: int,
                required: bool = False) -> int | None:
        path = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                self.err(path, f"missing; expected an integer in [{lo}, {hi}]")
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int):
            self.err(path, f"expected an integer in [{lo}, {hi}], got {_describe(value)}")
            return default
        if not lo <= value <= hi:
            self.err(path, f"expected an integer in [{lo}, {hi}], got {value}")
            return default
        return value

    def vec3(self, table: Mapping[str, Any], key: str, where: str, default: Vec3 | None = None,
             non_negative: bool = False, required: bool = False) -> Vec3 | None:
        """A 3-vector; ``non_negative`` ones are radiometric (|x| ≤ MAX_SCALAR), others are geometric
        (|x| ≤ MAX_COORDINATE)."""
        path = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                self.err(path, "missing; expected an array of 3 numbers")
            return default
        return self.vec3_value(table[key], path, non_negative)

    def vec3_value(self, value: Any, path: str, non_negative: bool = False) -> Vec3 | None:
        bound, what = (MAX_SCALAR, "radiometric value") if non_negative else (MAX_COORDINATE, "coordinate")
        if not isinstance(value, list) or len(value) != 3:
            self.err(path, f"expected an array of 3 numbers, got {_describe(value)}")
            return None
        out = []
        for i, x in enumerate(value):
            if isinstance(x, bool) or not isinstance(x, int | float):
                self.err(f"{path}[{i}]", f"expected a number, got {_describe(x)}")
                return None
            if not math.isfinite(float(x)):
                self.err(f"{path}[{i}]", f"expected a finite number, got {x!r}")
                return None
            if non_negative and x < 0:
                self.err(f"{path}[{i}]", f"expected a number ≥ 0, got {x!r}")
                return None
            if abs(x) > bound:
                self.err(f"{path}[{i}]", f"expected a {what} with |x| ≤ {bound:g} (keeps every engine's image "
                                         f"finite), got {x!r}")
                return None
            out.append(float(x))
        return (out[0], out[1], out[2])

    def string(self, table: Mapping[str, Any], key: str, where: str, default: str | None = None,
               required: bool = False) -> str | None:
        path = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                self.err(path, "missing; expected a string")
            return default
        value = table[key]
        if not isinstance(value, str):
            self.err(path, f"expected a string, got {_describe(value)}")
            return default
        return value

    def table(self, data: Mapping[str, Any], key: str, required: bool) -> Mapping[str, Any] | None:
        if key not in data:
            if required:
                self.err(key, f"missing; expected a [{key}] table")
            return None
        value = data[key]
        if not isinstance(value, dict):
            self.err(key, f"expected a table, got {_describe(value)}")
            return None
        return value

    def unknown_keys(self, table: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
        allowed = set(allowed)
        for key in table:
            if key not in allowed:
                path = f"{where}.{key}" if where else key
                self.err(path, f"unknown key; expected one of: {', '.join(sorted(allowed))}")

    # -- the scene ----------------------------------------------------------------------------------------
    def build(self, data: Mapping[str, Any], default_name: str | None) -> Scene | None:
        self.unknown_keys(data, ["scene", "camera", "light", "material", "object", "thresholds"], "")

        s = self.table(data, "scene", required=False) or {}
        self.unknown_keys(s, ["name", "description", "max_depth", "ambient", "background", "ray_attenuation"],
                          "scene")
        name = self.string(s, "name", "scene", default=default_name)
        if name is None:
            self.err("scene.name", "missing (and no file stem to default to); expected [a-z0-9-]+")
        elif not SCENE_NAME_RE.fullmatch(name):
            self.err("scene.name", f"expected lower-case letters, digits and '-' ([a-z0-9-]+), got {name!r}")
        description = self.string(s, "description", "scene", default="") or ""
        max_depth = self.integer(s, "max_depth", "scene", 4, 1, MAX_DEPTH)
        ambient = self.vec3(s, "ambient", "scene", (0.0, 0.0, 0.0), non_negative=True)
        background = self.vec3(s, "background", "scene", (0.0, 0.0, 0.0), non_negative=True)
        ray_att = None
        if "ray_attenuation" in s:
            ray_att = self.vec3(s, "ray_attenuation", "scene", None, non_negative=True)
            if ray_att is not None and ray_att == (0.0, 0.0, 0.0):
                self.err("scene.ray_attenuation", "expected [c1, c2, c3] not all zero "
                         "(w(d) = min(1, 1/(c1 + c2 d + c3 d²)) on reflected and refracted rays)")

        camera = self.camera(self.table(data, "camera", required=True))
        lights = self.lights(data.get("light", []))
        materials = self.materials(self.table(data, "material", required=True) or {})
        objects = self.objects(data.get("object"), materials)
        thresholds = self.thresholds(data.get("thresholds", {}))

        if self.errors:
            return None
        assert camera is not None and name is not None and max_depth is not None
        scene = Scene(name=name, description=description, max_depth=max_depth,
                      ambient=ambient or (0.0, 0.0, 0.0), background=background or (0.0, 0.0, 0.0),
                      camera=camera, lights=tuple(lights), materials=materials, objects=tuple(objects),
                      thresholds=thresholds, ray_attenuation=ray_att)
        bound, where = radiance_bound(scene)
        if not bound <= MAX_RADIANCE:
            self.err("scene", f"the lecture model can reach radiance {bound:.3g} in this scene (largest at "
                              f"{where}; bound from scene.background, scene.ambient, light[].intensity, the "
                              f"used materials' ka, kd, ks, kr, kt, color and scene.max_depth); expected ≤ "
                              f"{MAX_RADIANCE:g} so every engine's image stays finite (POV-Ray's half-float "
                              "EXR stops at 65 504)")
            return None
        return scene

    def camera(self, c: Mapping[str, Any] | None) -> Camera | None:
        if c is None:
            return None
        w = "camera"
        self.unknown_keys(c, ["eye", "look_at", "up", "fov", "width", "height", "samples"], w)
        eye = self.vec3(c, "eye", w, required=True)
        look_at = self.vec3(c, "look_at", w, required=True)
        up = self.vec3(c, "up", w, (0.0, 1.0, 0.0))
        fov = self.number(c, "fov", w, required=True, maximum=None)
        if fov is not None and not 0.0 < fov < 180.0:
            self.err("camera.fov", f"expected a vertical field of view in degrees, 0 < fov < 180, got {fov:g}")
            fov = None
        width = self.integer(c, "width", w, None, 1, MAX_IMAGE_SIDE, required=True)
        height = self.integer(c, "height", w, None, 1, MAX_IMAGE_SIDE, required=True)
        samples = self.integer(c, "samples", w, 1, 1, MAX_SAMPLES)
        if eye is not None and look_at is not None:
            view = _sub(look_at, eye)
            if _norm(view) == 0.0:
                self.err("camera.look_at", "must differ from camera.eye (zero-length view direction)")
            elif up is not None:
                if _norm(up) == 0.0:
                    self.err("camera.up", "expected a non-zero vector, got a zero-length up")
                else:
                    sin_angle = _norm(_cross(_unit(view), _unit(up)))
                    if sin_angle < 1e-9:
                        self.err("camera.up", "must not be parallel to the view direction (look_at − eye)")
        if None in (eye, look_at, up, fov, width, height, samples):
            return None
        return Camera(eye=eye, look_at=look_at, up=up, fov=fov, width=width, height=height,  # type: ignore[arg-type]
                      samples=samples)  # type: ignore[arg-type]

    def lights(self, value: Any) -> list[Light]:
        if not isinstance(value, list):
            self.err("light", f"expected an array of tables ([[light]]), got {_describe(value)}")
            return []
        out = []
        for i, li in enumerate(value):
            w = f"light[{i}]"
            if not isinstance(li, dict):
                self.err(w, f"expected a table, got {_describe(li)}")
                continue
            self.unknown_keys(li, ["position", "intensity", "attenuation"], w)
            pos = self.vec3(li, "position", w, required=True)
            inten = self.vec3(li, "intensity", w, (1.0, 1.0, 1.0), non_negative=True)
            att = self.vec3(li, "attenuation", w, (1.0, 0.0, 0.0), non_negative=True)
            if att is not None and att == (0.0, 0.0, 0.0):
                self.err(f"{w}.attenuation", "expected [c1, c2, c3] not all zero (f_att = 1/(c1 + c2 d + c3 d²))")
                att = None
            if pos is not None and inten is not None and att is not None:
                out.append(Light(position=pos, intensity=inten, attenuation=att))
        return out

    def materials(self, table: Mapping[str, Any]) -> dict[str, Material]:
        out: dict[str, Material] = {}
        keys = ["color", "ka", "kd", "ks", "n", "kr", "kt", "ior"]
        for name, m in table.items():
            w = f"material.{name}"
            if not MATERIAL_NAME_RE.fullmatch(name):
                self.err(w, "material names are letters, digits, '_' and '-'")
                continue
            if not isinstance(m, dict):
                self.err(w, f"expected a table, got {_describe(m)}")
                continue
            self.unknown_keys(m, keys, w)
            color = self.vec3(m, "color", w, required=True, non_negative=True)
            ka = self.number(m, "ka", w, 0.1, minimum=0.0)
            kd = self.number(m, "kd", w, 0.7, minimum=0.0)
            ks = self.number(m, "ks", w, 0.0, minimum=0.0)
            n = self.number(m, "n", w, 10.0, minimum=0.0, strict_min=True)
            kr = self.number(m, "kr", w, ks, minimum=0.0)
            kt = self.number(m, "kt", w, 0.0, minimum=0.0)
            ior = self.number(m, "ior", w, 1.0, minimum=0.0, strict_min=True)
            if kt is not None and kt > 1.0:
                self.err(f"{w}.kt", f"expected 0 ≤ kt ≤ 1 (a transmission fraction), got {kt:g}")
                kt = None
            if None in (color, ka, kd, ks, n, kr, kt, ior):
                continue
            out[name] = Material(name=name, color=color, ka=ka, kd=kd, ks=ks, n=n, kr=kr, kt=kt,  # type: ignore[arg-type]
                                 ior=ior)  # type: ignore[arg-type]
        return out

    def objects(self, value: Any, materials: Mapping[str, Material]) -> list[SceneObject]:
        if value is None:
            self.err("object", "missing; expected at least one [[object]]")
            return []
        if not isinstance(value, list):
            self.err("object", f"expected an array of tables ([[object]]), got {_describe(value)}")
            return []
        out: list[SceneObject] = []
        for i, o in enumerate(value):
            w = f"object[{i}]"
            if not isinstance(o, dict):
                self.err(w, f"expected a table, got {_describe(o)}")
                continue
            kind = self.string(o, "type", w, required=True)
            mat = self.string(o, "material", w, required=True)
            reported = f"material.{mat}"  # a material that failed validation is not "unknown" as well
            if mat is not None and mat not in materials and not any(
                    e.field == reported or e.field.startswith(reported + ".") for e in self.errors):
                known = ", ".join(sorted(materials)) or "none defined"
                self.err(f"{w}.material", f"unknown material {mat!r}; expected one of: {known}")
                mat = None
            if kind == "sphere":
                self.unknown_keys(o, ["type", "material", "center", "radius"], w)
                center = self.vec3(o, "center", w, required=True)
                radius = self.number(o, "radius", w, required=True, minimum=0.0, strict_min=True,
                                     maximum=MAX_COORDINATE)
                if center is not None and radius is not None and mat is not None:
                    out.append(Sphere(center=center, radius=radius, material=mat))
            elif kind == "plane":
                self.unknown_keys(o, ["type", "material", "point", "normal"], w)
                point = self.vec3(o, "point", w, required=True)
                normal = self.vec3(o, "normal", w, required=True)
                if normal is not None and _norm(normal) == 0.0:
                    self.err(f"{w}.normal", "expected a non-zero vector, got a zero normal")
                    normal = None
                if point is not None and normal is not None and mat is not None:
                    out.append(Plane(point=point, normal=_unit(normal), material=mat))
            elif kind == "polygon":
                self.unknown_keys(o, ["type", "material", "vertices"], w)
                verts = self.polygon_vertices(o, w)
                if verts is not None and mat is not None:
                    out.append(Polygon(vertices=verts, material=mat))
            elif kind == "mesh":
                mesh = self.mesh(o, w, mat, materials)
                if mesh is not None:
                    out.append(mesh)
            elif kind is not None:
                self.err(f"{w}.type", f"expected \"sphere\", \"plane\", \"polygon\" or \"mesh\", got {kind!r}")
        if not out and not self.errors:
            self.err("object", "expected at least one [[object]]")
        return out

    def mesh(self, o: Mapping[str, Any], w: str, mat: str | None,
             materials: Mapping[str, Material]) -> Mesh | None:
        """A mesh object from one of three sources (module doc): ``file`` (read, transformed, validated),
        inline ``vertices``/``triangles`` (world space: ``Scene.to_dict()``'s form) or ``geometry`` (a digest
        in the mesh store: ``Scene.to_toml()``'s form)."""
        self.unknown_keys(o, ["type", "material", "file", "geometry", "vertices", "triangles", "triangle_materials",
                              "smooth", "scale", "rotate", "translate", "matrix"], w)
        smooth = o.get("smooth", False)
        if not isinstance(smooth, bool):
            self.err(f"{w}.smooth", f"expected true or false, got {_describe(smooth)}")
            return None
        if smooth:
            self.err(f"{w}.smooth", "smooth shading (vertex normals) is not supported: every engine renders "
                                    "meshes flat (geometric normal (b − a) × (c − a)); remove smooth or set false")
            return None
        file = self.string(o, "file", w)
        path: Path | None = None
        keep: Any = None
        try:
            if "vertices" in o or "triangles" in o:
                geo, keep = build_geometry(o.get("vertices", ()), o.get("triangles", ()), transform_matrix(o),
                                           max_coordinate=MAX_COORDINATE)
            elif "geometry" in o:
                digest = self.string(o, "geometry", w)
                if digest is None:
                    return None
                held = mesh_store.get(digest)
                if held is None:
                    self.err(f"{w}.geometry", f"mesh {digest[:23]}… is not in this process's mesh store (a scene "
                                              "written by to_toml() names its meshes by digest: read the original "
                                              "scene file, or install the cell's meshes first)")
                    return None
                geo = held
            elif file is not None:
                p = Path(file)
                if not p.is_absolute():
                    if self.base is None:
                        self.err(f"{w}.file", f"{file}: a relative mesh path needs the scene file's location "
                                              "(this scene was given as text); give an absolute path")
                        return None
                    p = self.base / p
                path = p
                geo, keep = load_mesh(p, o, max_coordinate=MAX_COORDINATE)
            else:
                self.err(f"{w}.file", "missing; expected the mesh file (.ply or .obj, relative to the scene file)")
                return None
        except MeshError as exc:
            where = "file" if path is not None and exc.field in ("file", "vertices", "triangles") else exc.field
            self.err(f"{w}.{where}", exc.message)
            return None
        tm = self.triangle_materials(o, w, materials, keep, geo.triangle_count)
        if tm is False or mat is None:
            return None
        geo = mesh_store.put(geo)
        if path is not None:
            path = path.resolve()
        if tm:
            mat = tm[0]  # Mesh doc: with per-triangle materials, `material` is its first triangle's
        return Mesh(geometry=geo, material=mat, triangle_materials=tm or None, file=file, path=path)

    def triangle_materials(self, o: Mapping[str, Any], w: str, materials: Mapping[str, Material], keep: Any,
                           count: int) -> tuple[str, ...] | None | bool:
        """``triangle_materials`` (one name per triangle given, zero-area ones dropped with their triangle),
        None when absent, False after an error."""
        if "triangle_materials" not in o:
            return None
        raw = o["triangle_materials"]
        given = count if keep is None else len(keep)
        path = f"{w}.triangle_materials"
        if not isinstance(raw, list | tuple) or len(raw) != given or not all(isinstance(x, str) for x in raw):
            self.err(path, f"expected an array of {given} material names (one per triangle), got {_describe(raw)}")
            return False
        unknown = sorted(set(raw) - set(materials))
        if unknown:
            self.err(path, f"unknown materials {', '.join(map(repr, unknown[:5]))}; expected names of "
                           "[material.NAME] tables")
            return False
        names = tuple(raw) if keep is None else tuple(x for x, k in zip(raw, keep, strict=True) if k)
        return names

    def polygon_vertices(self, o: Mapping[str, Any], w: str) -> tuple[Vec3, ...] | None:
        path = f"{w}.vertices"
        raw = o.get("vertices")
        if raw is None:
            self.err(path, "missing; expected an array of ≥ 3 [x, y, z] vertices")
            return None
        if not isinstance(raw, list) or len(raw) < 3:
            self.err(path, f"expected an array of ≥ 3 [x, y, z] vertices, got {_describe(raw)}")
            return None
        verts = []
        for j, v in enumerate(raw):
            p = self.vec3_value(v, f"{path}[{j}]")
            if p is None:
                return None
            verts.append(p)
        extent = max(_norm(_sub(a, b)) for a in verts for b in verts)
        for j in range(len(verts)):  # every pair: a repeated vertex anywhere makes the polygon non-simple
            for k in range(j + 1, len(verts)):
                if _norm(_sub(verts[j], verts[k])) <= COINCIDENT_TOL * extent:
                    self.err(path, f"vertices {j} and {k} coincide; expected distinct vertices")
                    return None
        nrm = _newell_normal(verts)
        area2 = _norm(nrm)
        if extent == 0.0 or area2 <= 1e-12 * extent * extent:
            self.err(path, "degenerate polygon (zero area); expected ≥ 3 non-collinear vertices")
            return None
        unit_n = _unit(nrm)
        for j, p in enumerate(verts):
            dist = abs(_dot(_sub(p, verts[0]), unit_n))
            if dist > PLANAR_TOL * extent:
                self.err(path, f"non-planar polygon: vertex {j} is {dist:.3g} off the plane of the others; "
                               "expected all vertices in one plane")
                return None
        crossing = _crossing_edges(verts, unit_n, extent)
        if crossing is not None:
            (a0, a1), (b0, b1) = crossing
            self.err(path, f"self-intersecting polygon: edges {a0}–{a1} and {b0}–{b1} cross or touch; "
                           "expected a simple polygon (edges meet only at their shared vertices)")
            return None
        return tuple(verts)

    def thresholds(self, value: Any) -> dict[str, dict[str, float]]:
        if not isinstance(value, dict):
            self.err("thresholds", f"expected a table of [thresholds.RENDERER], got {_describe(value)}")
            return {}
        out: dict[str, dict[str, float]] = {}
        for renderer, t in value.items():
            w = f"thresholds.{renderer}"
            if not isinstance(t, dict):
                self.err(w, f"expected a table, got {_describe(t)}")
                continue
            self.unknown_keys(t, THRESHOLD_KEYS, w)
            vals = {}
            for key in t:
                if key in THRESHOLD_KEYS:
                    x = self.number(t, key, w, maximum=None)
                    if x is not None:
                        vals[key] = x
            out[renderer] = vals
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


def radiance_bound(scene: Scene) -> tuple[float, str]:
    """An upper bound of every pixel's radiance (any channel) under the lecture model, and where it is reached.

    With N·L, N·H, S_i and f_att all ≤ 1, a hit on material m returns at most
    ``local_m = max(I_a)·ka·max(O_d) + Σ_i max(I_p,i)·(kd·max(O_d) + ks)`` plus ``w_m·G`` for the secondary
    rays, where ``G`` bounds the next generation and ``w_m = kr + kt`` (``max(kr + kt, 1)`` when ``kt > 0``:
    total internal reflection replaces both terms by one mirror ray of weight 1). A miss returns
    ``B = max(background)``. Generation 1 (local only): ``G_1 = max(B, max_m local_m)``; then
    ``G_d = max(B, max_m (local_m + w_m·G_{d−1}))`` up to ``max_depth``. Box filtering cannot exceed it.
    """
    amb = max(scene.ambient)
    light_sum = sum(max(li.intensity) for li in scene.lights)
    mats = scene.used_materials()
    local = {m.name: amb * m.ka * max(m.color) + light_sum * (m.kd * max(m.color) + m.ks) for m in mats}
    weight = {m.name: (max(m.kr + m.kt, 1.0) if m.kt > 0 else m.kr) for m in mats}
    g, where = max(scene.background), "scene.background"
    for depth in range(1, scene.max_depth + 1):
        best, best_where = max(scene.background), "scene.background"
        for m in mats:
            v = local[m.name] + (weight[m.name] * g if depth > 1 else 0.0)
            if v > best:
                best, best_where = v, f"material.{m.name} after {depth} generation{'s' if depth > 1 else ''}"
        g, where = best, best_where
    return g, where


# ---------------------------------------------------------------------------------------------------------
# TOML writing (the standard library reads TOML but does not write it)


def dict_to_toml(d: Mapping[str, Any]) -> str:
    """Write the scene schema as TOML: tables, arrays of tables, numbers, strings and arrays of those."""
    lines: list[str] = []

    def emit_table(header: str, table: Mapping[str, Any]) -> None:
        lines.append(header)
        for k, v in table.items():
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        lines.append("")

    emit_table("[scene]", d["scene"])
    emit_table("[camera]", d["camera"])
    for li in d.get("light", []):
        emit_table("[[light]]", li)
    for name, m in d["material"].items():
        emit_table(f"[material.{_toml_key(name)}]", m)
    for o in d["object"]:
        by_digest = o.get("type") == "mesh" and any(k in o for k in ("vertices", "triangles", "geometry"))
        emit_table("[[object]]", _mesh_by_digest(o) if by_digest else o)  # a file-form mesh stays as written
    for renderer, t in d.get("thresholds", {}).items():
        emit_table(f"[thresholds.{_toml_key(renderer)}]", t)
    return "\n".join(lines)


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write a non-finite number to a scene file: {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


# ---------------------------------------------------------------------------------------------------------
# Small vector helpers (validation only; the tracers have their own kernels)


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    if isinstance(value, dict):
        return "a table"
    return f"{type(value).__name__} {value!r}"


def _sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a: Vec3) -> float:
    return math.sqrt(_dot(a, a))


def _unit(a: Vec3) -> Vec3:
    n = _norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def _crossing_edges(verts: list[Vec3], unit_n: Vec3,
                    extent: float) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """The first pair of non-adjacent edges of a planar polygon that cross or touch (None: it is simple).

    Works in the 2-D projection that drops the normal's dominant axis; orientations within a relative
    tolerance of zero count as touching (a collinear overlap is a crossing)."""
    n = len(verts)
    if n < 4:
        return None
    drop = max(range(3), key=lambda i: abs(unit_n[i]))
    keep = [i for i in range(3) if i != drop]
    o = verts[0]
    pts = [((v[keep[0]] - o[keep[0]]) / extent, (v[keep[1]] - o[keep[1]]) / extent) for v in verts]
    eps = 1e-12

    def orient(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> int:
        d = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(d) <= eps else (1 if d > 0 else -1)

    def on_segment(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> bool:
        return (min(a[0], b[0]) - eps <= c[0] <= max(a[0], b[0]) + eps
                and min(a[1], b[1]) - eps <= c[1] <= max(a[1], b[1]) + eps)

    for i in range(n):
        p, q = pts[i], pts[(i + 1) % n]
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # adjacent through vertex 0
            r, s = pts[j], pts[(j + 1) % n]
            o1, o2, o3, o4 = orient(p, q, r), orient(p, q, s), orient(r, s, p), orient(r, s, q)
            if (o1 * o2 < 0 and o3 * o4 < 0) or (o1 == 0 and on_segment(p, q, r)) or (
                    o2 == 0 and on_segment(p, q, s)) or (o3 == 0 and on_segment(r, s, p)) or (
                    o4 == 0 and on_segment(r, s, q)):
                return (i, (i + 1) % n), (j, (j + 1) % n)
    return None


def _newell_normal(verts: Iterable[Vec3]) -> Vec3:
    """Newell's method: the area-weighted normal of a planar polygon (length = 2 × area), right-hand rule."""
    vs = list(verts)
    o = vs[0]
    vs = [_sub(v, o) for v in vs]  # relative to the first vertex: exact for polygons far from the origin
    nx = ny = nz = 0.0
    for i, a in enumerate(vs):
        b = vs[(i + 1) % len(vs)]
        nx += (a[1] - b[1]) * (a[2] + b[2])
        ny += (a[2] - b[2]) * (a[0] + b[0])
        nz += (a[0] - b[0]) * (a[1] + b[1])
    return (nx, ny, nz)
