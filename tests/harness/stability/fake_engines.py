"""Fake engines for the stability tests: they "render" the analytic expectation, optionally with one defect.

* ``perfect``: the expectation itself (boundary pixels get the background);
* ``leaky``: drops cast shadows at scale ≤ 1e-4 (an absolute epsilon of ~1e-4);
* ``clipper``: draws nothing beyond distance 1e4 (a clip distance);
* ``thc2``: loses spheres of radius ≤ 1e-5 (an absolute thc² threshold of 1e-10);
* ``nan``: returns NaN pixels for the plane scenes.
"""

from __future__ import annotations

import numpy as np

from harness.engines.base import Conversion, EngineInfo, RenderOutput, RenderSettings
from harness.scene import Plane, Scene, Sphere
from harness.stability import analytic as A


def analytic_image(scene: Scene, e: A.Expectation) -> np.ndarray:
    h, w = e.classes.shape
    if e.expected is not None:
        img = e.expected.copy()
    else:
        img = np.zeros((h, w, 3))
        img[:] = scene.background
        for k, col in e.palette.items():
            img[e.classes == k] = col
        if A.EITHER in e.classes and 1 in e.palette:
            img[e.classes == A.EITHER] = e.palette[max(e.palette)]
    img[e.classes == A.EXCLUDED] = scene.background
    return img.astype(np.float32)


_EXPECTATIONS: dict[str, A.Expectation] = {}


def expectation_for(scene: Scene) -> A.Expectation:
    """The case's expectation for a generated scene (cached by scene hash: mpmath is slow)."""
    from harness.stability.cases import all_cases

    key = scene.content_hash()
    if key not in _EXPECTATIONS:
        for c in all_cases():
            if c.build().content_hash() == key:
                _EXPECTATIONS[key] = c.expect(scene)
                break
        else:
            raise KeyError(scene.name)
    return _EXPECTATIONS[key]


class FakeStabilityEngine:
    lecture_model = True
    deterministic = True

    def __init__(self, name: str, defect: str = "perfect"):
        self.name = name
        self.defect = defect

    def probe(self) -> EngineInfo:
        return EngineInfo(name=self.name, available=True, version="fake", variant=self.defect)

    def convert(self, scene: Scene, settings: RenderSettings) -> Conversion:
        return Conversion(engine_inputs={}, deviations=[])

    def quality_knobs(self) -> list:
        return []

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        e = expectation_for(scene)
        img = analytic_image(scene, e)
        spheres = [o for o in scene.objects if isinstance(o, Sphere)]
        if self.defect == "leaky" and scene.name.startswith("stab-scale") and spheres and spheres[0].radius <= 0.5e-4:
            shadow = e.classes == 3
            img[shadow] = e.extra["unshadowed"][shadow]
        if self.defect == "clipper" and spheres and -spheres[0].center[2] >= 1e4:
            img[:] = scene.background
        if self.defect == "thc2" and spheres and spheres[0].radius <= 1e-5:
            if scene.lights:  # the sphere is lost: no sphere, no shadow
                img[e.classes == 3] = e.extra["unshadowed"][e.classes == 3]
                img[e.classes == 1] = e.expected[e.classes == 2].mean(axis=0)
            else:
                img[:] = scene.background
        if self.defect == "nan" and any(isinstance(o, Plane) for o in scene.objects) and not scene.lights:
            img[scene.camera.height // 2] = np.nan
        return RenderOutput(image=img, timing={"render_s": 0.0}, engine=self.probe())
