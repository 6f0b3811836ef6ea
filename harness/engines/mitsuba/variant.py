"""Choosing the Mitsuba 3 variant (``llvm_ad_rgb`` or ``scalar_rgb``) and the LLVM library Dr.Jit loads.

``llvm_ad_rgb`` is ~10× faster than ``scalar_rgb`` but needs a working LLVM: on this project's CPU the system
LLVM 15 *aborts the process* during code generation (``LLVM ERROR: Cannot select``), LLVM 14 is refused by
Dr.Jit, and Debian's ``libllvm19`` works. So the choice is made by **probing in child processes**: for each
candidate library, a child with ``DRJIT_LIBLLVM_PATH`` set sets the variant and renders an 8×8 image (with a
fresh ``HOME``, so Dr.Jit's on-disk kernel cache cannot hide a broken code generator) under a timeout. An abort
or a timeout only kills the child.

Candidates, in order: ``DRJIT_LIBLLVM_PATH`` if the user set it; ``libLLVM.so.19.1`` / ``libLLVM-19.so``;
every other ``libLLVM`` of version ≥ 16 found on the system (newest first); then Dr.Jit's own default search.
The first that works wins; if none does, ``scalar_rgb`` (itself probed) is used and the reason says why.

The result is cached in ``$XDG_CACHE_HOME/rtbench/mitsuba_variant.json`` (default ``~/.cache/...``), keyed by
the Mitsuba and Dr.Jit versions and the candidate list; :func:`choose_variant` never raises.
"""

from __future__ import annotations

import glob
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

LLVM_VARIANT = "llvm_ad_rgb"
SCALAR_VARIANT = "scalar_rgb"
PREFERRED_LLVM = ("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")
LLVM_GLOBS = ("/usr/lib/x86_64-linux-gnu/libLLVM*.so*", "/usr/lib/llvm-*/lib/libLLVM*.so*",
              "/usr/lib64/libLLVM*.so*", "/usr/local/lib/libLLVM*.so*")
MIN_LLVM_MAJOR = 16
PROBE_TIMEOUT_S = 90.0
CACHE_SCHEMA = 1
INSTALL_MITSUBA = "pip install mitsuba drjit"
INSTALL_LLVM = "apt-get install libllvm19"

_PROBE_CODE = r"""
import json, sys, time
t = time.perf_counter()
import mitsuba as mi
mi.set_variant(sys.argv[1])
import numpy as np
scene = mi.load_dict({
    "type": "scene", "integrator": {"type": "direct"},
    "sensor": {"type": "perspective",
               "to_world": mi.ScalarTransform4f().look_at([0, 0, 4], [0, 0, 0], [0, 1, 0]),
               "film": {"type": "hdrfilm", "width": 8, "height": 8}},
    "ball": {"type": "sphere"}, "light": {"type": "point", "position": [0, 2, 4]}})
img = np.array(mi.render(scene, spp=1))
llvm = ""
try:
    llvm = next((line.split()[-1] for line in open("/proc/self/maps") if "libLLVM" in line), "")
except OSError:
    pass
print("RTBENCH_PROBE " + json.dumps({"ok": bool(np.isfinite(img).all() and img.max() > 0),
                                     "version": mi.__version__, "llvm_loaded": llvm,
                                     "seconds": time.perf_counter() - t}))
"""


@dataclass
class ProbeAttempt:
    """One child-process probe: which variant with which library, and what happened."""

    variant: str
    llvm_path: str | None  # None = Dr.Jit's default search
    ok: bool
    error: str = ""
    seconds: float = 0.0
    llvm_loaded: str = ""


