"""The planted bugs of harness/mutations/catalogue.py, rendered with the real engines: each must make its cell
``fail``, on a clean tree that passes the same cells.

* CI: the quick subset through the real CLI (``rtbench selftest --quick``), < 3 minutes on 2 cores with its
  clean cells (the time is printed);
* ``RTBENCH_MUTATIONS=all``: every mutant, one test each. A mutant that escapes through a verdict rule this tree
  does not have yet (``known_hole``) is an xfail naming the hole, so the test turns green by itself once the rule
  lands; any other escape fails.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from harness.mutations.catalogue import MUTANTS, QUICK
from harness.mutations.runner import run_selftest
from harness.mutations.tree import source_root

ENGINES_MISSING = shutil.which("povray") is None or importlib.util.find_spec("mitsuba") is None
#: Every test here renders with both real engines and takes minutes.
pytestmark = [pytest.mark.povray, pytest.mark.mitsuba, pytest.mark.slow,
              pytest.mark.skipif(ENGINES_MISSING, reason="needs POV-Ray and Mitsuba 3")]
#: The quick subset's budget in CI (seconds, 2 cores, clean cells included).
QUICK_BUDGET_S = 180.0


def test_quick_subset_is_caught_by_rtbench_selftest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "selftest", "--quick", "--output", str(tmp_path)],
                          cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(source_root())}, capture_output=True,
                          text=True, timeout=900)
    wall = time.perf_counter() - t0
    log = proc.stdout + proc.stderr
    with capsys.disabled():
        print(f"\nmutations: quick subset ({len(QUICK)} mutants + clean cells) took {wall:.0f} s "
              f"(budget {QUICK_BUDGET_S:.0f} s)")
    assert proc.returncode == 0, log
    doc = json.loads((tmp_path / "selftest.json").read_text())
    assert doc["clean_ok"] and doc["quick"], log
    assert [r["name"] for r in doc["mutants"]] == list(QUICK)
    assert all(r["caught"] and r["status"] == "fail" for r in doc["mutants"]), log
    assert doc["score"] == {"caught": len(QUICK), "planted": len(QUICK), "fraction": 1.0}
    assert f"mutation score: {len(QUICK)}/{len(QUICK)} caught" in log


@pytest.fixture(scope="module")
def full_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    doc = run_selftest(list(MUTANTS), tmp_path_factory.mktemp("selftest"))
    return {"doc": doc, "rows": {r["name"]: r for r in doc["mutants"]},
            "clean": {(c["scene"], c["engine"]): c for c in doc["clean"]}}


@pytest.mark.skipif(os.environ.get("RTBENCH_MUTATIONS") != "all",
                    reason="every mutant (~6 min on 2 cores): RTBENCH_MUTATIONS=all runs them")
@pytest.mark.parametrize("name", [m.name for m in MUTANTS])
def test_every_mutant_fails_its_cell(name: str, full_run: dict[str, Any]) -> None:
    row = full_run["rows"][name]
    clean = full_run["clean"][(row["scene"], row["engine"])]
    assert clean["ok"], f"the clean tree gives {clean['status']} on {row['scene']} / {row['engine']}: {clean}"
    if row["caught"]:
        assert row["status"] == "fail"
        return
    if row["known_hole"]:
        pytest.xfail(f"escaped as {row['status']}: known hole: {row['known_hole']}")
    pytest.fail(f"{name} ({row['kind']}) escaped: {row['engine']} on {row['scene']} is {row['status']} — "
                f"{row['reason']}")
