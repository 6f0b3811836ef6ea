"""The JSON input of a command engine: the validated scene, normalised, and its published JSON Schema.

A tracer in any language reads one document (``input = "json"``)::

    {"schema": "rtbench.scene", "version": 2,
     "scene":  {"name", "description", "max_depth", "ambient", "background", "ray_attenuation"?},
     "camera": {"eye", "look_at", "up", "fov", "width", "height", "samples"},
     "light":  [{"position", "intensity", "attenuation"}],
     "material": {NAME: {"color", "ka", "kd", "ks", "n", "kr", "kt", "ior"}},
     "object": [{"type": "sphere", "center", "radius", "material"}
              | {"type": "plane", "point", "normal", "material"}
              | {"type": "polygon", "vertices", "normals"?, "material"}
              | {"type": "mesh", "file", "material", "triangle_materials"?, "smooth"?}
              | {"type": "cylinder", "base", "apex", "radius", "material"}
              | {"type": "cone", "base", "base_radius", "apex", "apex_radius", "material"}]}

It is :meth:`harness.scene.Scene.to_dict` (the reference tracer's own input: every default filled in, ``kr``
resolved to ``ks`` where the file left it out, plane normals unit length) plus the two header fields, without
the scene's ``[thresholds]`` (they are the harness's, not the tracer's). ``version`` is
:data:`SCHEMA_VERSION`; it changes only when a field changes meaning or a required field is added (a tracer
should refuse a version it does not know). A ``mesh`` object's ``file`` is a binary little-endian PLY that
rtbench writes into ``{workdir}`` (:mod:`harness.scene.mesh_export`: ``meshes/<digest>.ply``, path relative to
``{scene}``'s directory), in **world space** (the scene file's transform already applied, so the object has no
``transform``), ``double`` x, y, z and ``int`` vertex indices in the scene's triangle order (front face
counter-clockwise, normal (b − a) × (c − a)). It is written from the geometry the cell carries, so it is there on
a Dask worker that never saw the original file. ``triangle_materials`` (one material name per triangle) is
present only when the scene gives one. ``"smooth": true`` (version 2) says the mesh is smooth shaded: its PLY
then holds ``double nx ny nz`` after x y z, the raw world vertex normals (normalise each, as for polygons).

A polygon's ``normals`` (version 2; one per vertex, as the scene gave them: **not** normalised) make it a smooth
patch: the triangles of rtbench's canonical ear clipping (``reference_tracer/triangulate.py`` states the
algorithm step by step), each shaded with ``N_s = normalize(b0 n̂_a + b1 n̂_b + b2 n̂_c)`` of the hit's
barycentric weights and the unit vertex normals (normalise each first), a zero sum giving the geometric normal;
the geometric normal still decides entering/leaving (README "Smooth patches" has every rule). Version 1 had no
``normals``: a version-1 reader would silently render such a polygon flat, hence the new version.

``cylinder`` and ``cone`` (version 2) are **open** (no end caps): the
points at distance ``r(s) = base_radius + (apex_radius − base_radius)·s/h`` from the axis at axial distance
``s ∈ [0, h]`` from ``base`` (``h = |apex − base|``; a cylinder has ``r = radius``), geometric normal away from
the axis; a ray that sees the inside is leaving.

Conventions are the scene files' (README "Conventions"): right-handed, y up, ``fov`` vertical in degrees, linear
RGB, a polygon's normal by the right-hand rule of its vertex order, the lecture model of docs/TEAM.md.
"""

from __future__ import annotations

from typing import Any

from harness.scene import MAX_DEPTH, MAX_IMAGE_SIDE, MAX_SAMPLES, Scene

SCHEMA_ID = "rtbench.scene"
#: The version field of the JSON input (see the module doc for when it changes). 2 (issue 26): polygon normals,
#: smooth meshes, and the object types ``cylinder`` and ``cone``.
SCHEMA_VERSION = 2
SCHEMA_URI = "https://json-schema.org/draft/2020-12/schema"


def scene_document(scene: Scene) -> dict[str, Any]:
    """The JSON input for ``scene`` (module doc): ``{"schema", "version"}`` + the canonical scene dict, each
    mesh as the file :func:`harness.scene.mesh_export.export_meshes` writes."""
    from harness.scene.mesh_export import file_form_dict, mesh_files

    d = file_form_dict(scene, mesh_files(scene))
    d.pop("thresholds", None)
    return {"schema": SCHEMA_ID, "version": SCHEMA_VERSION, **d}


def _vec3(description: str, minimum: float | None = None) -> dict[str, Any]:
    item: dict[str, Any] = {"type": "number"}
    if minimum is not None:
        item["minimum"] = minimum
    return {"type": "array", "items": item, "minItems": 3, "maxItems": 3, "description": description}


def _number(description: str, **bounds: float) -> dict[str, Any]:
    return {"type": "number", "description": description, **bounds}


def _object(properties: dict[str, Any], required: list[str] | None = None) -> dict[str, Any]:
    return {"type": "object", "properties": properties, "required": list(properties) if required is None
            else required, "additionalProperties": False}


def schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of :func:`scene_document` (``rtbench schema scene`` prints it)."""
    material_ref = {"type": "string", "description": "a key of \"material\""}
    sphere = _object({"type": {"const": "sphere"}, "center": _vec3("centre"),
                      "radius": _number("radius", exclusiveMinimum=0), "material": material_ref})
    plane = _object({"type": {"const": "plane"}, "point": _vec3("a point of the plane"),
                     "normal": _vec3("geometric normal, unit length"), "material": material_ref})
    polygon = _object({"type": {"const": "polygon"},
                       "vertices": {"type": "array", "items": _vec3("vertex"), "minItems": 3,
                                    "description": "a planar simple polygon (convex or concave); its normal "
                                                   "follows the vertex order by the right-hand rule"},
                       "normals": {"type": "array", "items": _vec3("vertex normal, non-zero, as given (not "
                                                                   "normalised)"), "minItems": 3,
                                   "description": "optional, one per vertex: a smooth patch (module doc)"},
                       "material": material_ref}, required=["type", "vertices", "material"])
    mesh = _object({"type": {"const": "mesh"},
                    "file": {"type": "string", "description": "binary little-endian PLY in world space "
                                                              "(double x y z, int vertex_indices), relative to "
                                                              "the input file (rtbench writes it in {workdir})"},
                    "material": material_ref,
                    "triangle_materials": {"type": "array", "items": {"type": "string"},
                                           "description": "one material name per triangle (overrides "
                                                          "material)"},
                    "smooth": {"const": True, "description": "smooth shaded: the PLY has double nx ny nz "
                                                             "(raw world vertex normals) after x y z"}},
                   required=["type", "file", "material"])
    cylinder = _object({"type": {"const": "cylinder"}, "base": _vec3("centre of one end"),
                        "apex": _vec3("centre of the other end (≠ base)"),
                        "radius": _number("radius (open: no end caps)", exclusiveMinimum=0),
                        "material": material_ref})
    cone = _object({"type": {"const": "cone"}, "base": _vec3("centre of the base end"),
                    "base_radius": _number("radius at base (≥ 0; not both radii 0)", minimum=0),
                    "apex": _vec3("centre of the apex end (≠ base)"),
                    "apex_radius": _number("radius at apex (0: a true cone); open: no end caps", minimum=0),
                    "material": material_ref})
    scene_props = {"name": {"type": "string", "pattern": "^[a-z0-9-]+$"},
                   "description": {"type": "string"},
                   "max_depth": {"type": "integer", "minimum": 1, "maximum": MAX_DEPTH,
                                 "description": "ray generations; the primary ray is generation 1"},
                   "ambient": _vec3("I_a", 0), "background": _vec3("radiance of rays that miss", 0),
                   "ray_attenuation": _vec3("[c1, c2, c3] of w(d) on reflected and refracted rays (absent: off)",
                                            0)}
    return {
        "$schema": SCHEMA_URI,
        "$id": f"urn:rtbench:schema:scene:{SCHEMA_VERSION}",
        "title": "rtbench scene (JSON input of a command engine)",
        "description": "The validated scene, every default filled in (harness/engines/command/scene_json.py).",
        "type": "object",
        "required": ["schema", "version", "scene", "camera", "light", "material", "object"],
        "additionalProperties": False,
        "properties": {
            "schema": {"const": SCHEMA_ID},
            "version": {"const": SCHEMA_VERSION},
            "scene": _object(scene_props, required=["name", "description", "max_depth", "ambient",
                                                    "background"]),
            "camera": _object({"eye": _vec3("eye point"), "look_at": _vec3("point looked at"),
                               "up": _vec3("up vector"),
                               "fov": _number("vertical field of view, degrees", exclusiveMinimum=0,
                                              exclusiveMaximum=180),
                               "width": {"type": "integer", "minimum": 1, "maximum": MAX_IMAGE_SIDE},
                               "height": {"type": "integer", "minimum": 1, "maximum": MAX_IMAGE_SIDE},
                               "samples": {"type": "integer", "minimum": 1, "maximum": MAX_SAMPLES,
                                           "description": "n: an n×n grid of sub-pixel centres, box-filtered"}}),
            "light": {"type": "array", "items": _object({
                "position": _vec3("position"), "intensity": _vec3("I_p", 0),
                "attenuation": _vec3("[c1, c2, c3]: f_att = min(1, 1/(c1 + c2 d + c3 d²))", 0)})},
            "material": {"type": "object", "propertyNames": {"pattern": "^[A-Za-z0-9_-]+$"},
                         "additionalProperties": _object({
                             "color": _vec3("O_d", 0), "ka": _number("ka", minimum=0),
                             "kd": _number("kd", minimum=0), "ks": _number("ks", minimum=0),
                             "n": _number("specular exponent", exclusiveMinimum=0),
                             "kr": _number("kr (the file's default is ks)", minimum=0),
                             "kt": _number("kt", minimum=0, maximum=1),
                             "ior": _number("index of refraction", exclusiveMinimum=0)})},
            "object": {"type": "array", "minItems": 1,
                       "items": {"oneOf": [sphere, plane, polygon, mesh, cylinder, cone]}},
        },
    }
