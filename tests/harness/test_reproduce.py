"""The reproduce command of a cell: exactly the compare options that changed its render, parseable by
`rtbench compare`, and the worst pixel."""

from __future__ import annotations

import argparse
import shlex

import pytest

from harness.commands import compare
from harness.reproduce import reproduce_command, worst_pixel


def _parse(cmd: str) -> argparse.Namespace:
    argv = shlex.split(cmd)
    assert argv[:2] == ["rtbench", "compare"]
    p = argparse.ArgumentParser()
    compare.add_arguments(p)
    return p.parse_args(argv[2:])


def test_defaults_give_the_short_form():
    assert reproduce_command("scenes/x.toml", "povray") == "rtbench compare scenes/x.toml --renderers povray --force"


def test_every_render_changing_option_round_trips_through_compare():
    cmd = reproduce_command("scenes/my scene.toml", "mitsuba", size_scale=0.25, timeout_s=30.0,
                            adapters={"reference": "fake:Ref", "mitsuba": "fake:M", "povray": "fake:P"})
    a = _parse(cmd)
    assert a.scenes == ["scenes/my scene.toml"] and a.renderers == "mitsuba" and a.force
    assert a.size_scale == 0.25 and a.timeout == 30.0
    assert a.adapter == ["reference=fake:Ref", "mitsuba=fake:M"]  # only the cell's two engines


def test_a_setting_compare_cannot_express_is_refused():
    with pytest.raises(ValueError, match="precision"):
        reproduce_command("x.toml", "povray", settings={"precision": "float32"})
    reproduce_command("x.toml", "povray", settings={"precision": "float64", "seed": 0, "threads": 7})


def test_worst_pixel_prefers_the_first_non_finite_pixel():
    assert worst_pixel(None) is None
    assert worst_pixel({"max_abs_pixel": [5, 6], "nonfinite_pixel": None}) == [5, 6]
    assert worst_pixel({"max_abs_pixel": [5, 6], "nonfinite_pixel": [1, 2]}) == [1, 2]


def test_compare_explains_failures_with_worst_pixel_and_command():
    doc = {"records": [
        {"scene": "s", "renderer": "reference", "status": "reference", "reason": "reference"},
        {"scene": "s", "renderer": "mitsuba", "status": "fail", "reason": "1 non-finite pixel",
         "metrics": {"nonfinite_pixels": 1, "max_abs": None}, "worst_pixel": [3, 1],
         "reproduce": "rtbench compare s.toml --renderers mitsuba --force"},
        {"scene": "s", "renderer": "mitsuba-physical", "status": "measured", "reason": "measured, not gated",
         "worst_pixel": [0, 0], "reproduce": "rtbench compare s.toml --renderers mitsuba-physical --force"}]}
    lines = compare.explanations(doc)
    assert lines == ["s / mitsuba: fail — 1 non-finite pixel", "  worst pixel: (3, 1) non-finite",
                     "  reproduce: rtbench compare s.toml --renderers mitsuba --force"]
