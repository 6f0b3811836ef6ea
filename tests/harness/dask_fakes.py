"""Test-only engines for the Dask executor tests (imported by the Dask workers, like fake_adapters).

``SlowExact`` renders the fake reference image after sleeping ``settings.options["sleep_s"]`` seconds, so
cells are in flight long enough to kill a worker under them.
"""

from __future__ import annotations

import time

from fake_adapters import FakeExact, FakeReference

from harness.engines.base import RenderOutput, RenderSettings
from harness.scene import Scene


class _Sleepy:
    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        time.sleep(float(settings.options.get("sleep_s", 0.0)))
        return super().render(scene, settings)  # type: ignore[misc]


class SlowReference(_Sleepy, FakeReference):
    """The fake reference, ``sleep_s`` late."""


class SlowExact(_Sleepy, FakeExact):
    """The fake exact engine (renders the reference image), ``sleep_s`` late."""
