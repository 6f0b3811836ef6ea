"""Mitsuba 3 in lecture mode (``mitsuba``), and the Mitsuba code both Mitsuba engines share.

=========================  ==========================================================================================
module                     what it holds
=========================  ==========================================================================================
``adapter``                the lecture-mode adapter (Mitsuba's camera and intersection, the lecture's shading)
``converter``              scene → Mitsuba scene (lecture and physical plugins), the declared deviations
``whitted``                the ``rtbench_whitted`` integrator and ``rtbench_lecture_material`` BSDF (run in the
                           worker)
``runner``                 the persistent worker process per variant, shared by both Mitsuba adapters
``worker``                 the worker's own code (``python -m harness.engines.mitsuba.worker``)
``variant``                the Mitsuba variant choice (LLVM probing, cached in ``~/.cache/rtbench/``)
``mutants``                lecture mode's planted bugs (``rtbench selftest``)
=========================  ==========================================================================================

``mitsuba-physical`` (``harness/engines/mitsuba_physical/``) is its own engine on the same runner and converter.
"""

from harness.engines.spec import BENCHMARK_PEER, AxisSpec, BenchSpec, EngineSpec, StabilitySpec, SweepSpec

#: Mitsuba lecture mode's default thresholds: 100 dB (warn below 110). It renders the lecture model exactly
#: but in float32 (relative error ~1e-6: > 130 dB against the reference on every canonical scene at 320×240),
#: so the fail level sits 30 dB below what float32 alone costs.
THRESHOLDS = {"psnr": 100.0, "psnr_warn": 110.0, "flip_mean": 0.01, "flip_mean_warn": 0.005,
              "fail_fraction": 0.001, "fail_fraction_warn": 0.0001, "pixel_threshold": 0.001,
              "delta_e2000_mean": 0.5}
INSTALL = "pip install mitsuba drjit"
DISTS = ("mitsuba", "drjit")
#: The worker runs as ``python -m``: its imports (the integrator) are not reached from the adapter's.
SUBPROCESSES = ("harness.engines.mitsuba.worker",)


def native_precision(info: dict) -> str:
    """The working precision of a Mitsuba variant (EngineInfo dict): float32 unless its name says ``double``."""
    return "float64" if "double" in str(info.get("variant", "")) else "float32"


ENGINE = EngineSpec(
    name="mitsuba",
    adapter="harness.engines.mitsuba.adapter:MitsubaLectureAdapter",
    roles=(BENCHMARK_PEER,),
    thresholds=THRESHOLDS,
    install=INSTALL,
    dists=DISTS,
    subprocesses=SUBPROCESSES,
    sweep=SweepSpec(axis=AxisSpec("samples"), probes=({"samples": 1}, {"samples": 4})),
    stability=StabilitySpec(default=True),
    settings=("samples", "max_depth", "seed"),
    bench=BenchSpec(kernel_peer="harness.engines.mitsuba.bench_peer:MitsubaBenchPeer"),
    hooks={"native_precision": "harness.engines.mitsuba:native_precision",
           "mutants": "harness.engines.mitsuba.mutants:MUTANTS",
           "doctor": "harness.engines.mitsuba.doctor:notes", "refresh": "harness.engines.mitsuba.doctor:refresh"},
)
