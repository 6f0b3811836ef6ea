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
import pytest

from harness.engines.command.scene_json import SCHEMA_VERSION, scene_document, schema
from harness.scene import load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[4]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))


def validator() -> jsonschema.Draft202012Validator:
    jsonschema.Draft202012Validator.check_schema(schema())
    return jsonschema.Draft202012Validator(schema())


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_every_canonical_scene_validates_and_round_trips(path):
    scene = load_scene(path)
    doc = json.loads(json.dumps(scene_document(scene)))
    validator().validate(doc)
    assert doc["version"] == SCHEMA_VERSION and "thresholds" not in doc
    body = {k: v for k, v in doc.items() if k not in ("schema", "version")}
    again = scene_from_dict(body, str(path))
    assert again.content_hash() == scene.content_hash()  # the JSON is the scene, nothing lost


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


def test_mesh_object_keeps_its_file_reference():
    doc = scene_document(load_scene(ROOT / "scenes" / "hard-shadows.toml"))
    mat = next(iter(doc["material"]))
    doc["object"].append({"type": "mesh", "file": "meshes/bunny.obj", "material": mat,
                          "transform": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]})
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
