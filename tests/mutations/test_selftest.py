"""The selftest's machinery without rendering: the catalogue, the patched trees, the CLI's usage errors and the
report section. (tests/mutations/test_mutations.py runs the mutants with the real engines.)"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from harness import results as res
from harness.cli import main
from harness.engines import RENDERERS
from harness.mutations import catalogue
from harness.mutations.catalogue import MUTANTS, QUICK, Patch
from harness.mutations.runner import check_tree_is_imported, scene_file
from harness.mutations.tree import PatchError, _harness_files, apply_patches, mutant_tree, prune_trees, source_root


def test_catalogue_plants_at_least_twelve_distinct_bugs_on_canonical_scenes() -> None:
    assert len(MUTANTS) >= 12
    assert len({m.name for m in MUTANTS}) == len(MUTANTS)
    for m in MUTANTS:
        assert m.engine in RENDERERS and m.engine != "reference", m.name
        assert scene_file(m.scene).is_file()
        assert m.expected == "fail" and m.patches and m.kind
        assert 0 < m.size_scale <= 1
    quick = [m for m in MUTANTS if m.name in QUICK]
    assert {m.engine for m in quick} == {"povray", "mitsuba"}
    assert not any(m.known_hole for m in quick), "CI's subset must be caught on this tree"


def test_every_patch_applies_exactly_once_to_this_tree_and_changes_it() -> None:
    files = _harness_files(source_root())
    for m in MUTANTS:
        patched = apply_patches(files, m.patches)
        assert patched != files, m.name


def test_a_patch_that_does_not_apply_exactly_once_is_an_error() -> None:
    files = {"harness/x.py": b"a = 1\nb = 1\n"}
    with pytest.raises(PatchError, match="occurs 0 times"):
        apply_patches(files, [Patch("harness/x.py", "c = 1", "c = 2")])
    with pytest.raises(PatchError, match="occurs 2 times"):
        apply_patches(files, [Patch("harness/x.py", " = 1", " = 2")])
    with pytest.raises(PatchError, match="only files under harness/"):
        apply_patches(files, [Patch("reference_tracer/x.py", "a", "b")])
    with pytest.raises(PatchError, match="no such file"):
        apply_patches(files, [Patch("harness/y.py", "a", "b")])


def test_a_mutant_tree_is_stable_patched_and_imported_by_child_processes(tmp_path: Path) -> None:
    m = catalogue.by_name("mitsuba-fov-horizontal")
    tree = mutant_tree(m.patches, cache=tmp_path)
    assert mutant_tree(m.patches, cache=tmp_path) == tree  # reused, same name
    assert mutant_tree((), cache=tmp_path) != tree
    text = (tree / "harness/engines/mitsuba/converter.py").read_text()
    assert 's("fov_axis", "x")' in text and 's("fov_axis", "y")' not in text
    assert not (tree / "harness/mutations").exists() and (tree / ".complete").is_file()
    check_tree_is_imported(tree)


def test_selftest_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["selftest", "--mutant", "no-such-bug"]) == 2
    assert "unknown mutant 'no-such-bug'; expected one of:" in capsys.readouterr().err
    assert main(["selftest", "--jobs", "0"]) == 2
    assert main(["selftest", "--quick", "--mutant", QUICK[0]]) == 2
    assert main(["selftest", "--list"]) == 0
    assert QUICK[0] in capsys.readouterr().out


def _selftest_doc() -> dict:
    rows = [{**MUTANTS[0].to_dict(), "status": "fail", "reason": "psnr 30 < 75", "psnr": 30.0, "caught": True,
             "escaped_by_known_hole": False},
            {**MUTANTS[1].to_dict(), "status": "expected-deviation", "reason": "covered", "psnr": 40.0,
             "caught": False, "escaped_by_known_hole": True, "known_hole": "<b>not proven yet</b>"}]
    return {"schema": "rtbench.selftest", "schema_version": 1, "date": "2026-12-17T06:00:00+00:00", "quick": True,
            "wall_s": 12.5, "clean": [{"scene": "hard-shadows", "engine": "povray", "size_scale": 0.25,
                                       "status": "pass", "reason": "", "psnr": 82.0, "ok": True,
                                       "expected": ["pass"]}],
            "clean_ok": True, "mutants": rows, "score": {"caught": 1, "planted": 2, "fraction": 0.5}, "ok": False}


def test_the_report_shows_the_mutation_score_and_every_mutant(tmp_path: Path) -> None:
    from harness.report import build_report

    res.write_results(tmp_path, res.new_document(res.provenance(["rtbench"], 1, 1, "local"), ["reference"]))
    (tmp_path / "selftest.json").write_text(json.dumps(_selftest_doc()))
    assert res.register_section(tmp_path, "selftest", "selftest.json")
    assert json.loads((tmp_path / "results.json").read_text())["sections"] == {"selftest": "selftest.json"}
    html = Path(build_report(tmp_path, strict=True)).read_text()
    assert 'id="sec-selftest"' in html
    assert "Mutation score: 1 / 2 caught (50 %)" in html
    assert MUTANTS[0].name in html and MUTANTS[1].name in html
    assert "known hole" in html and "<b>not proven yet</b>" not in html  # escaped text


def test_register_section_needs_a_results_json(tmp_path: Path) -> None:
    assert not res.register_section(tmp_path, "selftest", "selftest.json")


def test_prune_removes_only_old_unused_trees(tmp_path: Path) -> None:
    import os

    kept = mutant_tree((), cache=tmp_path)
    old = mutant_tree(catalogue.by_name("mitsuba-fov-horizontal").patches, cache=tmp_path)
    recent = mutant_tree(catalogue.by_name("mitsuba-nan-pixel").patches, cache=tmp_path)
    for d in (kept, old):
        os.utime(d / ".complete", (1.0, 1.0))
    assert prune_trees([kept], cache=tmp_path) == 1
    assert kept.is_dir() and recent.is_dir() and not old.exists()


def test_run_compare_hands_its_child_an_absolute_output_from_a_relative_one(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The child compare runs with cwd = its output folder: a relative ``--output`` would land beneath itself
    (issue 25: run-suite's ``selftest --output reports/latest`` scored 0 / 10 on a fresh clone)."""
    import subprocess

    from harness.mutations import runner

    seen: dict[str, object] = {}

    def fake_run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
        seen["cmd"], seen["cwd"] = cmd, kw.get("cwd")
        out = Path(cmd[cmd.index("--output") + 1])
        (out / "results.json").write_text('{"records": [{"scene": "hard-shadows", "renderer": "povray", '
                                          '"status": "pass", "metrics": {"psnr": 90.0}}]}')
        return subprocess.CompletedProcess(cmd, 0, "", "")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(runner.subprocess, "run", fake_run)
    got = runner.run_compare(Path("."), ["hard-shadows"], "povray", 0.25, Path("reports/latest/run"))
    out = Path(seen["cmd"][seen["cmd"].index("--output") + 1])  # type: ignore[index, union-attr]
    assert out.is_absolute() and out == (tmp_path / "reports/latest/run")
    assert Path(str(seen["cwd"])).is_absolute()
    assert got["hard-shadows"].status == "pass"


def test_child_pythonpath_adds_the_source_root_unless_it_is_site_packages(tmp_path: Path) -> None:
    """From a checkout the children find reference_tracer behind the tree; from an installed wheel its home is
    site-packages, which a child of this interpreter already has after the standard library (not before it)."""
    import sysconfig

    from harness.mutations.tree import child_env, pythonpath_parts

    assert pythonpath_parts(tmp_path) == [str(tmp_path), str(source_root())]
    site = sysconfig.get_paths()["purelib"]
    assert pythonpath_parts(tmp_path, Path(site)) == [str(tmp_path)]
    env = child_env(tmp_path, Path(site), base={"PYTHONPATH": "/elsewhere"})
    assert env["PYTHONPATH"] == os.pathsep.join([str(tmp_path), "/elsewhere"])
