"""What an engine declares about itself, as plain data: :class:`EngineSpec` (one per ``harness/engines/<name>/``).

An engine folder's ``__init__.py`` defines ``ENGINE = EngineSpec(...)``; the registry (:mod:`harness.engines`)
collects them. This module imports nothing heavy (no numpy, no engine), so reading every engine's facts —
names, roles, thresholds, install command, cache-fingerprint parts — costs nothing; the adapter itself is
imported only when a render needs it (``EngineSpec.adapter`` is ``"module:Class"``).

=====================  ===========================================================================================
field                  meaning
=====================  ===========================================================================================
``name``               the renderer name (``--renderers``, results.json ``renderer``)
``adapter``            ``"module:Class"`` of its :class:`~harness.engines.base.RendererAdapter`
``roles``              what the harness uses it for (:data:`LECTURE_TRUTH`, :data:`PHYSICAL_TRUTH`,
                       :data:`BENCHMARK_PEER`); code elsewhere asks the registry for a role, never for a name
``thresholds``         default pass/warn/fail thresholds (:mod:`harness.thresholds` keys), ``None`` = not gated
``install``            the command that installs the engine (doctor, skipped cells)
``dists``/``binaries`` what the cache fingerprint records of the installed engine (distribution versions,
                       binary path/size/mtime) besides our own sources (:mod:`harness.engines.fingerprint`)
``subprocesses``       modules the engine runs as child processes (their static imports are fingerprinted too)
``sweep``              :class:`SweepSpec`: the speed–accuracy sweep's main axis, probes and harness-owned knobs
``stability``          :class:`StabilitySpec`: how the stability suite runs it
``bench``              :class:`BenchSpec`: what it times as a benchmark peer (kernels on the same rays, the frame)
``settings``           the engine-dependent RenderSettings fields it reads (:data:`ENGINE_SETTINGS`)
``config``             keyword arguments of the adapter's constructor (plain data, part of the cache fingerprint):
                       a command engine's declaration (:mod:`harness.engines.command`); empty for the others
``hooks``              named engine functions as ``"module:function"`` (imported on use), e.g.
                       ``rays_per_pixel`` (the sweep's cost model), ``delta_bsdfs`` (physical truth),
                       ``native_precision`` (stability), ``mutants`` (its planted bugs, ``rtbench selftest``),
                       ``doctor`` (``notes(info) -> {"detail": [str], "install": str}``: what ``rtbench doctor``
                       adds to the probe), ``refresh`` (``rtbench doctor --refresh``: forget a cached probe)
=====================  ===========================================================================================
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

#: Role: the lecture model's ground truth (every engine image is compared with its image).
LECTURE_TRUTH = "lecture-truth"
#: Role: the physical ground truth of the sweep (a path tracer at high spp).
PHYSICAL_TRUTH = "physical-truth"
#: Role: a peer the throughput benchmarks time beside the reference kernels (``rtbench bench --peers``).
BENCHMARK_PEER = "benchmark-peer"
ROLES = (LECTURE_TRUTH, PHYSICAL_TRUTH, BENCHMARK_PEER)


@dataclass(frozen=True)
class QualityKnob:
    """One quality setting an engine exposes: its name, the values swept and what it trades."""

    name: str
    values: tuple[Any, ...]
    trades: str
    default: Any = None


@dataclass(frozen=True)
class AxisSpec:
    """An engine's main quality axis and the point the other knobs are swept around."""

    main: str
    pivot: dict[str, Any] = field(default_factory=dict)
    #: knob → the pivot used for it instead of ``pivot`` (POV-Ray's depth knob is swept without +A)
    pivot_for: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: a knob whose every non-default value gets the whole main axis (its own curve), not one cell
    series: str | None = None


