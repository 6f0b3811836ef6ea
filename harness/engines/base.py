"""The renderer-adapter interface: validated :class:`~harness.scene.Scene` in, linear float32 RGB image out.

Every engine (the reference tracer, POV-Ray, Mitsuba lecture mode, Mitsuba physical mode) has one adapter module
implementing :class:`RendererAdapter`. An adapter

* ``probe()`` s its engine without rendering: found or not, version, variant, and the command that installs it;
* ``convert()`` s a scene into the engine's own input (text files the user can read) plus the list of
  :class:`Deviation` s: where the engine cannot express the lecture model exactly;
* ``render()`` s: returns a :class:`RenderOutput` whose ``image`` is ``(H, W, 3)`` linear float32 RGB, row 0 at
  the top, at the scene's resolution (super-sampled engines box-filter back to it), plus timings in seconds;
* declares its quality knobs (``quality_knobs()``) for the speed–accuracy sweep.

Failures are exceptions carrying the engine's own message: :class:`EngineUnavailable` (missing binary or
package: the cell is ``skipped``), :class:`RenderError` (parse error, crash, timeout: the cell is ``error``).
Adapters never print and never call ``sys.exit``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import numpy as np

from harness.engines.spec import QualityKnob  # noqa: F401  (part of the adapter interface)
from harness.scene import Scene


@dataclass(frozen=True)
class Deviation:
    """A place where an engine cannot render the lecture model exactly.

    ``terms`` names the lecture terms it affects (``ambient``, ``diffuse``, ``specular``, ``shadow``,
    ``attenuation``, ``reflection``, ``refraction``, ``geometry``, ``sampling``): the per-term diagnosis reports
    them beside the term that carries a difference. ``terms = ()`` is a note that can never excuse anything.

    ``scope`` names what the approximation applies to, as indices/names of the scene file:
    ``{"lights": [0, 2]}``, ``{"objects": [3]}``, ``{"materials": ["glass"]}`` (empty: the whole scene).

    ``emulation`` is the proof: the edits (:mod:`harness.emulation`) that make the reference tracer render the
    lecture model with this approximation switched on, scoped to the same lights/objects/materials. A failing
    cell is ``expected-deviation`` only when the engine passes its thresholds against the reference image
    rendered with *all* its declared emulations together; a deviation with ``emulation = None`` cannot be
    emulated and so excuses nothing (it is listed as a probable cause of a failure).
    """

    feature: str
    engine: str
    why: str
    expected_effect: str
    terms: tuple[str, ...] = ()
    scope: dict[str, list[Any]] = field(default_factory=dict)
    emulation: list[dict[str, Any]] | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["terms"] = list(self.terms)
        return d


@dataclass(frozen=True)
class EngineInfo:
    """What ``probe()`` found. ``available`` False ⇒ ``reason`` and ``install_command`` say why and how."""

    name: str
    available: bool
    version: str = ""
    variant: str = ""
    reason: str = ""
    install_command: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class RenderSettings:
    """Per-render settings. ``None`` means "what the scene file says".

    The fields are the harness's common settings; which of the engine-dependent ones (``precision``, ``samples``,
    ``max_depth``, ``spp``, ``seed``) an engine reads is its spec's fact (``EngineSpec.settings``), the others it
    ignores. ``options`` carries engine-specific quality knobs by the names the adapter declares in
    ``quality_knobs()`` (e.g. POV-Ray ``antialias_threshold``), so the sweep can set them without special cases.
    """

    precision: str = "float64"  # arithmetic precision: "float64" | "float32" (an engine with the switch)
    samples: int | None = None  # n: n×n sub-pixel grid (lecture engines)
    max_depth: int | None = None
    spp: int | None = None  # samples per pixel of a Monte Carlo engine
    seed: int = 0
    threads: int = 0  # 0 = all cores
    timeout_s: float = 600.0
    options: dict[str, Any] = field(default_factory=dict)

    def key(self) -> dict[str, Any]:
        """The settings as a plain dict (part of the cache key)."""
        return asdict(self)


@dataclass
class RenderOutput:
    """One finished render.

    ``timing`` keys (seconds): ``render_s`` (the engine's own render-only time), ``wall_s`` (the whole engine
    process or call, start to image in memory), ``startup_s`` (process start-up and parsing, where the engine has
    one), ``compile_s`` (JIT compilation, where the engine has one; reported separately, never inside
    ``render_s``). ``rays`` counts rays by kind where the engine reports them (``primary``, ``shadow``,
    ``reflected``, ``refracted``, ``total``). ``engine_inputs`` maps a file name to the generated engine input
    text (``scene.pov``, ``scene.xml``) that is kept beside the image.
    """

    image: np.ndarray
    timing: dict[str, float]
    engine: EngineInfo
    deviations: list[Deviation] = field(default_factory=list)
    rays: dict[str, int] | None = None
    engine_inputs: dict[str, str] = field(default_factory=dict)
    log: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Conversion:
    """A scene converted into one engine's input."""

    engine_inputs: dict[str, str]
    deviations: list[Deviation]


class EngineUnavailable(Exception):
    """The engine is not installed or does not work here; the cell is ``skipped``."""

    def __init__(self, reason: str, install_command: str = ""):
        self.reason = reason
        self.install_command = install_command
        super().__init__(reason + (f" (install: {install_command})" if install_command else ""))


class RenderError(Exception):
    """The engine ran and failed (parse error, crash, timeout); ``log`` holds its own output."""

    def __init__(self, message: str, log: str = "", timed_out: bool = False):
        self.message = message
        self.log = log
        self.timed_out = timed_out
        super().__init__(message)


class RendererAdapter(Protocol):
    """One engine. Implementations: ``ReferenceAdapter``, ``PovRayAdapter``, ``MitsubaLectureAdapter``,
    ``MitsubaPhysicalAdapter``."""

    name: str
    #: True when the engine renders the lecture model (its image is compared against the reference tracer).
    lecture_model: bool
    #: True when repeated renders with the same settings give bit-identical images.
    deterministic: bool

    def probe(self) -> EngineInfo: ...

    def convert(self, scene: Scene, settings: RenderSettings) -> Conversion: ...

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput: ...

    def quality_knobs(self) -> list[QualityKnob]: ...
