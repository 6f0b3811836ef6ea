"""The reference tracer (``reference``): the lecture model's ground truth.

The tracer itself is the top-level package ``reference_tracer/`` (numba kernels; it imports nothing from
``harness``); this folder is its adapter (:mod:`harness.engines.reference.adapter`) and its facts:

* role :data:`~harness.engines.spec.LECTURE_TRUTH`: every other engine's image is compared with its image, and
  its emulated renders (:mod:`harness.emulation`) prove declared deviations;
* not gated (it is the baseline: its own record's status is ``reference``);
* sweep: the ``samples`` axis, plus knobs the sweep owns (precision, max_depth, resolution_scale); as the lecture
  truth it renders at samples = 16 in float64;
* stability: run by default, in every precision × quadratic form × offset strategy (its variant grid).
"""

from harness.engines.spec import LECTURE_TRUTH, AxisSpec, EngineSpec, QualityKnob, StabilitySpec, SweepSpec

ENGINE = EngineSpec(
    name="reference",
    adapter="harness.engines.reference.adapter:ReferenceAdapter",
    roles=(LECTURE_TRUTH,),
    thresholds=None,
    install="pip install -e .",
    dists=("numba", "numpy"),
    # the whole kernel package (its modules are also reached by the AST walk; this keeps modules it loads by
    # name, e.g. through numba's caching, covered too)
    sources=("reference_tracer",),
    sweep=SweepSpec(
        axis=AxisSpec("samples"),
        probes=({"samples": 1}, {"samples": 4}),
        harness_knobs=(
            QualityKnob("samples", (1, 2, 4, 8), "n×n sub-pixel grid: n² primary rays per pixel", default=None),
            QualityKnob("precision", ("float64", "float32"), "arithmetic precision of the whole tracer",
                        default="float64"),
            QualityKnob("max_depth", (1, 2, 3, 4, 6, 8), "ray generations (scene max_depth by default)",
                        default=None),
            QualityKnob("resolution_scale", (1.0, 0.5), "render at s·W × s·H and upscale by pixel replication "
                        "(harness-level knob)", default=1.0),
        ),
        truth_settings={"samples": 16, "precision": "float64"},
    ),
    stability=StabilitySpec(default=True, variant_grid=True),
    settings=("precision", "samples", "max_depth"),
    hooks={"doctor": "harness.engines.reference.doctor:notes"},
)
