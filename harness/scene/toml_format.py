"""The TOML scene format: reading a scene file's text (:func:`parse_scene`, the reader
:func:`~harness.scene.files.load_scene` calls for ``*.toml``) and writing one (:func:`dict_to_toml`, what
:meth:`Scene.to_toml() <harness.scene.model.Scene.to_toml>` returns).

The file format (fields fixed by the scene-format contract; unknown keys are errors)::

    [scene]   name, description, max_depth, ambient, background, ray_attenuation = [c1, c2, c3] (optional)
    [camera]  eye, look_at, up, fov, width, height, samples
    [[light]] position, intensity, attenuation = [c1, c2, c3]   # f_att = min(1, 1/(c1 + c2 d + c3 d²))
    [material.NAME] color, ka, kd, ks, n, kr (= ks), kt, ior
    [[object]] type = "sphere" (center, radius) | "plane" (point, normal) | "polygon" (vertices)
               | "cylinder" (base, apex, radius: open, no caps)
               | "cone" (base, base_radius, apex, apex_radius: open; radii ≥ 0, not both 0; apex_radius 0 is a
                 true cone; negative radii, NFF's "inside only", are refused)
               | "mesh" (file = "x.ply" | "x.obj" relative to the scene file; optional scale, rotate, translate or
                 matrix; optional triangle_materials), material
    [thresholds.RENDERER] psnr, flip_mean, ... (read by the comparison suite)

A mesh (:mod:`harness.scene.mesh`: reading, transform, validation, digest; :mod:`harness.scene.mesh_store`: by digest)
is held as world-space arrays; ``to_dict()`` gives them as ``vertices`` (V, 3) float64 and ``triangles`` (T, 3)
int32 (the reference tracer's input), ``to_toml()`` names them by digest (``geometry = "sha256:…"``), and
:func:`scene_from_dict` accepts all three forms (``file``, inline arrays, ``geometry``).
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from harness.scene.errors import FieldError, SceneError
from harness.scene.model import Scene, _mesh_by_digest
from harness.scene.validate import scene_from_dict


def parse_scene(text: str, label: str = "<scene>", default_name: str | None = None,
                source: Path | None = None) -> Scene:
    """Parse and validate scene TOML text; ``label`` names the file in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError([FieldError(label, "", f"not valid TOML: {exc}")]) from None
    return scene_from_dict(data, label, default_name=default_name, source=source)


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
