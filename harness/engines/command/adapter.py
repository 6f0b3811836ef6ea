"""The command engine's adapter: a declared external program (:mod:`harness.engines.command.project`) as a
lecture-model engine.

One render, step by step:

1. the scene is made the program's job: ``max_depth`` and ``samples`` from the settings where given; with
   ``supersample = true`` the camera becomes n·W × n·H at ``samples = 1`` (one ray per pixel centre: the same
   sample positions as the n×n grid, README "Conventions");
2. the input is written into a fresh ``{workdir}``: ``scene.json`` (:mod:`~.scene_json`), ``scene.toml``
   (:meth:`Scene.to_toml`), or the built-in converters' ``scene.pov`` / ``scene.xml`` reached through the
   registry, whose declared deviations (with their scopes and emulations) become the cell's; for json and
   toml inputs each mesh is written beside it as a world-space PLY (``meshes/<digest>.ply``,
   :mod:`harness.scene.mesh_export`) from the geometry the cell carries, so a Dask worker needs no copy of the
   original file (pov and mitsuba-xml inputs hold their meshes already);
3. the command runs with its placeholders filled (``{output}`` = ``{workdir}/output.<ext>``), in the project
   file's directory, in its own process group, stdin closed; after ``timeout_s`` the whole group is killed;
4. the output is read (:mod:`~.outputs`) and checked: size n·W × n·H (supersample) or W × H, then box-filtered
   back to W × H.

Failures are :class:`RenderError` s (an ``error`` cell) carrying the program's last stderr lines: exit status
≠ 0 (or killed by a signal), no output file, an unreadable file, a wrong size, a timeout. A program that is not
there is :class:`EngineUnavailable` (``skipped``, with the project file's field to fix). Non-finite pixels are
passed on unchanged: the suite makes such a cell ``fail``, as for every engine.

Timing: ``wall_s`` is the process's wall time (start to exit); ``render_s`` is the engine's own figure when it
prints a line ``rtbench: render_s=<seconds>`` (stdout or stderr; the last one counts), else the wall time
(``extra.render_s_source`` says which), and then ``startup_s`` = wall − render.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import tempfile
import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from harness.engines.base import (
    Conversion,
    Deviation,
    EngineInfo,
    EngineUnavailable,
    QualityKnob,
    RenderError,
    RenderOutput,
    RenderSettings,
)
from harness.engines.command.outputs import EXTENSIONS, read_output
from harness.engines.command.project import INPUT_CONVERTERS, PLACEHOLDER_RE, CommandEngine, resolve_program
from harness.engines.command.scene_json import scene_document
from harness.images import box_downsample
from harness.scene import Scene

#: ``rtbench: render_s=<seconds>``: the engine's own render time, one line of its output
RENDER_S_RE = re.compile(r"^rtbench: render_s=([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*$", re.M)
#: stderr lines kept in an error cell's message (the whole output stays in the cell's log)
STDERR_TAIL_LINES = 12
#: seconds the version command may take
VERSION_TIMEOUT_S = 30.0
#: sweep values of the samples knob (n×n sub-pixel grid), as the other lecture engines'
SAMPLES_VALUES = (1, 2, 4, 8)


def nff_input(job: Scene) -> str:
    """The ``scene.nff`` of a job: the user's own NFF file when it is exactly this scene (read with the default
    mapping, :mod:`harness.scene.nff_format`: then the program reads what the user wrote, and a bug in rtbench's
    NFF reader, which every other engine shares, shows), else the scene written as NFF
    (:func:`~harness.scene.nff_format.scene_to_nff`). A scene NFF cannot say is :class:`EngineUnavailable`
    (``skipped``, with every reason)."""
    from harness.scene import SceneError
    from harness.scene.nff_format import NffInexpressible, NffOptions, parse_nff, scene_to_nff

    own = job.origin.get("nff")
    if own is not None:
        try:
            if parse_nff(own, "<origin>", default_name=job.name, options=NffOptions()).content_hash() == \
                    job.content_hash():
                return own
        except SceneError:
            pass
    try:
        return scene_to_nff(job)
    except NffInexpressible as exc:
        raise EngineUnavailable("NFF cannot say this scene: " + "; ".join(exc.reasons),
                                "give this engine scenes NFF can express (README \"NFF scenes\"), or another "
                                "input format") from None


def expand(command: tuple[str, ...] | list[str], values: Mapping[str, Any]) -> list[str]:
    """The command with every ``{name}`` replaced by ``values[name]`` (names were checked at load time)."""
    return [PLACEHOLDER_RE.sub(lambda m: str(values[m.group(1)]), arg) for arg in command]


def stderr_tail(text: str, lines: int = STDERR_TAIL_LINES) -> str:
    kept = [s for s in text.splitlines() if s.strip()][-lines:]
    return "\n".join(kept)


def parse_render_s(text: str) -> float | None:
    """The last ``rtbench: render_s=<seconds>`` figure the program printed, or None."""
    found = RENDER_S_RE.findall(text)
    return float(found[-1]) if found else None


def _run(argv: list[str], cwd: str, timeout: float) -> tuple[int, str, str, float, bool]:
    """Run ``argv``; returns (exit status, stdout, stderr, wall seconds, timed out). The process gets its own
    session so a timeout kills it and its children."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        timed_out = False
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        out, err = proc.communicate()
        timed_out = True
    wall = time.perf_counter() - t0
    return (proc.returncode, out.decode("utf-8", "replace"), err.decode("utf-8", "replace"), wall, timed_out)


