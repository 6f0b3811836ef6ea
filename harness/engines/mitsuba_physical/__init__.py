"""Mitsuba 3 in physical mode (``mitsuba-physical``): the scene on physically based plugins, path traced.

Its adapter (:mod:`~harness.engines.mitsuba_physical.adapter`) shares the Mitsuba worker and converter of
``harness/engines/mitsuba/``. Role :data:`~harness.engines.spec.PHYSICAL_TRUTH`: at high spp it is the sweep's
physical ground truth. Not gated (``measured``: its figures after the best scale, no verdict) unless a scene sets
``[thresholds.mitsuba-physical]``; not in the stability suite by default.
"""

from harness.engines.mitsuba import DISTS, INSTALL, SUBPROCESSES
from harness.engines.spec import PHYSICAL_TRUTH, AxisSpec, EngineSpec, StabilitySpec, SweepSpec


def rays_per_pixel(knobs: dict, samples: int) -> float:
    """The sweep's cost model: paths per pixel (spp = 1 renders two 1-spp halves)."""
    spp = knobs.get("spp")
    if spp is None:
        from harness.engines.mitsuba.converter import DEFAULT_SPP

        spp = DEFAULT_SPP
    return float(max(1, int(spp)) + (1 if int(spp) <= 1 else 0))


ENGINE = EngineSpec(
    name="mitsuba-physical",
    adapter="harness.engines.mitsuba_physical.adapter:MitsubaPhysicalAdapter",
    roles=(PHYSICAL_TRUTH,),
    thresholds=None,
    install=INSTALL,
    dists=DISTS,
    subprocesses=SUBPROCESSES,
    sweep=SweepSpec(
        axis=AxisSpec("spp", series="integrator"),
        probes=({"spp": 1}, {"spp": 64}),
        truth_spp=(4096, 2048, 1024, 512, 256),
        extra_depth=1,
        forward_backward=("ptracer", "path"),  # the integrator knob: Mitsuba's particle tracer vs path tracer
    ),
    stability=StabilitySpec(default=False),
    settings=("max_depth", "spp", "seed"),
    hooks={"rays_per_pixel": "harness.engines.mitsuba_physical:rays_per_pixel",
           "native_precision": "harness.engines.mitsuba:native_precision",
           "delta_bsdfs": "harness.engines.mitsuba.converter:delta_materials",
           "doctor": "harness.engines.mitsuba.doctor:notes", "refresh": "harness.engines.mitsuba.doctor:refresh"},
)
