"""The rtbench scene model: a scene file, validated into an immutable :class:`Scene`.

A file is read by the reader of its format into nested dicts of the one scene schema (the TOML layout), the
validator checks that dict field by field and builds the :class:`Scene`, and ``Scene.to_dict()`` gives the
canonical, fully defaulted dict back (the reference tracer's input). Modules (one concept each):

* :mod:`~harness.scene.model` — the frozen dataclasses (:class:`Camera`, :class:`Light`, :class:`Material`,
  :class:`Sphere`, :class:`Plane`, :class:`Polygon`, :class:`Mesh`, the open :class:`Cylinder` and
  :class:`Cone` (``OpenCone``), :class:`Scene`), what a scene uses
  (``uses_reflection`` …), ``to_dict`` / ``to_toml`` / ``content_hash``, and the lecture model's
  :func:`ray_attenuation_weight`; the world, camera and normal conventions;
* :mod:`~harness.scene.errors` — :class:`FieldError` (file, field, what was expected) and :class:`SceneError`
  (all of a file's errors), the only exception a reader or the validator raises for bad input;
* :mod:`~harness.scene.validate` — :func:`scene_from_dict`: the schema checked field by field, every error
  collected (names, vectors, materials, polygons, meshes, :data:`THRESHOLD_KEYS`);
* :mod:`~harness.scene.bounds` — the value bounds (:data:`MAX_COORDINATE`, :data:`MAX_SCALAR`,
  :data:`MAX_RADIANCE`, image side, samples, depth) and :func:`radiance_bound`;
* :mod:`~harness.scene.files` — scene files: :data:`READERS` (suffix → reader, the one table of formats),
  :func:`load_scene` (reads a file with the reader of its suffix), :func:`collect_scene_files` (the scene
  files of named directories, :data:`SCENE_PATTERNS`, never the project file ``rtbench.toml``);
* :mod:`~harness.scene.toml_format` — the TOML format: its fields, :func:`parse_scene` (the ``*.toml``
  reader) and :func:`dict_to_toml` (writing);
* :mod:`~harness.scene.nff_format` — the NFF format (Haines's Neutral File Format): :func:`parse_nff` (the
  ``*.nff`` reader, vectorised), the mapping to the lecture model, the ``[nff]`` options, and
  ``scene_to_nff`` (writing, for command engines with ``input = "nff"``);
* :mod:`~harness.scene.polygons` — polygons as arrays: :class:`PolygonSet` (a run of consecutive polygons),
  :class:`ObjectList` (``Scene.objects``: its runs held as sets, Polygon objects on access) and the vectorised
  polygon checks;
* :mod:`~harness.scene.mesh` — triangle meshes: reading PLY/OBJ, the object transform, validation, the digest;
* :mod:`~harness.scene.mesh_store` — meshes by digest in this process, and their transport to workers;
* :mod:`~harness.scene.mesh_export` — world-space PLY files of a scene's meshes, for programs that read files;
* :mod:`~harness.scene.vectors` — the small vector helpers of validation and :attr:`Polygon.normal`.

The names below are the public API (``from harness.scene import load_scene, Scene, SceneError, …``).
"""

from __future__ import annotations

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
from harness.scene.files import READERS, SCENE_PATTERNS, collect_scene_files, load_scene, scene_files_in
from harness.scene.model import (
    Camera,
    Cone,
    Cylinder,
    Light,
    Material,
    Mesh,
    OpenCone,
    Plane,
    Polygon,
    Scene,
    SceneObject,
    Sphere,
    ray_attenuation_at_infinity,
    ray_attenuation_weight,
)
from harness.scene.toml_format import dict_to_toml, parse_scene
from harness.scene.validate import (
    COINCIDENT_TOL,
    MATERIAL_NAME_RE,
    PLANAR_TOL,
    SCENE_NAME_RE,
    THRESHOLD_KEYS,
    scene_from_dict,
)
from harness.scene.vectors import Vec3

__all__ = [
    "COINCIDENT_TOL", "MATERIAL_NAME_RE", "MAX_COORDINATE", "MAX_DEPTH", "MAX_IMAGE_SIDE", "MAX_RADIANCE",
    "MAX_SAMPLES", "MAX_SCALAR", "PLANAR_TOL", "READERS", "SCENE_NAME_RE", "SCENE_PATTERNS", "THRESHOLD_KEYS",
    "Camera", "Cone", "Cylinder", "FieldError", "Light", "Material", "Mesh", "OpenCone", "Plane", "Polygon",
    "Scene", "SceneError", "SceneObject", "Sphere", "Vec3", "collect_scene_files", "dict_to_toml", "load_scene",
    "parse_scene", "radiance_bound",
    "ray_attenuation_at_infinity", "ray_attenuation_weight", "scene_files_in", "scene_from_dict",
]
