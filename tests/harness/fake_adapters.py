"""Fake engines for the suite tests: cheap, deterministic images that depend on the lecture coefficients.

Used through ``SuiteOptions.adapters`` (``"fake_adapters:FakeReference"``, with tests/harness on sys.path),
so the spawned worker processes import them like a real adapter. The image of a scene is
``gradient(x, y) · Σ_materials (ka·I_a + kd/2 + ks/5 + kr/10 + kt/10)·O_d`` — it changes with every
coefficient, which the diagnosis tests need.
"""

from __future__ import annotations

import os
import socket
import time

import numpy as np

from harness.engines.base import (
    Conversion,
    Deviation,
    EngineInfo,
    EngineUnavailable,
    RenderError,
    RenderOutput,
    RenderSettings,
)
from harness.scene import Scene


def fake_image(scene: Scene, specular_bias: float = 0.0) -> np.ndarray:
    w, h = scene.camera.width, scene.camera.height
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    grad = 0.5 + 0.5 * (xx / max(w - 1, 1)) * (1 - yy / max(h - 1, 1))
    col = np.zeros(3)
    amb = np.asarray(scene.ambient)
    for m in scene.used_materials():
        k = m.ka * amb.mean() + m.kd / 2 + m.ks * (1 + specular_bias) / 5 + m.kr / 10 + m.kt / 10
        col += k * np.asarray(m.color)
    img = grad[..., None] * col[None, None, :] / max(1, len(scene.used_materials()))
    return img.astype(np.float32)


class _Base:
    name = "fake"
    lecture_model = True
    deterministic = True
    bias = 0.0
    deviations: list[Deviation] = []

    def probe(self) -> EngineInfo:
        return EngineInfo(name=self.name, available=True, version="1.0-fake", variant="numpy")

    def convert(self, scene: Scene, settings: RenderSettings) -> Conversion:
        return Conversion(engine_inputs={"scene.fake": scene.to_toml()}, deviations=list(self.deviations))

    def quality_knobs(self) -> list:
        return []

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        img = fake_image(scene, self.bias)
        return RenderOutput(image=img, timing={"render_s": 0.001, "wall_s": 0.002, "compile_s": 0.01},
                            engine=self.probe(), deviations=list(self.deviations),
                            rays={"primary": scene.camera.width * scene.camera.height},
                            engine_inputs={"scene.fake": scene.to_toml()},
                            extra={"pid": os.getpid(), "host": socket.gethostname()})


class FakeReference(_Base):
    """Honours the reference adapter's ``emulate`` option (harness.emulation) like the real one."""

    name = "reference"

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        edits = (settings.options or {}).get("emulate")
        if edits:
            from harness.emulation import apply_emulation
            from harness.scene import scene_from_dict

            scene = scene_from_dict(apply_emulation(scene.to_dict(), edits), "emulated")
        return super().render(scene, settings)


class FakeExact(_Base):
    """Renders exactly the reference image: every metric at its identical limit."""

    name = "povray"


class FakeOneNaN(_Base):
    """Renders the reference image exactly except for one NaN pixel (column 3, row 1): issue 13's `pass`."""

    name = "mitsuba"

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        out = super().render(scene, settings)
        out.image = out.image.copy()
        out.image[1, 3, 0] = np.nan
        return out


class FakeOneNaNPhysical(FakeOneNaN):
    name = "mitsuba-physical"


class FakeReferenceInf(_Base):
    """A reference tracer whose image has one +inf pixel (column 0, row 2)."""

    name = "reference"

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        out = super().render(scene, settings)
        out.image = out.image.copy()
        out.image[2, 0, 1] = np.inf
        return out


class FakeSpecularBias(_Base):
    """Gets the specular term 20 % too bright: the diagnosis must name ``specular``."""

    name = "povray"
    bias = 0.2


class FakeSpecularBiasDeclared(FakeSpecularBias):
    """Declares its 20 % brighter highlight *with its emulation* (ks × 1.2 on every material): proven."""

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        out = super().render(scene, settings)
        out.deviations = [Deviation(
            feature="fake-highlight", engine="povray", why="test", expected_effect="brighter", terms=("specular",),
            scope={"materials": [m.name for m in scene.used_materials() if m.ks > 0]},
            emulation=[{"material": m.name, "set": {"ks": m.ks * (1.0 + self.bias)}}
                       for m in scene.used_materials() if m.ks > 0])]
        return out


class FakeSpecularBiasUnproven(FakeSpecularBias):
    """Declares the right term but no emulation: the deviation cannot excuse anything."""

    deviations = [Deviation(feature="fake-highlight", engine="povray", why="test", expected_effect="brighter",
                            terms=("specular",))]


class FakeSpecularBiasUnderEmulated(FakeSpecularBias):
    """Declares an emulation of a 5 % brighter highlight while rendering 20 %: the size is checked."""

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        out = super().render(scene, settings)
        out.deviations = [Deviation(
            feature="fake-highlight", engine="povray", why="test", expected_effect="brighter", terms=("specular",),
            emulation=[{"material": m.name, "set": {"ks": m.ks * 1.05}} for m in scene.used_materials()
                       if m.ks > 0])]
        return out