@dataclass(frozen=True)
class SweepSpec:
    """How ``rtbench sweep`` treats an engine."""

    #: the main quality axis (None: one cell at the defaults)
    axis: AxisSpec | None = None
    #: the calibration probes: a cheap and a heavier setting (rendered once each on the first scene)
    probes: tuple[dict[str, Any], ...] = ()
    #: knobs the sweep itself adds when the adapter does not declare them
    harness_knobs: tuple[QualityKnob, ...] = ()
    #: the knob values the settings take when a knob's declared default is None and the scene does not say
    knob_defaults: Mapping[str, Any] = field(default_factory=dict)
    #: as the lecture truth: its settings (e.g. ``{"samples": 16, "precision": "float64"}``)
    truth_settings: Mapping[str, Any] = field(default_factory=dict)
    #: as the physical truth: the spp tried, highest first
    truth_spp: tuple[int, ...] = ()
    #: extra ray generations of the engine's paths (the physical path's last bounce) in the cost model
    extra_depth: int = 0
    #: the engine's own name for the lecture's ``max_depth`` (POV-Ray's ``max_trace_level``), when it declares
    #: one as a knob: swept only below the scene's depth, default = the scene's max_depth
    depth_knob: str = "max_depth"
    #: the values of the series knob (``axis.series``) that trace forward (from the lights) and backward (from
    #: the camera): the sweep's forward-vs-backward ratio compares their main-axis curves
    forward_backward: tuple[str, str] | None = None


@dataclass(frozen=True)
class StabilitySpec:
    """How ``rtbench stability`` runs an engine."""

    #: run by default (``rtbench stability`` without ``--renderers``)
    default: bool = False
    #: the variant grid precision × quadratic form × offset strategy (the reference tracer's render options);
    #: other engines run once, in their native precision (hook ``native_precision(info)``, else float64)
    variant_grid: bool = False
    #: stability families whose feature the engine's converter declares a deviation (feature → the text
    #: reported with the family's cases, which are measured but ``skipped``, not numerical failures)
    declared_deviations: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class BenchSpec:
    """How ``rtbench bench --peers`` uses a benchmark peer (role :data:`BENCHMARK_PEER`): information beside the
    reference kernels' figures, never the gate."""

    #: ``"module:Class"`` timing the intersection benchmarks on the same rays in the peer worker:
    #: ``Class(threads)`` with ``name``, ``version`` and ``prepare(kind, inputs) -> callable | None``
    #: (harness/engines/mitsuba/bench_peer.py is the model); None: it times no kernel
    kernel_peer: str | None = None
    #: the whole-frame yardstick: its own ``render_s`` of the benchmark frame scene beside the reference's
    frame: bool = False


#: The :class:`~harness.engines.base.RenderSettings` fields whose meaning depends on the engine (``threads``,
#: ``timeout_s`` and ``options`` every engine takes; ``options`` holds its own knobs, ``quality_knobs()``).
ENGINE_SETTINGS = ("precision", "samples", "max_depth", "spp", "seed")


@dataclass(frozen=True)
class EngineSpec:
    """Everything the harness knows about one engine (module doc)."""

    name: str
    adapter: str
    roles: tuple[str, ...] = ()
    thresholds: Mapping[str, float] | None = None
    install: str = ""
    dists: tuple[str, ...] = ()
    binaries: tuple[str, ...] = ()
    subprocesses: tuple[str, ...] = ()
    #: project modules/packages fingerprinted besides the folder's static imports (e.g. a kernel package
    #: the adapter imports under a name the AST walk cannot see)
    sources: tuple[str, ...] = ()
    sweep: SweepSpec = field(default_factory=SweepSpec)
    stability: StabilitySpec = field(default_factory=StabilitySpec)
    bench: BenchSpec = field(default_factory=BenchSpec)
    #: which of :data:`ENGINE_SETTINGS` the engine reads (the others it ignores: a lecture engine traces the
    #: scene's n×n samples to its max_depth; ``precision`` is an arithmetic switch, ``spp``/``seed`` a sampler's)
    settings: tuple[str, ...] = ("samples", "max_depth")
    hooks: Mapping[str, str] = field(default_factory=dict)
    #: the adapter is built as ``Class(**config)`` (JSON-able; hashed into the cache fingerprint when not empty)
    config: Mapping[str, Any] = field(default_factory=dict)
    #: the package holding the spec (set by the registry; the folder whose imports are fingerprinted)
    package: str = ""

    def has_role(self, role: str) -> bool:
        return role in self.roles
