"""The throughput gate's oracle for the open-cone kernel (``cone[cylinder]``, ``cone[true]``): it accepts the
kernel's outputs on the timed rays and rejects a kernel that answers for another cone or returns the far wall.
(The other kernels' oracle checks are proven in test_gate.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from harness.bench import catalogue as CAT
from harness.bench import oracle as OR
from reference_tracer import bench_entry as BE


@pytest.fixture(scope="module", params=["cone[cylinder]", "cone[true]"])
def run(request: pytest.FixtureRequest) -> tuple[dict, np.ndarray, dict]:
    inputs = CAT.make_inputs(request.param, "quick")
    out = BE.prepare("cone", inputs)()
    index = OR.sample_index(inputs["origins"].shape[0])
    return inputs, index, {k: np.asarray(v)[index] for k, v in out.items()}


def test_the_kernel_agrees_with_the_oracle(run) -> None:
    inputs, index, got = run
    rep = OR.check("cone", inputs, index, got, "float32")
    assert rep["ok"], rep.get("first_bad")
    assert rep["grazing"] < 0.02 * rep["checked"]  # the band is narrow: the check judges ~all rays
    hit = np.isfinite(got["t"]).mean()
    assert 0.3 < hit < 0.8  # both branches exercised


def test_a_kernel_for_another_cone_is_caught(run) -> None:
    inputs, index, got = run
    other = {**inputs, "apex_radius": inputs["apex_radius"] + 0.01}
    rep = OR.check("cone", other, index, got, "float32")
    assert not rep["ok"] and rep["t_over_bound"] + rep["hit_mismatch"] > 100


def test_the_far_wall_instead_of_the_near_one_is_caught(run) -> None:
    inputs, index, got = run
    o, d = inputs["origins"][index].astype(np.float64), inputs["dirs"][index].astype(np.float64)
    # the far crossing: restart just past the near hit (along the ray) and take the oracle's next hit
    t0 = np.where(np.isfinite(got["t"]), got["t"], 0.0)
    t1, _, _ = OR.cone_hits(o + (t0 * (1 + 1e-6))[:, None] * d, d, inputs["base"], inputs["base_radius"],
                            inputs["apex"], inputs["apex_radius"])
    far = np.where(np.isfinite(got["t"]) & np.isfinite(t1), t0 + t1, got["t"]).astype(np.float32)
    rep = OR.check("cone", inputs, index, {"t": far}, "float32")
    assert not rep["ok"] and rep["t_over_bound"] > 100