class FakeFloat32Note(FakeSpecularBias):
    """Declares only a note (terms = ()): it excuses nothing."""

    deviations = [Deviation(feature="float32", engine="povray", why="test", expected_effect="none")]


class FakeSpecularBiasWrongDeclared(FakeSpecularBias):
    deviations = [Deviation(feature="fake-refraction", engine="povray", why="test", expected_effect="x",
                            terms=("refraction",))]


class FakeNoisy(_Base):
    """A Monte Carlo stand-in: small noise, reports ``extra["noise"]``."""

    name = "mitsuba-physical"

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        out = super().render(scene, settings)
        rng = np.random.default_rng(settings.seed)
        out.image = (out.image + rng.normal(0, 0.01, out.image.shape)).clip(0).astype(np.float32)
        out.extra["noise"] = {"rmse": 0.01 * np.sqrt(2), "seeds": [1, 2]}
        return out


class FakeUnavailable(_Base):
    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        raise EngineUnavailable("fake engine not installed", "apt-get install fake-engine")


class FakeError(_Base):
    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        raise RenderError("fake parse error at line 3", log="line 3: syntax error")


class FakeCrash(_Base):
    """Kills its worker process (a segfaulting engine)."""

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        os._exit(3)


class FakeSlow(_Base):
    """Sleeps in Python (the SIGALRM backstop interrupts it)."""

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        time.sleep(30)
        return super().render(scene, settings)


class FakeBug(_Base):
    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        raise ZeroDivisionError("adapter bug")


class FakeReferenceRules(_Base):
    """An engine counting rays by the reference's rules (``extra["ray_rules"]``), exact image and counts."""

    name = "mitsuba"
    extra_reflected = 0

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        out = super().render(scene, settings)
        out.extra["ray_rules"] = "reference"
        out.rays = {**(out.rays or {}), "reflected": self.extra_reflected}
        return out


class FakeRaysWhereKrIsZero(FakeReferenceRules):
    """The right image and the wrong work: reflection rays spawned where kr = 0."""

    extra_reflected = 17


class FakeMeshReference(FakeReference):
    """A reference that needs its meshes in the worker (it sums their world vertices into the image, so a
    mesh that did not arrive fails the cell) and reports an acceleration path in ``extra``."""

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        out = super().render(scene, settings)
        total = sum(float(o.geometry.vertices.sum()) for _, o in scene.meshes())
        out.image = out.image * np.float32(1.0 + 1e-3 * np.tanh(total))
        out.extra = {**out.extra, "bvh": True, "bvh_nodes": 7}
        return out


class FakeMeshExact(FakeMeshReference):
    name = "povray"


class FakeKill(_Base):
    """SIGKILLs its own worker process (the OOM killer, a user's ``kill -9``)."""

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        import signal

        os.kill(os.getpid(), signal.SIGKILL)
        raise AssertionError("unreachable")


class FakeCrashOn(_Base):
    """Renders like :class:`FakeExact`, except that a scene whose name contains ``$RTBENCH_TEST_CRASH_ON``
    kills its worker (``os._exit``; with ``$RTBENCH_TEST_CRASH_HOW=kill``, SIGKILL)."""

    name = "povray"

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        marker = os.environ.get("RTBENCH_TEST_CRASH_ON", "")
        if marker and marker in scene.name:
            if os.environ.get("RTBENCH_TEST_CRASH_HOW") == "kill":
                import signal

                os.kill(os.getpid(), signal.SIGKILL)
            os._exit(3)
        return super().render(scene, settings)


class FakeHang(_Base):
    """Hangs where the worker's SIGALRM backstop cannot interrupt it (the signal blocked, as in a C call that
    never returns): only the client's watchdog can stop it."""

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        import signal

        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
        time.sleep(120)
        return super().render(scene, settings)


class FakeCompiling(_Base):
    """Says it is compiling (a :mod:`harness.notices` notice, as the reference's kernels do), then renders."""

    name = "reference"

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        from harness import notices

        notices.emit("compile", "compiling the fake kernels (first run on this machine)")
        time.sleep(0.2)
        notices.emit("compile", "compiled the fake kernels in 0.2 s")
        time.sleep(0.2)  # Dask events travel apart from the result: give the last one time to arrive first
        return super().render(scene, settings)


class FakeSlowOn(_Base):
    """Renders like :class:`FakeExact`, except that a scene whose name contains ``$RTBENCH_TEST_SLOW_ON`` sleeps
    in Python past any test timeout (the worker's SIGALRM backstop interrupts it)."""

    name = "povray"

    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        marker = os.environ.get("RTBENCH_TEST_SLOW_ON", "")
        if marker and marker in scene.name:
            time.sleep(30)
        return super().render(scene, settings)