@dataclass
class VariantChoice:
    """The variant to use, the LLVM library (``DRJIT_LIBLLVM_PATH``) to set, and why."""

    variant: str  # "" when Mitsuba is unusable
    llvm_path: str | None
    reason: str
    mitsuba_version: str = ""
    attempts: list[ProbeAttempt] = field(default_factory=list)
    cached: bool = False
    install_command: str = ""

    @property
    def available(self) -> bool:
        return bool(self.variant)

    def env(self, base: dict[str, str] | None = None) -> dict[str, str]:
        """The environment for a Mitsuba child process (``DRJIT_LIBLLVM_PATH`` set or removed)."""
        env = dict(os.environ if base is None else base)
        if self.variant == LLVM_VARIANT and self.llvm_path:
            env["DRJIT_LIBLLVM_PATH"] = self.llvm_path
        elif self.variant == LLVM_VARIANT:
            env.pop("DRJIT_LIBLLVM_PATH", None)
        return env

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VariantChoice:
        attempts = [ProbeAttempt(**a) for a in d.get("attempts", [])]
        return cls(**{**d, "attempts": attempts})


def _llvm_major(path: str) -> int | None:
    m = re.search(r"libLLVM[-.](?:so\.)?(\d+)", os.path.basename(path)) or re.search(r"llvm-(\d+)", path)
    return int(m.group(1)) if m else None


def candidate_llvm_paths(user_path: str | None = None) -> list[str | None]:
    """The LLVM libraries to try, best first; ``None`` (Dr.Jit's own search) is always last."""
    out: list[str | None] = []
    if user_path:
        out.append(user_path)
    for p in PREFERRED_LLVM:
        if os.path.exists(p) and os.path.realpath(p) not in {os.path.realpath(q) for q in out if q}:
            out.append(p)
    found: dict[str, tuple[int, str]] = {}
    for pattern in LLVM_GLOBS:
        for p in glob.glob(pattern):
            major = _llvm_major(p)
            if major is None or major < MIN_LLVM_MAJOR or not os.path.isfile(p):
                continue
            real = os.path.realpath(p)
            if real not in found or len(p) < len(found[real][1]):
                found[real] = (major, p)
    seen = {os.path.realpath(p) for p in out if p}
    for _major, p in sorted(found.values(), key=lambda mp: (-mp[0], mp[1])):
        if os.path.realpath(p) not in seen:
            out.append(p)
            seen.add(os.path.realpath(p))
    out.append(None)
    return out


def mitsuba_version() -> str:
    """The installed Mitsuba version without importing it ("" when not installed)."""
    from importlib import metadata

    try:
        return metadata.version("mitsuba")
    except metadata.PackageNotFoundError:
        return ""


def _drjit_version() -> str:
    from importlib import metadata

    try:
        return metadata.version("drjit")
    except metadata.PackageNotFoundError:
        return ""


def cache_path() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "rtbench" / "mitsuba_variant.json"


def _cache_key(candidates: list[str | None]) -> dict[str, Any]:
    return {"schema": CACHE_SCHEMA, "mitsuba": mitsuba_version(), "drjit": _drjit_version(),
            "python": sys.executable, "candidates": candidates}


