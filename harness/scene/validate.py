"""The validator: a scene given as nested dicts (the TOML schema, whatever file format it was read from) checked
field by field and built into a :class:`~harness.scene.model.Scene` (:func:`scene_from_dict`).

Every validation error names the file, the field (``object[2].radius``) and what was expected; all errors of a
file are collected and raised together as one :class:`SceneError`.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from harness.scene import mesh_store
from harness.scene.bounds import (
    MAX_COORDINATE,
    MAX_DEPTH,
    MAX_IMAGE_SIDE,
    MAX_RADIANCE,
    MAX_SAMPLES,
    MAX_SCALAR,
    radiance_bound,
)
from harness.scene.errors import FieldError, SceneError
from harness.scene.mesh import MeshError, build_geometry, load_mesh, transform_matrix
from harness.scene.model import (
    Camera,
    Cone,
    Cylinder,
    Light,
    Material,
    Mesh,
    Plane,
    Scene,
    SceneObject,
    Sphere,
)
from harness.scene.polygons import PolygonBlock, PolygonSet, merge_runs, validate_polygons
from harness.scene.vectors import Vec3, _cross, _dot, _norm, _sub, _unit

# Used with fullmatch: re.match with "$" would accept a trailing newline ("abc\n").
SCENE_NAME_RE = re.compile(r"[a-z0-9-]+")
MATERIAL_NAME_RE = re.compile(r"[A-Za-z0-9_-]+")

#: Relative tolerance of the planarity test: every vertex lies within PLANAR_TOL·(polygon extent) of the plane.
PLANAR_TOL = 1e-6
#: Planarity allowance for coordinates printed with six significant digits (``%g``: NFF, SPD, most hand-written
#: files): rounding moves each coordinate by ≤ 5e-6 of its own magnitude, so a vertex by ≤ 5e-6·√3·M (M = the
#: polygon's largest |coordinate|). A vertex's distance to the plane through vertex 0 with Newell's normal then
#: errs by its own and vertex 0's displacement plus the normal's tilt times the extent (about two displacements
#: more for a well-shaped polygon): 4 displacements. A vertex may be off the plane by
#: max(PLANAR_TOL·extent, PRINTED_PLANAR_TOL·M).
PRINTED_PLANAR_TOL = 4 * 5e-6 * math.sqrt(3)
#: Two vertices closer than COINCIDENT_TOL·(polygon extent) are coincident. The same tolerance makes a cylinder's
#: or cone's base and apex coincide: ``|apex − base| ≤ COINCIDENT_TOL·max(‖base‖∞, ‖apex‖∞, radii)`` (its axis
#: would then be shorter than the rounding of its own coordinates in float64, ≈1.1e-16 of them, by 4 orders).
COINCIDENT_TOL = 1e-12
#: The error for a negative radius (NFF 3.9: a negative radius means "only the inside visible").
NEGATIVE_RADIUS = "expected ≥ 0; NFF's negative radii (inside-only surfaces) are not supported"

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
            ior = self.number(m, "ior", w, 1.0, minimum=0.0)  # 0 only where kt = 0 (unused; NFF/SPD write it)
            if ior == 0.0 and kt is not None and kt != 0.0:
                self.err(f"{w}.ior", "expected an index of refraction > 0 where kt > 0 (ior = 0 is accepted only "
                                     "where kt = 0: it is then unused)")
                ior = None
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
        out: list[Any] = []
        k = 0  # the object's index in the scene (a PolygonBlock is len(block) objects)
        for o in value:
            i, w = k, f"object[{k}]"
            k += len(o) if isinstance(o, PolygonBlock) else 1
            if isinstance(o, PolygonBlock):
                block = self.polygon_block(o, i, materials)
                if block is not None:
                    out.append(block)
                continue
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
                radius = self.radius(o, "radius", w)
                if radius is not None and radius == 0.0:
                    self.err(f"{w}.radius", f"expected a number > 0, got {o['radius']!r}")
                    radius = None
                if center is not None and radius is not None and mat is not None:
                    out.append(Sphere(center=center, radius=radius, material=mat))
            elif kind in ("cylinder", "cone"):
                quadric = self.open_cone(o, w, kind, mat)
                if quadric is not None:
                    out.append(quadric)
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
                self.unknown_keys(o, ["type", "material", "vertices", "normals"], w)
                verts = self.polygon_vertices(o, w)
                normals = self.polygon_normals(o, w, len(verts)) if verts is not None else None
                if verts is not None and normals is not False and mat is not None:
                    out.append(_Pending(i, verts, mat, normals or None))
            elif kind == "mesh":
                mesh = self.mesh(o, w, mat, materials)
                if mesh is not None:
                    out.append(mesh)
            elif kind is not None:
                self.err(f"{w}.type", "expected \"sphere\", \"plane\", \"polygon\", \"mesh\", \"cylinder\" or "
                                      f"\"cone\", got {kind!r}")
        if not out and not self.errors:
            self.err("object", "expected at least one [[object]]")
        return self.polygon_runs(out)

    def polygon_block(self, b: PolygonBlock, first: int, materials: Mapping[str, Material]
                      ) -> tuple[int, PolygonSet] | None:
        """A reader's block of polygons: coordinate bounds and materials (the geometry: :meth:`polygon_runs`)."""
        if b.normals is not None:  # raw, one per vertex (NFF pp): finite, |n|² a normal float64 (polygon_normals)
            n2 = np.einsum("ij,ij->i", b.normals, b.normals) if b.normals.shape == b.vertices.shape else None
            bad = np.flatnonzero(~np.isfinite(n2) | (n2 < sys.float_info.min)) if n2 is not None else [0]
            if len(bad):
                row = int(bad[0])
                k = int(np.searchsorted(b.offsets, row, side="right")) - 1
                self.err(f"object[{first + k}].normals[{row - int(b.offsets[k])}]",
                         "expected a finite, non-zero vector (|n| ≥ 1.5e-154, so that it can be normalised in "
                         "float64), one per vertex")
                return None
        used = np.unique(b.material_index).tolist()
        unknown = [b.materials[i] for i in used if b.materials[i] not in materials]
        if unknown:
            bad = [i for i in used if b.materials[i] in unknown]
            k = first + int(np.flatnonzero(np.isin(b.material_index, bad))[0])
            known = ", ".join(sorted(materials)) or "none defined"
            self.err(f"object[{k}].material", f"unknown material {unknown[0]!r}; expected one of: {known}")
            return None
        far = np.abs(b.vertices) > MAX_COORDINATE
        if far.any():
            row, col = (int(x) for x in np.argwhere(far)[0])
            k = int(np.searchsorted(b.offsets, row, side="right")) - 1
            self.err(f"object[{first + k}].vertices[{row - int(b.offsets[k])}][{col}]",
                     f"expected a coordinate with |x| ≤ {MAX_COORDINATE:g} (keeps every engine's image finite), got "
                     f"{b.vertices[row, col]!r}")
            return None
        return first, PolygonSet.build(b.vertices, b.offsets, b.materials, b.material_index, b.normals)

    def polygon_runs(self, out: list[Any]) -> list[SceneObject]:
        """Every maximal run of consecutive polygons as one validated :class:`PolygonSet` (module
        :mod:`harness.scene.polygons`); each invalid polygon's error names its object."""
        result: list[Any] = []
        run: list[Any] = []

        def flush() -> None:
            if not run:
                return
            sets: list[tuple[int, PolygonSet]] = []
            group: list[_Pending] = []
            for item in run:
                if isinstance(item, _Pending) and (not group or (item.index == group[-1].index + 1 and
                                                        (item.normals is None) == (group[-1].normals is None))):
                    group.append(item)
                    continue
                if group:
                    sets.append((group[0].index, PolygonSet.of(group)))
                    group = []
                if isinstance(item, _Pending):
                    group.append(item)
                else:
                    sets.append(item)
            if group:
                sets.append((group[0].index, PolygonSet.of(group)))
            for first, s in sets:
                bad = validate_polygons(s.vertices, s.offsets, PLANAR_TOL, PRINTED_PLANAR_TOL, COINCIDENT_TOL)
                if bad is not None:
                    self.err(f"object[{first + bad[0]}].vertices", bad[1])
            result.extend(merge_runs([s for _, s in sets]))
            run.clear()

        for o in out:
            if isinstance(o, _Pending | tuple):
                run.append(o)
            else:
                flush()
                result.append(o)
        flush()
        return result

    def radius(self, o: Mapping[str, Any], key: str, w: str) -> float | None:
        """A radius: a number in [0, MAX_COORDINATE]; a negative one gets the NFF message (:data:`NEGATIVE_RADIUS`)."""
        value = o.get(key)
        if isinstance(value, int | float) and not isinstance(value, bool) and value < 0:
            self.err(f"{w}.{key}", f"{NEGATIVE_RADIUS}, got {value!r}")
            return None
        return self.number(o, key, w, required=True, minimum=0.0, maximum=MAX_COORDINATE)

    def open_cone(self, o: Mapping[str, Any], w: str, kind: str, mat: str | None) -> Cylinder | Cone | None:
        """``type = "cylinder"`` (base, apex, radius > 0) or ``"cone"`` (base, base_radius, apex, apex_radius:
        each ≥ 0, not both 0), open (no caps); base and apex must not coincide (:data:`COINCIDENT_TOL`)."""
        keys = ["radius"] if kind == "cylinder" else ["base_radius", "apex_radius"]
        self.unknown_keys(o, ["type", "material", "base", "apex", *keys], w)
        base = self.vec3(o, "base", w, required=True)
        apex = self.vec3(o, "apex", w, required=True)
        radii = [self.radius(o, k, w) for k in keys]
        if any(r is None for r in radii):
            return None
        if max(radii) == 0.0:  # type: ignore[type-var]
            if kind == "cylinder":
                self.err(f"{w}.radius", f"expected a number > 0 (radius 0 is a line: no surface), got {o['radius']!r}")
            else:
                self.err(f"{w}.base_radius", "expected base_radius and apex_radius not both 0 (radii 0 are a line: "
                                             "no surface)")
            return None
        if base is None or apex is None:
            return None
        scale = max(max(map(abs, base)), max(map(abs, apex)), *radii)  # type: ignore[type-var]
        length = _norm(_sub(apex, base))
        if length <= COINCIDENT_TOL * scale:
            self.err(f"{w}.apex", f"coincides with {w}.base (axis length {length:.3g}); expected distinct "
                                  "centres (the axis defines the surface)")
            return None
        if mat is None:
            return None
        if kind == "cylinder":
            return Cylinder(base=base, apex=apex, radius=radii[0], material=mat)  # type: ignore[arg-type]
        return Cone(base=base, base_radius=radii[0], apex=apex, apex_radius=radii[1],  # type: ignore[arg-type]
                    material=mat)

    def mesh(self, o: Mapping[str, Any], w: str, mat: str | None,
             materials: Mapping[str, Material]) -> Mesh | None:
        """A mesh object from one of three sources (module doc): ``file`` (read, transformed, validated),
        inline ``vertices``/``triangles`` (world space: ``Scene.to_dict()``'s form) or ``geometry`` (a digest
        in the mesh store: ``Scene.to_toml()``'s form)."""
        self.unknown_keys(o, ["type", "material", "file", "geometry", "vertices", "triangles", "normals",
                              "triangle_materials", "smooth", "scale", "rotate", "translate", "matrix"], w)
        smooth = o.get("smooth", False)
        if not isinstance(smooth, bool):
            self.err(f"{w}.smooth", f"expected true or false, got {_describe(smooth)}")
            return None
        if "normals" in o and "vertices" not in o:
            self.err(f"{w}.normals", "vertex normals are given inline only with inline vertices; a mesh file's "
                                     "own normals are read with smooth = true")
            return None
        if smooth and "vertices" in o and "normals" not in o:
            self.err(f"{w}.smooth", "smooth = true needs vertex normals: inline \"normals\" (one per vertex)")
            return None
        file = self.string(o, "file", w)
        path: Path | None = None
        keep: Any = None
        try:
            if "vertices" in o or "triangles" in o:
                geo, keep = build_geometry(o.get("vertices", ()), o.get("triangles", ()), transform_matrix(o),
                                           max_coordinate=MAX_COORDINATE, normals=o.get("normals"))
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
        """A polygon table's vertices, each an [x, y, z] of bounded numbers (the geometric checks run on the whole
        run of polygons, vectorised: :meth:`polygon_runs`)."""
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
        return tuple(verts)

    def polygon_normals(self, o: Mapping[str, Any], w: str, count: int) -> tuple[Vec3, ...] | None | bool:
        """``normals``: one finite, non-zero [x, y, z] per vertex (|x| ≤ MAX_COORDINATE), kept as given (every
        engine normalises them); None when absent, False after an error."""
        if "normals" not in o:
            return None
        path = f"{w}.normals"
        raw = o["normals"]
        if not isinstance(raw, list) or len(raw) != count:
            self.err(path, f"expected an array of {count} [x, y, z] normals (one per vertex), got {_describe(raw)}")
            return False
        out = []
        for j, v in enumerate(raw):
            n = self.vec3_value(v, f"{path}[{j}]")
            if n is None:
                return False
            if _dot(n, n) < sys.float_info.min:  # |n|² must be a normal float64: normalisable in every engine
                self.err(f"{path}[{j}]", f"expected a non-zero vector (|n| ≥ 1.5e-154, so that it can be "
                                         f"normalised in float64), got {list(n)!r}")
                return False
            out.append(n)
        return tuple(out)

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


@dataclass(frozen=True)
class _Pending:
    """A polygon table read (vertices typed and bounded), waiting for its run's vectorised checks."""

    index: int
    vertices: tuple[Vec3, ...]
    material: str
    normals: tuple[Vec3, ...] | None = None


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
