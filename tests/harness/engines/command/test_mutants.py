"""The command adapter's own mappings are load-bearing: bugs a port of it would make, planted into copies of
``harness/`` (``harness.mutations.tree``, as ``rtbench selftest`` does: the whole compare run imports the copy),
each make the standalone tracer's cell ``fail`` on the smallest canonical scene that exercises the mapping,
while the clean copy passes the same cells."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from harness import engines
from harness.mutations.mutant import Patch
from harness.mutations.tree import child_env, mutant_tree

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[3]
TRACER = HERE / "fixtures" / "lecture_tracer.py"

#: (name, patch, scene): a PFM read without flipping its bottom-up rows; a PFM read with the wrong byte order;
#: the JSON input losing the scene's ray_attenuation
MUTANTS = [
    ("pfm-rows-not-flipped", Patch("harness/engines/command/outputs.py", "img = img[::-1].astype(np.float32)",
                                   "img = img.astype(np.float32)"), "hard-shadows"),
    ("pfm-byte-order", Patch("harness/engines/command/outputs.py",
                             'dtype = np.dtype("<f4") if scale < 0 else np.dtype(">f4")',
                             'dtype = np.dtype(">f4") if scale < 0 else np.dtype("<f4")'), "hard-shadows"),
    ("json-drops-ray-attenuation", Patch("harness/engines/command/scene_json.py", 'd.pop("thresholds", None)',
                                         'd.pop("thresholds", None)\n    d["scene"].pop("ray_attenuation", None)'),
     "facing-mirrors-attenuated"),
]


def run(tree: Path, scene: str, project: Path, out: Path) -> dict:
    env = child_env(tree, ROOT)
    env.pop(engines.PROJECT_ENV, None)
    r = subprocess.run([sys.executable, "-m", "harness.cli", "compare", str(ROOT / "scenes" / f"{scene}.toml"),
                        "--engines", str(project), "--renderers", "reference,numpy-tracer", "--repeat", "1",
                        "--size-scale", "0.25", "--output", str(out), "--no-report"], capture_output=True,
                       text=True, env=env, cwd=out.parent, timeout=900)  # not ROOT: -m puts the cwd first
    assert r.returncode in (0, 1), r.stdout + r.stderr
    doc = json.loads((out / "results.json").read_text())
    return next(x for x in doc["records"] if x["renderer"] == "numpy-tracer")


@pytest.mark.parametrize("name, patch, scene", MUTANTS, ids=[m[0] for m in MUTANTS])
def test_adapter_mutant_is_caught(tmp_path_factory, name, patch, scene):
    tmp = tmp_path_factory.mktemp(name)
    project = tmp / "rtbench.toml"
    project.write_text("[engines.numpy-tracer]\ncommand = " + json.dumps([sys.executable, str(TRACER), "{scene}",
                                                                         "{output}"]) + '\noutput = "pfm"\n')
    trees = tmp_path_factory.getbasetemp() / "trees"
    clean = run(mutant_tree([], ROOT, trees), scene, project, tmp / "out")
    assert clean["status"] == "pass", clean["reason"]
    bugged = run(mutant_tree([patch], ROOT, trees), scene, project, tmp / "out")
    assert bugged["status"] == "fail", (bugged["status"], bugged["reason"])
