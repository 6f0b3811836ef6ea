"""What one sweep is asked to do: :class:`SweepOptions` and its defaults, and :func:`load_scenes` (the scene
files, loaded and scaled to the sweep resolution)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness import engines
from harness.scene import Scene
from harness.suite import scale_scene
from harness.sweep.specs import lecture_truth

DEFAULT_SIZE_SCALE = 0.25
#: Default wall-time budget (s) of the whole sweep: ≤ 10 minutes with margin for start-up and the report.
DEFAULT_BUDGET_S = 480.0
DEFAULT_REPEAT = 3
TIME_METRICS = ("render_s", "wall_s")


@dataclass
class SweepOptions:
    """One sweep. ``axes`` (renderer → knob → values) overrides the declared knob values; ``one_at_a_time``
    False sweeps only the main axes (tests)."""

    outdir: Path
    renderers: list[str] = field(default_factory=lambda: list(engines.names()))
    budget_s: float | None = DEFAULT_BUDGET_S
    repeat: int = DEFAULT_REPEAT
    jobs: int = 1
    executor: str = "local"
    size_scale: float = DEFAULT_SIZE_SCALE
    timeout_s: float = 600.0
    force: bool = False
    time_metric: str = "render_s"
    axes: dict[str, dict[str, tuple[Any, ...]]] = field(default_factory=dict)
    one_at_a_time: bool = True
    physical_truth_spp: int | None = None  # fixed instead of chosen by the budget
    lecture_truth_samples: int = field(default_factory=lambda: int(lecture_truth()["samples"]))
    command: list[str] = field(default_factory=list)
    adapters: dict[str, str] = field(default_factory=dict)
    executor_factory: Callable[[str, int], Executor] | None = None


def load_scenes(files: Iterable[Path], size_scale: float) -> list[Scene]:
    """Load and scale scene files (a :class:`~harness.scene.SceneError` propagates: bad input)."""
    from harness.scene import FieldError, SceneError, load_scene

    out: list[Scene] = []
    names: set[str] = set()
    for f in files:
        s = scale_scene(load_scene(f), size_scale)
        if s.name in names:
            raise SceneError([FieldError(str(f), "scene.name", f"duplicate scene name {s.name!r}")])
        names.add(s.name)
        out.append(s)
    return out
