"""POV-Ray 3.7 (``povray``) as a subprocess: :mod:`~harness.engines.povray.adapter` (probe, render, knobs) and
:mod:`~harness.engines.povray.converter` (scene → SDL, the mapping table and the deviations it declares).

Facts kept here: the default thresholds, the install command, what the cache fingerprints (the ``povray``
binary), the sweep's axis and probes and its cost model, the deviation the stability suite reports as declared,
and its role as a benchmark peer (``rtbench bench``'s POV-Ray frame time).
"""

from harness.engines.spec import BENCHMARK_PEER, AxisSpec, BenchSpec, EngineSpec, StabilitySpec, SweepSpec

#: POV-Ray's default thresholds. 75 dB (warn below 77): POV-Ray writes half-float EXR, whose rounding alone
#: limits bright images to ≈ 77–81 dB against the float64 reference, so the fail level sits below that floor.
THRESHOLDS = {"psnr": 75.0, "psnr_warn": 77.0, "flip_mean": 0.02, "flip_mean_warn": 0.01,
              "fail_fraction": 0.01, "fail_fraction_warn": 0.001, "pixel_threshold": 0.01,
              "delta_e2000_mean": 1.0}


def rays_per_pixel(knobs: dict, samples: int) -> float:
    """The sweep's cost model: primary rays per pixel at ``knobs`` (``samples``: the scene's n when +A is off)."""
    if knobs.get("antialias", None) is not None:
        t = float(knobs["antialias"])
        method = int(knobs.get("antialias_method", 1))
        depth = int(knobs.get("antialias_depth", 3))
        full = depth * depth if method == 1 else (2 ** depth + 1) ** 2
        frac = 1.0 if t <= 0 else min(1.0, 0.02 / t)  # share of pixels that get supersampled (heuristic)
        return 1.0 + (full - 1) * frac
    n = knobs.get("samples")
    n = samples if n is None else int(n)
    return float(n * n)


ENGINE = EngineSpec(
    name="povray",
    adapter="harness.engines.povray.adapter:PovRayAdapter",
    roles=(BENCHMARK_PEER,),
    thresholds=THRESHOLDS,
    install="apt-get install povray",
    binaries=("povray",),
    sweep=SweepSpec(
        axis=AxisSpec("antialias", {"antialias": 0.1}, {"max_trace_level": {"antialias": None}}),
        probes=({"antialias": None}, {"antialias": 0.0}),
        depth_knob="max_trace_level",
    ),
    stability=StabilitySpec(
        default=True,
        declared_deviations={"ray-attenuation": "declared deviation ray-attenuation (not converted, "
                                                "harness/engines/povray/converter.py)"},
    ),
    bench=BenchSpec(frame=True),
    hooks={"rays_per_pixel": "harness.engines.povray:rays_per_pixel",
           "mutants": "harness.engines.povray.mutants:MUTANTS"},
)
