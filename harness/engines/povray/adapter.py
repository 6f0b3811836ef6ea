"""POV-Ray 3.7 (the Debian ``povray`` binary, run as a subprocess) as a lecture-model engine.

Mapping (lecture term → POV-Ray SDL, written by :mod:`harness.engines.povray.converter`)
======================================================================================

==============================  ==============================================================================
lecture                         POV-Ray 3.7 SDL
==============================  ==============================================================================
right-handed world              left-handed: every point/vector has z negated (a mirror); the camera's
                                right/up vectors are the mirrored u, v, so the image is not mirrored
world scale                     without infinite planes every length (points, radii, fade distances) is × 2^k
                                (extent ≈ 1e4; exact in binary): POV ignores hits nearer than 1e-4 units
                                (MIN_ISECT_DEPTH), e.g. a mirror ray leaving 1e-5 above a mirror/floor corner;
                                with planes 1 (POV also ignores hits farther than 1e7: the plane's horizon)
camera eye, look_at, up, fov    ``camera { perspective location E direction w right 2·tan(fov/2)·(W/H)·u
                                up 2·tan(fov/2)·v }`` (explicit vectors: POV's ray is direction + x0·right +
                                y0·up, x0, y0 ∈ [−½, ½] at pixel centres (px+½)/W, tracepixel.cpp)
samples = n                     render n·W × n·H with ``-A`` (one ray per pixel centre), box-filter n×n blocks
I_a                             ``global_settings { ambient_light rgb I_a }`` (3.7 default is 1)
max_depth                       ``max_trace_level max_depth`` (primary ray = level 1), ``adc_bailout 0``
colours                         ``assumed_gamma 1.0``; output ``+FE`` (OpenEXR, half float, linear, unclamped)
background                      ``background { rgb B }`` (returned by missed rays, emits nothing)
point light I_p                 ``light_source { P color rgb I_p }`` (no fade by default: fade_power 0)
f_att c1 only                   intensity × min(1, 1/c1)
f_att c1 + c_k d^k (k = 1, 2)   ``fade_distance (c1/c_k)^(1/k) fade_power k``, intensity / (2 c1)
                                (POV: 2/(1 + (d/fade_distance)^fade_power)); exact where c1 + c_k d_min^k ≥ 1
f_att c_k d^k only              tiny ``fade_distance`` fd (1e-6 × nearest distance), intensity / (2 c_k fd^k)
O_d, kt                         ``pigment { rgbt <O_d, kt> }`` (transmit, not filter: untinted);
                                ``rgb`` if kt = 0
ka, kd                          ``finish { ambient ka/(1−kt) diffuse kd/(1−kt) }`` (POV scales both by
                                1 − filter − transmit); kt = 1 is written as transmit 1 − 2⁻²⁰ (opacity 2⁻²⁰
                                exactly in float32) so the compensation still works
ks, n                           ``specular ks roughness 1/n`` (Blinn (N·H)^(1/roughness), unnormalised, not
                                scaled by transmit); ``phong`` is (R·L)^size and is not used
kr                              ``reflection { kr }`` (one value: min = max, untinted), only if kr > 0 and
                                max_depth > 1
kt I_t, ior                     ``interior { ior }`` only where kt > 0 and max_depth > 1; ior = 1 is written
                                1 + 2⁻²⁰ (POV treats |ior − 1| < 1e-10 as a "continued" ray that does not
                                count as a trace level)
total internal reflection       no SDL needed: POV replaces kr·I_r + kt·I_t at that hit by one unfiltered
                                mirror ray of weight 1 (trace.cpp), the team's TIR rule
S_i (shadow)                    POV's shadow rays are straight and × (filter·O_d + transmit) = kt per crossing
sphere / plane / polygon        ``sphere { c, r }`` / ``plane { n, n·p }`` / ``polygon { N+1, v0 … v0 }``
                                (even–odd test in the polygon's plane: concave polygons work)
smooth polygon (``normals``)    its canonical triangles (harness.scene.triangulate) as ``smooth_triangle`` s
                                with float64-normalised normals mirrored in z (POV's parser normalises again,
                                parse.cpp); a triangle whose unit normals straddle its plane — which
                                smooth_triangle drops (triangle.cpp Compute_Smooth_Triangle) — in a ``mesh``;
                                POV's normal is N_s everywhere (trace.cpp), the README's "Smooth patches" rules
smooth mesh                     ``mesh2`` with ``normal_vectors`` (unit, mirrored in z; float32 in POV-Ray)
cylinder / cone (open)          ``cylinder { b, a, r open }`` / ``cone { b, rb, a, ra open }`` (no caps); a
                                transmissive one that bends light (ior ≠ 1) is a ``refraction-interface``
                                deviation (an open quadric bounds no solid; not emulable); at ior 1 POV's
                                interior stack cannot change a direction, so none is declared
transmissive polygons           one ``union`` per material with ONE interior: POV's refraction enters/leaves by
                                a per-ray stack of interior pointers (trace.cpp ComputeRefraction), not by an
                                inside test, so a closed, outward-oriented polygon solid (camera outside)
                                enters at the first face and leaves at the next, as the normal rule does
==============================  ==============================================================================

Known deviations (reported by ``convert`` only when the scene needs them)
=========================================================================

Each deviation names its scope (the lights / objects / materials it applies to) and, where the reference tracer
can render the approximation, its emulation (:mod:`harness.emulation`); only an emulated deviation can make a
failing cell ``expected-deviation`` (the engine must pass against the emulated image).

=============================  ===================================  =============================================
Quality knobs (``RenderSettings.options``): ``antialias`` (None = ``-A`` + the supersampling rule, or a
threshold 0.0–0.3 for ``+A``), ``antialias_method`` (1|2, ``+AM``), ``antialias_depth`` (``+R``),
``max_trace_level``; ``extra_sdl`` (tests only) is appended to the scene verbatim.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from harness.engines.base import (
    Conversion,
    EngineInfo,
    EngineUnavailable,
    QualityKnob,
    RenderError,
    RenderOutput,
    RenderSettings,
)
from harness.engines.povray import converter as povray_sdl
from harness.images import box_downsample, read_image
from harness.scene import Scene

NAME = "povray"
BINARY = "povray"
INSTALL_COMMAND = "apt-get install povray"

#: The user configuration POV-Ray reads from $HOME/.povray/3.7/povray.conf (HOME is the per-render temporary
#: directory): no file I/O outside the working directory, no shell-outs.
POVRAY_CONF = """[File I/O Security]
restricted
[Shellout Security]
forbidden
[Permitted Paths]
read+write* = "."
"""

_TIME_RE = r"\(\s*([0-9.]+) seconds\)"
_STAT_RES = {
    "pixels": re.compile(r"^Pixels:\s+(\d+)\s+Samples:\s+(\d+)", re.M),
    "rays": re.compile(r"^Rays:\s+(\d+)", re.M),
    "shadow": re.compile(r"^Shadow Ray Tests:\s+(\d+)", re.M),
    "reflected": re.compile(r"^Reflected Rays:\s+(\d+)", re.M),
    # POV-Ray 3.7 prints "Reflected Rays: N   Total Internal: M"; N already counts the M total internal
    # reflections (trace.cpp ComputeReflection counts every mirror ray), so M is informational only
    "internal_reflected": re.compile(r"^Reflected Rays:\s+\d+\s+Total Internal:\s+(\d+)", re.M),
    "refracted": re.compile(r"^Refracted Rays:\s+(\d+)", re.M),
    "transmitted": re.compile(r"^Transmitted Rays:\s+(\d+)", re.M),
}


def _find_binary() -> str | None:
    return shutil.which(BINARY, path=os.environ.get("PATH", os.defpath))


def parse_times(log: str) -> dict[str, float]:
    """POV-Ray's own times in seconds from its statistics (``Parse Time``, ``Bounding Time``, ``Photon Time``,
    ``Radiosity Time``, ``Trace Time``); phases that did not run are absent."""
    out: dict[str, float] = {}
    phases = (("parse_s", "Parse Time"), ("bounding_s", "Bounding Time"), ("photon_s", "Photon Time"),
              ("radiosity_s", "Radiosity Time"), ("trace_s", "Trace Time"))
    for key, label in phases:
        m = re.search(label + r":[^\n]*?" + _TIME_RE, log)
        if m:
            out[key] = float(m.group(1))
    return out


def parse_rays(log: str) -> dict[str, int] | None:
    """Ray counts from POV-Ray's render statistics, mapped to ``primary`` (pixels + extra antialiasing
    samples), ``shadow`` (shadow ray tests: one per segment between transparent crossings), ``reflected``
    (including total internal reflections), ``refracted`` (including straight transmissions), ``total``
    (POV's traced rays plus shadow ray tests)."""
    found = {k: r.search(log) for k, r in _STAT_RES.items()}
    if found["pixels"] is None or found["rays"] is None:
        return None

    def get(k: str, group: int = 1) -> int:
        m = found[k]
        return int(m.group(group)) if m else 0

    rays = {
        "primary": get("pixels") + get("pixels", 2),
        "shadow": get("shadow"),
        "reflected": get("reflected"),
        "refracted": get("refracted") + get("transmitted"),
    }
    rays["total"] = get("rays") + rays["shadow"]
    return rays


def povray_error_message(log: str) -> str:
    """The part of POV-Ray's stderr that says what went wrong (parse error with file/line, fatal error)."""
    lines = log.splitlines()
    for i, line in enumerate(lines):
        if re.search(r"(Parse Error|Fatal error|Error:|error:)", line):
            start = max(0, i - 3)
            return "\n".join(s for s in lines[start:i + 4] if s.strip()).strip()
    tail = [s for s in lines if s.strip()][-6:]
    return "\n".join(tail).strip() or "POV-Ray failed without a message"


class PovRayAdapter:
    """POV-Ray 3.7 rendering the lecture model (see the module docstring for the mapping)."""

    name = NAME
    lecture_model = True
    deterministic = True

    # -- probe ---------------------------------------------------------------------------------------------
    def probe(self) -> EngineInfo:
        path = _find_binary()
        if path is None:
            return EngineInfo(name=NAME, available=False, reason=f"'{BINARY}' not found on PATH",
                              install_command=INSTALL_COMMAND)
        try:
            with tempfile.TemporaryDirectory(prefix="rtbench-povray-") as home:
                _write_conf(Path(home))
                r = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30,
                                   env=_env(home), cwd=home)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return EngineInfo(name=NAME, available=False, reason=f"{path} --version failed: {exc}",
                              install_command=INSTALL_COMMAND, details={"path": path})
        text = r.stderr + r.stdout
        m = re.search(r"POV-Ray\s+([0-9][0-9A-Za-z.\-+]*)", text)
        if m is None:
            return EngineInfo(name=NAME, available=False, reason=f"{path} --version printed no version: "
                              f"{text.strip()[:200]}", install_command=INSTALL_COMMAND,
                              details={"path": path})
        return EngineInfo(name=NAME, available=True, version=m.group(1), variant="lecture",
                          details={"path": path})

    # -- convert ------------------------------------------------------------------------------------------
    def convert(self, scene: Scene, settings: RenderSettings) -> Conversion:
        sdl = self._sdl(scene, settings)
        return Conversion(engine_inputs={"scene.pov": sdl.text}, deviations=list(sdl.deviations))

    def _sdl(self, scene: Scene, settings: RenderSettings) -> povray_sdl.SdlConversion:
        opts = settings.options or {}
        depth = opts.get("max_trace_level")
        if depth is None:
            depth = settings.max_depth
        extra = opts.get("extra_sdl", "")
        if not isinstance(extra, str):
            raise TypeError("options['extra_sdl'] must be a string")
        return povray_sdl.convert(scene, max_depth=depth, extra_sdl=extra)

    # -- render -------------------------------------------------------------------------------------------
    def render(self, scene: Scene, settings: RenderSettings) -> RenderOutput:
        path = _find_binary()
        if path is None:
            raise EngineUnavailable(f"'{BINARY}' not found on PATH", INSTALL_COMMAND)
        sdl = self._sdl(scene, settings)
        opts = settings.options or {}
        antialias = opts.get("antialias")
        n = int(settings.samples if settings.samples is not None else scene.camera.samples)
        if antialias is not None:
            n = 1  # POV-Ray's own adaptive antialiasing replaces the n×n grid
        w, h = scene.camera.width * n, scene.camera.height * n
        threads = settings.threads if settings.threads > 0 else (os.cpu_count() or 1)

        args = [path, "-D", "+FE", f"+W{w}", f"+H{h}", f"+WT{threads}", "+V", "-P", "-UA",
                "+Iscene.pov", "+Orender.exr"]
        if antialias is None:
            args.insert(2, "-A")
        else:
            thr = float(antialias)
            method = int(opts.get("antialias_method", 1))
            adepth = int(opts.get("antialias_depth", 3))
            args[2:2] = [f"+A{thr:.4f}", f"+AM{method}", f"+R{adepth}", "-J"]

        with tempfile.TemporaryDirectory(prefix="rtbench-povray-") as tmp:
            home = Path(tmp)
            _write_conf(home)
            (home / "scene.pov").write_text(sdl.text, encoding="utf-8")
            t0 = time.perf_counter()
            try:
                r = subprocess.run(args, capture_output=True, text=True, errors="replace", cwd=tmp,
                                   env=_env(tmp), timeout=settings.timeout_s)
            except subprocess.TimeoutExpired as exc:
                log = _text(exc.stderr) + _text(exc.stdout)
                raise RenderError(f"POV-Ray timed out after {settings.timeout_s:g} s", log=log,
                                  timed_out=True) from None
            except OSError as exc:
                raise RenderError(f"cannot run {path}: {exc}") from None
            wall = time.perf_counter() - t0
            log = r.stderr + r.stdout
            out_file = home / "render.exr"
            if r.returncode != 0 or not out_file.exists():
                why = (f"exit status {r.returncode}" if r.returncode >= 0
                       else f"killed by signal {-r.returncode}")
                raise RenderError(f"POV-Ray failed ({why}): {povray_error_message(log)}", log=log)
            try:
                image = read_image(out_file)
            except OSError as exc:
                raise RenderError(f"cannot read POV-Ray's output: {exc}", log=log) from None

        if image.shape[:2] != (h, w):
            raise RenderError(f"POV-Ray wrote a {image.shape[1]}×{image.shape[0]} image, expected {w}×{h}",
                              log=log)
        image = box_downsample(np.ascontiguousarray(image, dtype=np.float32), n)
        times = parse_times(log)
        render_s = times.get("trace_s", wall) + times.get("photon_s", 0.0) + times.get("radiosity_s", 0.0)
        timing = {"render_s": render_s, "wall_s": wall, "startup_s": max(0.0, wall - render_s)}
        info = EngineInfo(name=NAME, available=True, version=_version_from_log(log), variant="lecture",
                          details={"path": path})
        extra: dict[str, Any] = {"pov_times": times, "command": [Path(args[0]).name, *args[1:]],
                                 "supersample": n}
        return RenderOutput(image=image, timing=timing, engine=info, deviations=list(sdl.deviations),
                            rays=parse_rays(log), engine_inputs={"scene.pov": sdl.text}, log=log, extra=extra)

    # -- quality knobs ------------------------------------------------------------------------------------
    def quality_knobs(self) -> list[QualityKnob]:
        return [
            QualityKnob("antialias", (None, 0.3, 0.1, 0.03, 0.0),
                        "None: one ray per pixel centre (+ the samples=n grid); a threshold: POV-Ray's "
                        "adaptive antialiasing (+A), lower is more rays and smoother edges", default=None),
            QualityKnob("antialias_method", (1, 2), "+AM1 non-recursive, +AM2 recursive supersampling",
                        default=1),
            QualityKnob("antialias_depth", (1, 2, 3, 4), "+R: antialiasing subdivision depth (rays per pixel "
                        "up to depth²/4^depth)", default=3),
            QualityKnob("max_trace_level", (1, 2, 3, 4, 6, 8), "ray generations (scene max_depth by default)",
                        default=None),
        ]


def _write_conf(home: Path) -> None:
    conf = home / ".povray" / "3.7"
    conf.mkdir(parents=True, exist_ok=True)
    (conf / "povray.conf").write_text(POVRAY_CONF, encoding="ascii")


def _env(home: str | Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("POV")}
    env["HOME"] = str(home)
    return env


def _text(x: bytes | str | None) -> str:
    if x is None:
        return ""
    return x.decode("utf-8", "replace") if isinstance(x, bytes) else x


def _version_from_log(log: str) -> str:
    m = re.search(r"Version\s+([0-9][0-9A-Za-z.\-+]*)", log)
    return m.group(1) if m else ""