def probe_one(variant: str, llvm_path: str | None, timeout: float = PROBE_TIMEOUT_S) -> ProbeAttempt:
    """Set ``variant`` and render 8×8 pixels in a child process; never raises."""
    env = dict(os.environ)
    if llvm_path:
        env["DRJIT_LIBLLVM_PATH"] = llvm_path
    else:
        env.pop("DRJIT_LIBLLVM_PATH", None)
    t = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rtbench-probe-") as home:
        env["HOME"] = home  # an empty Dr.Jit kernel cache: the probe must really compile
        try:
            proc = subprocess.run([sys.executable, "-c", _PROBE_CODE, variant], env=env, capture_output=True,
                                  text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return ProbeAttempt(variant, llvm_path, False, f"timed out after {timeout:g} s",
                                time.perf_counter() - t)
        except OSError as exc:
            return ProbeAttempt(variant, llvm_path, False, f"cannot start {sys.executable}: {exc}",
                                time.perf_counter() - t)
    seconds = time.perf_counter() - t
    for line in proc.stdout.splitlines():
        if line.startswith("RTBENCH_PROBE "):
            info = json.loads(line[len("RTBENCH_PROBE "):])
            if proc.returncode == 0 and info.get("ok"):
                return ProbeAttempt(variant, llvm_path, True, "", seconds, info.get("llvm_loaded", ""))
            return ProbeAttempt(variant, llvm_path, False, "rendered a blank or non-finite test image",
                                seconds, info.get("llvm_loaded", ""))
    return ProbeAttempt(variant, llvm_path, False, _summarise_failure(proc.returncode, proc.stderr), seconds)


def _summarise_failure(returncode: int, stderr: str) -> str:
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    key = next((ln for ln in lines if "LLVM ERROR" in ln), None)
    key = key or next((ln for ln in reversed(lines) if "Error" in ln or "error" in ln), None)
    key = key or (lines[-1] if lines else "no output")
    how = f"killed by signal {-returncode}" if returncode < 0 else f"exit status {returncode}"
    if returncode in (-6, 134):
        how = "aborted (SIGABRT)"
    return f"{how}: {key[:300]}"


def choose_variant(refresh: bool = False, timeout: float = PROBE_TIMEOUT_S) -> VariantChoice:
    """The best working variant (cached on disk); never raises."""
    version = mitsuba_version()
    if not version:
        return VariantChoice("", None, "the mitsuba package is not installed", install_command=INSTALL_MITSUBA)
    user = os.environ.get("DRJIT_LIBLLVM_PATH") or None
    candidates = candidate_llvm_paths(user)
    key = _cache_key(candidates)
    path = cache_path()
    if not refresh:
        try:
            data = json.loads(path.read_text())
            if data.get("key") == key:
                choice = VariantChoice.from_dict(data["choice"])
                choice.cached = True
                return choice
        except (OSError, ValueError, KeyError, TypeError):
            pass
    choice = _probe_all(candidates, user, version, timeout)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"key": key, "choice": choice.to_dict()}, indent=1))
        os.replace(tmp, path)
    except OSError:
        pass
    return choice


def _describe_lib(p: str | None) -> str:
    return p if p else "Dr.Jit's default LLVM search"


def _probe_all(candidates: list[str | None], user: str | None, version: str, timeout: float) -> VariantChoice:
    attempts: list[ProbeAttempt] = []
    for lib in candidates:
        a = probe_one(LLVM_VARIANT, lib, timeout)
        attempts.append(a)
        if a.ok:
            why = [f"{LLVM_VARIANT} works with {_describe_lib(lib)}"]
            if a.llvm_loaded and a.llvm_loaded != lib:
                why.append(f"(loaded {a.llvm_loaded})")
            failed = [x for x in attempts[:-1]]
            if failed:
                why.append("; failed first: " + "; ".join(f"{_describe_lib(x.llvm_path)}: {x.error}"
                                                          for x in failed))
            if user and lib != user:
                why.append(f"; DRJIT_LIBLLVM_PATH={user} does not work, ignored")
            return VariantChoice(LLVM_VARIANT, lib or None, " ".join(why), version, attempts)
    s = probe_one(SCALAR_VARIANT, None, timeout)
    attempts.append(s)
    fails = "; ".join(f"{_describe_lib(x.llvm_path)}: {x.error}" for x in attempts[:-1])
    if s.ok:
        return VariantChoice(SCALAR_VARIANT, None, f"{SCALAR_VARIANT} (~10× slower): no LLVM library works "
                             f"with {LLVM_VARIANT} ({fails}); install one with `{INSTALL_LLVM}`", version,
                             attempts, install_command=INSTALL_LLVM)
    return VariantChoice("", None, f"no Mitsuba variant works: {fails}; {SCALAR_VARIANT}: {s.error}", version,
                         attempts, install_command=INSTALL_MITSUBA)
