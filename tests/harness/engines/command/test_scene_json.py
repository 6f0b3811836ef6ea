"""The JSON input and its published schema: every canonical scene's input validates, the schema rejects what
the scene validator rejects, a mesh object has its place, and ``rtbench schema scene`` prints it."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from harness.engines.command.scene_json import SCHEMA_VERSION, scene_document, schema
from harness.scene import load_scene, scene_from_dict
from harness.scene.mesh_export import export_meshes

ROOT = Path(__file__).resolve().parents[4]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))


def validator() -> jsonschema.Draft202012Validator:
    jsonschema.Draft202012Validator.check_schema(schema())
    return jsonschema.Draft202012Validator(schema())


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_every_canonical_scene_validates_and_round_trips(path, tmp_path):
    """The JSON (with its meshes written where the document names them, as a render writes them into
    {workdir}) is the scene: read back, it has the same content hash."""
    scene = load_scene(path)
    doc = json.loads(json.dumps(scene_document(scene)))
    validator().validate(doc)
    assert doc["version"] == SCHEMA_VERSION and "thresholds" not in doc
    files = export_meshes(scene, tmp_path)
    assert sorted(o["file"] for o in doc["object"] if o["type"] == "mesh") == sorted(files.values())
    body = {k: v for k, v in doc.items() if k not in ("schema", "version")}
    again = scene_from_dict(body, str(tmp_path / "scene.json"), source=tmp_path / "scene.json")
    if not files:
        assert again.content_hash() == scene.content_hash()  # the JSON is the scene, nothing lost
        return
    # The PLY holds the exact float64 world vertices the reference traces; rtbench reads any mesh file as
    # float32 (harness.scene.mesh), so read back they agree to float32 rounding (2^-24 relative), triangles exactly.
    for (_, a), (_, b) in zip(scene.meshes(), again.meshes(), strict=True):
        np.testing.assert_array_equal(a.geometry.triangles, b.geometry.triangles)
        np.testing.assert_allclose(b.geometry.vertices, a.geometry.vertices, rtol=2.0**-24, atol=0)


def test_schema_rejects_broken_documents():
    doc = scene_document(load_scene(ROOT / "scenes" / "hard-shadows.toml"))
    v = validator()
    for edit in (lambda d: d.pop("version"), lambda d: d["camera"].pop("fov"),
                 lambda d: d["object"].append({"type": "torus", "material": "x"}),
                 lambda d: d["camera"].update(width=0), lambda d: d["light"][0].update(colour=[1, 1, 1]),
                 lambda d: next(iter(d["material"].values())).update(kt=2.0)):
        bad = copy.deepcopy(doc)
        edit(bad)
        assert not v.is_valid(bad)


def test_a_mesh_is_a_world_space_file_with_no_transform():
    doc = scene_document(load_scene(ROOT / "scenes" / "glass-mesh.toml"))
    meshes = [o for o in doc["object"] if o["type"] == "mesh"]
    assert meshes and all(o["file"].startswith("meshes/") and o["file"].endswith(".ply") for o in meshes)
    assert all("transform" not in o and "vertices" not in o for o in meshes)
    mat = next(iter(doc["material"]))
    doc["object"].append({"type": "mesh", "file": "meshes/bunny.ply", "material": mat,
                          "transform": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]})
    assert not validator().is_valid(doc)  # the file is in world space: a transform is not part of the input
    doc["object"][-1].pop("transform")
    validator().validate(doc)
    doc["object"][-1].pop("file")
    assert not validator().is_valid(doc)


def test_cli_prints_the_schema():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "harness.cli", "schema", "scene"], capture_output=True, text=True,
                       cwd=ROOT, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    printed = json.loads(r.stdout)
    assert printed == schema() and printed["$schema"] == "https://json-schema.org/draft/2020-12/schema"


def test_cylinders_and_cones_have_their_place():
    """Version 2: open cylinders and cones validate; a negative radius, a missing field or a stray one does not."""
    doc = scene_document(load_scene(ROOT / "scenes" / "hard-shadows.toml"))
    mat = next(iter(doc["material"]))
    cyl = {"type": "cylinder", "base": [0, 0, 0], "apex": [0, 1, 0], "radius": 0.5, "material": mat}
    cone = {"type": "cone", "base": [0, 0, 0], "base_radius": 0.5, "apex": [0, 1, 0], "apex_radius": 0.0,
            "material": mat}
    v = validator()
    ok = copy.deepcopy(doc)
    ok["object"] += [cyl, cone]
    v.validate(ok)
    assert SCHEMA_VERSION == 2
    for bad_obj in ({**cyl, "radius": 0.0}, {**cone, "apex_radius": -1.0}, {**cone, "radius": 1.0},
                    {k: x for k, x in cyl.items() if k != "apex"}):
        bad = copy.deepcopy(doc)
        bad["object"].append(bad_obj)
        assert not v.is_valid(bad)
    body = {k: x for k, x in ok.items() if k not in ("schema", "version")}
    assert scene_from_dict(body).to_dict()["object"][-2:] == [cyl, cone]
