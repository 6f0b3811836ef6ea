"""Running one Mitsuba render job in a child process (:mod:`harness.adapters.mitsuba_worker`).

The parent writes ``scene.xml`` (+ PLY files) and ``job.json`` into a temporary directory, starts
``python -m harness.adapters.mitsuba_worker DIR`` with the probed variant's ``DRJIT_LIBLLVM_PATH``, waits with a
timeout, reads back the EXR images and ``result.json`` and removes the directory. A crash (including an LLVM
abort), a non-zero exit or a timeout is a :class:`~harness.adapters.base.RenderError` carrying the child's
stderr; a missing Mitsuba is :class:`~harness.adapters.base.EngineUnavailable`.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from harness.adapters.base import EngineInfo, EngineUnavailable, RenderError
from harness.mitsuba_variant import INSTALL_MITSUBA, VariantChoice, choose_variant


@dataclass
class WorkerResult:
    """What one worker process produced: the film images (as rendered) and its timing report."""

    images: list[np.ndarray]
    report: dict[str, Any]
    wall_s: float
    log: str = ""
    variant: VariantChoice | None = field(default=None, repr=False)


def engine_info(name: str, choice: VariantChoice | None = None) -> EngineInfo:
    """``probe()`` for both Mitsuba adapters: version, variant, LLVM library and why."""
    choice = choice or choose_variant()
    details = {"llvm_path": choice.llvm_path or "", "variant_reason": choice.reason,
               "cached_probe": choice.cached,
               "attempts": [{"variant": a.variant, "llvm_path": a.llvm_path, "ok": a.ok, "error": a.error}
                            for a in choice.attempts]}
    if not choice.available:
        return EngineInfo(name, False, choice.mitsuba_version, "", choice.reason,
                          choice.install_command or INSTALL_MITSUBA, details)
    return EngineInfo(name, True, choice.mitsuba_version, choice.variant, "", choice.install_command, details)


def run_job(engine_inputs: dict[str, str], mode: str, renders: list[dict[str, Any]], threads: int = 0,
            timeout_s: float = 600.0, choice: VariantChoice | None = None) -> WorkerResult:
    """Render ``engine_inputs`` (``scene.xml`` + files) once per entry of ``renders`` in one child process."""
    choice = choice or choose_variant()
    if not choice.available:
        raise EngineUnavailable(f"Mitsuba is not usable: {choice.reason}", choice.install_command or INSTALL_MITSUBA)
    with tempfile.TemporaryDirectory(prefix="rtbench-mitsuba-") as tmp:
        job_dir = Path(tmp)
        for name, text in engine_inputs.items():
            (job_dir / name).write_text(text)
        (job_dir / "job.json").write_text(json.dumps({"variant": choice.variant, "mode": mode,
                                                      "threads": threads, "renders": renders}))
        env = choice.env()
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        cmd = [sys.executable, "-m", "harness.adapters.mitsuba_worker", str(job_dir)]
        t = time.perf_counter()
        try:
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired as exc:
            err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else (exc.stderr or "")
            raise RenderError(f"Mitsuba ({choice.variant}) timed out after {timeout_s:g} s", err,
                              timed_out=True) from None
        wall = time.perf_counter() - t
        log = (proc.stdout + proc.stderr).strip()
        if proc.returncode != 0:
            how = (f"was killed by signal {-proc.returncode}" if proc.returncode < 0
                   else f"exited with status {proc.returncode}")
            last = next((ln for ln in reversed(proc.stderr.splitlines()) if ln.strip()), "no output")
            if "No module named 'mitsuba'" in proc.stderr:
                raise EngineUnavailable("the mitsuba package is not installed", INSTALL_MITSUBA)
            raise RenderError(f"Mitsuba ({choice.variant}) {how}: {last.strip()[:300]}", log)
        try:
            report = json.loads((job_dir / "result.json").read_text())
            from harness.images import read_image

            images = [np.asarray(read_image(job_dir / f"render_{k}.exr"), dtype=np.float32)[..., :3]
                      for k in range(len(renders))]
        except (OSError, ValueError) as exc:
            raise RenderError(f"Mitsuba worker output unreadable: {exc}", log) from None
    return WorkerResult(images, report, wall, log, choice)
