"""Command engines: a user's tracer as an external program, declared in a project file (``rtbench.toml``).

=================  ================================================================================================
module             what it holds
=================  ================================================================================================
``project``        the project file's ``[engines.NAME]`` tables → validated :class:`~.project.CommandEngine` s
``adapter``        :class:`~.adapter.CommandAdapter`: writes the input, runs the program, reads and checks its image
``scene_json``     the JSON input (the normalised scene with a version field) and its JSON Schema (draft 2020-12)
``outputs``        reading ``exr | pfm | hdr | png`` as linear float32
=================  ================================================================================================

Each declared engine becomes an ordinary registry engine (:func:`spec_for`): its cells go through the same
render path, cache, metrics, diagnosis, emulations, sweep, stability, report and executors as a built-in one.
The registry (:func:`harness.engines.use_project`) keeps the declarations in the environment variable
``RTBENCH_PROJECT_ENGINES`` so that spawned worker processes see the same engines. The protocol is in
docs/TEAM.md ("Command engines").

Default thresholds (where the numbers come from):

* float outputs (exr, pfm, hdr): fail below **60 dB**, warn below 70. A tracer of the lecture model that differs
  from the float64 reference only by float32 rounding scores > 100 dB (Mitsuba lecture mode > 130 dB); 60 dB is an
  RMSE of 1e-3 of the peak, which still leaves room for the few silhouette and shadow-edge pixels where another
  intersection routine decides a ray the other way (each full-scale pixel of a W×H image costs
  10·log10(3·W·H) dB of headroom: one such pixel in 80×60 gives 41 dB for that pixel alone, so they must stay
  rare), while a missing or wrong lecture term (a dropped specular highlight, f_att ignored) costs far more;
* png: fail below **40 dB**, warn below 45. 8-bit sRGB alone limits a bright image to ≈ 52 dB (the encoding's
  step near white is 1/255 / (1.055/2.4) ≈ 0.0089 in linear units, rounding RMS step/√12 ≈ 0.0026), and values
  above 1 are clipped; 40 dB leaves that floor a 12 dB margin;
* ``pixel_threshold`` 0.01 (the per-pixel |Δ| behind ``fail_fraction``, reported, not gated by default: POV-Ray's).

A declaration's ``thresholds = {...}`` table overrides these keys; a scene's ``[thresholds.NAME]`` overrides both.
"""

from __future__ import annotations

from typing import Any

from harness.engines.spec import AxisSpec, EngineSpec, StabilitySpec, SweepSpec

#: Defaults for float outputs (module doc for the reasons).
THRESHOLDS_FLOAT = {"psnr": 60.0, "psnr_warn": 70.0, "pixel_threshold": 0.01}
#: Defaults for 8-bit PNG output (module doc for the reasons).
THRESHOLDS_PNG = {"psnr": 40.0, "psnr_warn": 45.0, "pixel_threshold": 0.01}
ADAPTER = "harness.engines.command.adapter:CommandAdapter"
PACKAGE = "harness.engines.command"
#: the sweep's calibration probes on a samples axis: a cheap and a heavier setting (as Mitsuba lecture mode's)
SAMPLES_PROBES = ({"samples": 1}, {"samples": 4})


def default_thresholds(output: str) -> dict[str, float]:
    return dict(THRESHOLDS_PNG if output == "png" else THRESHOLDS_FLOAT)


def declared_thresholds(output: str, declared: dict[str, float]) -> dict[str, float]:
    """The defaults for ``output`` with a declaration's ``thresholds`` over them; a declared ``psnr`` without
    ``psnr_warn`` keeps the default warn margin (as a scene's override does: ``psnr = 50`` ⇒ warn below 60)."""
    base = default_thresholds(output)
    out = {**base, **declared}
    if "psnr" in declared and "psnr_warn" not in declared:
        out["psnr_warn"] = declared["psnr"] + (base["psnr_warn"] - base["psnr"])
    return out


def spec_for(engine: Any) -> EngineSpec:
    """The registry spec of a :class:`~harness.engines.command.project.CommandEngine`.

    The sweep's main axis is ``samples`` when the program gets n (:meth:`CommandEngine.takes_samples`), else the
    first declared knob, else none (one cell at the defaults)."""
    from harness.engines.command.project import INPUT_CONVERTERS, _program_binaries

    if engine.takes_samples():
        sweep = SweepSpec(axis=AxisSpec("samples"), probes=SAMPLES_PROBES)
    elif engine.knobs:
        first, values = next(iter(engine.knobs.items()))
        sweep = SweepSpec(axis=AxisSpec(first), probes=({first: values[0]}, {first: values[-1]}))
    else:
        sweep = SweepSpec()
    converter = INPUT_CONVERTERS[engine.input]
    sources: tuple[str, ...] = ()
    if converter is not None:  # the converter's code shapes the input: its folder is part of the fingerprint
        from harness.engines import BUILTIN

        sources = (BUILTIN[converter],)
    return EngineSpec(
        name=engine.name, adapter=ADAPTER, thresholds=declared_thresholds(engine.output, dict(engine.thresholds)),
        install=f"make {engine.command[0]!r} runnable (engines.{engine.name}.command in {engine.file})",
        binaries=_program_binaries(engine), sources=sources, sweep=sweep,
        stability=StabilitySpec(default=True), package=PACKAGE, config=engine.to_dict())