class CommandAdapter:
    """A declared external program (module doc). Built by the registry as ``CommandAdapter(**spec.config)``."""

    lecture_model = True
    deterministic = True

    def __init__(self, **config: Any):
        self.engine = CommandEngine.from_dict(config)
        self.name = self.engine.name

    # -- probe ---------------------------------------------------------------------------------------------
    def _where(self) -> str:
        return f"engines.{self.name}.command in {self.engine.file}"

    def probe(self) -> EngineInfo:
        e = self.engine
        path = resolve_program(e.command[0], e.cwd)
        install = f"make {e.command[0]!r} an executable program ({self._where()})"
        if path is None:
            return EngineInfo(name=self.name, available=False, install_command=install,
                              reason=f"program {e.command[0]!r} not found (relative to {e.cwd} or on PATH)")
        details: dict[str, Any] = {"path": path, "project": e.file, "input": e.input, "output": e.output}
        if not e.version:
            return EngineInfo(name=self.name, available=True, variant="command", details=details)
        try:
            rc, out, err, _, timed_out = _run(list(e.version), e.cwd, VERSION_TIMEOUT_S)
        except OSError as exc:
            return EngineInfo(name=self.name, available=False, install_command=install, details=details,
                              reason=f"version command {list(e.version)} cannot run: {exc}")
        if rc != 0 or timed_out:
            why = "timed out" if timed_out else f"exit status {rc}"
            return EngineInfo(name=self.name, available=False, install_command=install, details=details,
                              reason=f"version command {list(e.version)} failed ({why}): "
                                     f"{stderr_tail(err + out, 3)}")
        first = next((s.strip() for s in (out + "\n" + err).splitlines() if s.strip()), "")
        return EngineInfo(name=self.name, available=True, version=first[:200], variant="command", details=details)

    def _version(self) -> str:
        """The version command's first line (run once per adapter; "" without one)."""
        if not hasattr(self, "_version_text"):
            self._version_text = self.probe().version if self.engine.version else ""
        return self._version_text

    # -- the job -------------------------------------------------------------------------------------------
    def _samples(self, scene: Scene, settings: RenderSettings) -> int:
        return int(settings.samples if settings.samples is not None else scene.camera.samples)

    def job_scene(self, scene: Scene, settings: RenderSettings) -> tuple[Scene, int]:
        """The scene the program renders and the box-filter factor n (1 without ``supersample``)."""
        n = self._samples(scene, settings)
        if settings.max_depth is not None:
            scene = replace(scene, max_depth=int(settings.max_depth))
        if self.engine.supersample:
            cam = scene.camera
            return scene.with_camera(width=cam.width * n, height=cam.height * n, samples=1), n
        return scene.with_camera(samples=n), 1

    def convert(self, scene: Scene, settings: RenderSettings) -> Conversion:
        job, _ = self.job_scene(scene, settings)
        inputs, _, deviations = self._inputs(job)
        return Conversion(engine_inputs=inputs, deviations=deviations)

    def _inputs(self, job: Scene) -> tuple[dict[str, str], str, list[Deviation]]:
        """(file name → text, the ``{scene}`` file's name, deviations) of the declared input format."""
        fmt = self.engine.input
        if fmt == "json":
            return {"scene.json": json.dumps(scene_document(job), indent=1, allow_nan=False) + "\n"}, \
                "scene.json", []
        if fmt == "toml":
            from harness.scene.mesh_export import file_form_toml, mesh_files

            text = file_form_toml(job, mesh_files(job)) if job.meshes() else job.to_toml()
            return {"scene.toml": text}, "scene.toml", []
        if fmt == "nff":
            return {"scene.nff": nff_input(job)}, "scene.nff", []
        from harness import engines

        converter = INPUT_CONVERTERS[fmt]
        assert converter is not None
        conv = engines.get_adapter(converter).convert(job, RenderSettings(max_depth=job.max_depth))
        main = next((f for f in conv.engine_inputs if f.startswith("scene.")), next(iter(conv.engine_inputs)))
        return dict(conv.engine_inputs), main, list(conv.deviations)

    def _write_meshes(self, job: Scene, workdir: Path) -> list[str]:
        """The meshes a json or toml input names, written into ``workdir`` from the geometry the cell carries
        (:func:`harness.scene.mesh_export.export_meshes`); pov and mitsuba-xml inputs hold their meshes already."""
        if self.engine.input not in ("json", "toml") or not job.meshes():
            return []
        from harness.scene.mesh_export import export_meshes

        return sorted(set(export_meshes(job, workdir).values()))

    # -- render --------------------------------------------------------------------------------------------
    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        e = self.engine
        program = resolve_program(e.command[0], e.cwd)
        if program is None:
            raise EngineUnavailable(f"program {e.command[0]!r} not found (relative to {e.cwd} or on PATH)",
                                    f"make {e.command[0]!r} an executable program ({self._where()})")
        job, n = self.job_scene(scene, settings)
        width, height = job.camera.width, job.camera.height
        timeout = e.timeout_s if e.timeout_s is not None else settings.timeout_s
        knobs = {k: (settings.options or {}).get(k, v[0]) for k, v in e.knobs.items()}
        with tempfile.TemporaryDirectory(prefix=f"rtbench-{self.name}-") as tmp:
            workdir = Path(tmp)
            inputs, main, deviations = self._inputs(job)
            for fname, text in inputs.items():
                (workdir / fname).write_text(text, encoding="utf-8")
            referenced = self._write_meshes(job, workdir)
            output = workdir / ("output" + EXTENSIONS[e.output])
            values = {"scene": workdir / main, "output": output, "width": width, "height": height,
                      "samples": job.camera.samples, "seed": settings.seed, "workdir": workdir,
                      "threads": settings.threads if settings.threads > 0 else (os.cpu_count() or 1), **knobs}
            argv = expand(e.command, values)
            try:
                rc, out, err, wall, timed_out = _run(argv, e.cwd, timeout)
            except OSError as exc:
                raise RenderError(f"{self.name}: cannot run {argv[0]}: {exc}") from None
            log = err + ("\n" if err and out else "") + out
            tail = stderr_tail(err)
            said = f"; stderr (last lines):\n{tail}" if tail else "; stderr was empty"
            if timed_out:
                raise RenderError(f"{self.name} timed out after {timeout:g} s (killed){said}", log=log,
                                  timed_out=True)
            if rc != 0:
                why = f"exit status {rc}" if rc > 0 else f"killed by signal {-rc}"
                raise RenderError(f"{self.name} failed ({why}){said}", log=log)
            if not output.is_file():
                raise RenderError(f"{self.name} exited 0 but wrote no output file ({{output}} = {output.name}, "
                                  f"expected {e.output}){said}", log=log)
            try:
                image = read_output(output, e.output)
            except (OSError, ValueError) as exc:
                raise RenderError(f"{self.name}: cannot read its output {output.name} as {e.output}: {exc}"
                                  f"{said}", log=log) from None
        if image.shape[:2] != (height, width):
            raise RenderError(f"{self.name} wrote a {image.shape[1]}×{image.shape[0]} image, expected "
                              f"{width}×{height} ({{width}}×{{height}}){said}", log=log)
        image = box_downsample(np.ascontiguousarray(image, dtype=np.float32), n)
        engine_s = parse_render_s(out + "\n" + err)
        timing = {"wall_s": wall, "render_s": wall if engine_s is None else engine_s}
        if engine_s is not None:
            timing["startup_s"] = max(0.0, wall - engine_s)
        info = EngineInfo(name=self.name, available=True, version=self._version(), variant="command",
                          details={"path": program})
        extra = {"command": argv, "input": e.input, "output": e.output, "supersample": n,
                 "render_s_source": "wall" if engine_s is None else "engine", "referenced_files": referenced}
        return RenderOutput(image=image, timing=timing, engine=info, deviations=deviations,
                            engine_inputs=inputs, log=log[-20000:], extra=extra)

    # -- quality knobs -------------------------------------------------------------------------------------
    def quality_knobs(self) -> list[QualityKnob]:
        out = []
        if self.engine.takes_samples():
            out.append(QualityKnob("samples", SAMPLES_VALUES, "n×n sub-pixel grid: n² primary rays per pixel",
                                   default=None))
        for k, values in self.engine.knobs.items():
            out.append(QualityKnob(k, tuple(values), f"{{{k}}} of the command (declared knob)", default=values[0]))
        return out
