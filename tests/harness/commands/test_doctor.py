"""rtbench doctor: what it finds on this machine (real probes; Mitsuba's probe is cached on disk)."""

from __future__ import annotations

import json

from harness.cli import main


def test_doctor_json(capsys) -> None:
    code = main(["doctor", "--json"])
    data = json.loads(capsys.readouterr().out)
    names = [i["name"] for i in data["items"]]
    assert names == ["reference", "povray", "mitsuba", "mitsuba-physical", "chromium"]
    assert code == (0 if data["ok"] else 1)
    for item in data["items"]:
        assert item["found"] or item["install"], f"{item['name']}: missing without an install command"
    m = next(i for i in data["items"] if i["name"] == "mitsuba")
    if m["found"]:
        assert m["version"] and m["engine"]["variant"] in ("llvm_ad_rgb", "scalar_rgb")
        assert m["engine"]["details"]["variant_reason"]


def test_doctor_text(capsys) -> None:
    code = main(["doctor"])
    out = capsys.readouterr().out
    assert "mitsuba" in out and "chromium" in out and "variant" in out
    assert code in (0, 1)
    assert ("everything found" in out) == (code == 0)


def test_doctor_warm_compiles_every_stage_of_the_default_suite(capsys) -> None:
    from harness.commands.doctor import WARM_STAGES

    code = main(["doctor", "--warm", "--json"])
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert code == (0 if data["ok"] else 1)
    warmed = [(w["stage"], w["precision"]) for w in data["warmed"]]
    assert warmed == [(label, precision) for label, precision, _ in WARM_STAGES]
    assert all(w["seconds"] >= 0 for w in data["warmed"])
    assert "warming the reference kernels" in captured.err  # progress on stderr, JSON on stdout
    import reference_tracer.api as api

    assert {"float64:render", "float32:render", "bvh", "float64:batch", "float32:batch"} <= set(api._compiled)


def test_doctor_warm_in_two_processes_reports_every_stage_once(capsys) -> None:
    """``--warm-jobs 2``: one process per precision, every stage reported once, in WARM_STAGES order, and the
    children's progress stays off stdout (which holds the JSON)."""
    from harness.commands.doctor import WARM_STAGES

    code = main(["doctor", "--warm", "--warm-jobs", "2", "--json"])
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert code == (0 if data["ok"] else 1)
    assert [(w["stage"], w["precision"]) for w in data["warmed"]] == [(lab, p) for lab, p, _ in WARM_STAGES]
    assert "2 processes" in captured.err


def test_doctor_warm_jobs_must_be_positive(capsys) -> None:
    assert main(["doctor", "--warm", "--warm-jobs", "0"]) == 2
    assert "--warm-jobs" in capsys.readouterr().err
