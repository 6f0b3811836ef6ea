"""The render and metrics cache of ``rtbench compare`` (under ``OUT/.cache``), so unchanged cells are reused.

Render key = SHA-256 of ``{scene content hash, renderer, RenderSettings.key(), repeat, engine fingerprint,
CACHE_VERSION}``. The *engine fingerprint* (:func:`engine_fingerprint`) is computed without importing or
running the engine, so a warm run never imports Mitsuba or compiles numba: the installed distribution
version of Python engines (``importlib.metadata``), the path/size/mtime of a binary engine (POV-Ray), a command
engine's declaration (``EngineSpec.config``: its command, formats and its program files' SHA-256), and the
SHA-256 of every project source the engine's folder can import (found by walking the imports' AST, with the
modules it runs as subprocesses: :mod:`harness.engines.fingerprint`), so a change to any file the engine
imports (``harness/images.py``, ``harness/scene/model.py``, …) invalidates its entries. The engine's self-reported
version and variant are stored in the entry's ``meta.json`` (and in the results' provenance).

Pair key (metrics of one engine image against its reference) = SHA-256 of ``{reference key, test key,
METRICS_VERSION, pixel_threshold}``.

Layout::

    OUT/.cache/render/<key>/image.exr, image.png, meta.json, inputs/<engine input files>
    OUT/.cache/pair/<key>/metrics.json, flip.png, diff.png

Each entry is written into a temporary directory beside it and moved into place with one ``os.replace``;
``meta.json`` / ``metrics.json`` are written last and an entry without them is ignored, so a run killed at any
point (SIGINT, SIGKILL) never leaves an entry that is read as valid. Only successful renders are cached.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from functools import cache
from pathlib import Path
from typing import Any

CACHE_VERSION = 1

def _sha(obj: Any) -> str:
    blob = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def engine_fingerprint(renderer: str) -> str:
    """A cheap fingerprint of everything outside the scene that shapes ``renderer``'s image (module doc)."""
    return _engine_fingerprint(renderer, os.environ.get("PATH", ""))


def engine_source_files(renderer: str) -> list[Path]:
    """The project files whose code ``renderer`` can run (:func:`harness.engines.fingerprint.engine_sources`
    of its folder), sorted; [] for a name no engine has."""
    from harness import engines
    from harness.engines.fingerprint import engine_sources

    s = engines.find(renderer)
    if s is None:
        return []
    return sorted(set(engine_sources(s.package, s.subprocesses, s.sources).values()))


@cache
def _engine_fingerprint(renderer: str, _path_env: str) -> str:  # memoised per PATH (binaries are looked up)
    from harness import engines
    from harness.engines.fingerprint import display_path

    s = engines.find(renderer)
    dists, binaries = (s.dists, s.binaries) if s else ((), ())
    parts: dict[str, Any] = {"renderer": renderer}
    for d in dists:
        try:
            parts[f"dist:{d}"] = importlib.metadata.version(d)
        except importlib.metadata.PackageNotFoundError:
            parts[f"dist:{d}"] = None
    for b in binaries:
        path = shutil.which(b)
        if path:
            st = os.stat(path)
            parts[f"bin:{b}"] = [os.path.realpath(path), st.st_size, int(st.st_mtime)]
        else:
            parts[f"bin:{b}"] = None
    if s is not None and s.config:  # a command engine's declaration (its command, formats, program hashes)
        parts["config"] = dict(s.config)
    h = hashlib.sha256()
    for f in engine_source_files(renderer):
        h.update(display_path(f).encode())
        h.update(f.read_bytes())
    parts["sources"] = h.hexdigest()
    return _sha(parts)


def render_key(scene_hash: str, renderer: str, settings: Mapping[str, Any], repeat: int,
               fingerprint: str | None = None) -> str:
    """The cache key of one render (see module doc)."""
    fp = engine_fingerprint(renderer) if fingerprint is None else fingerprint
    return _sha({"v": CACHE_VERSION, "scene": scene_hash, "renderer": renderer, "settings": dict(settings),
                 "repeat": repeat, "engine": fp})


def pair_key(ref_key: str, test_key: str, metrics_version: int, pixel_threshold: float) -> str:
    return _sha({"v": CACHE_VERSION, "ref": ref_key, "test": test_key, "metrics": metrics_version,
                 "pixel_threshold": pixel_threshold})


def _write_entry(final: Path, fill: Callable[[Path], None]) -> Path:
    """Create ``final`` atomically: ``fill(tmpdir)`` writes the files, then one ``os.replace``."""
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name[:16]}.", dir=final.parent))
    try:
        fill(tmp)
        if final.exists():  # --force: move the old entry away first (os.replace cannot replace a full dir)
            old = Path(tempfile.mkdtemp(prefix=f".old.{final.name[:16]}.", dir=final.parent))
            os.replace(final, old / "entry")
            shutil.rmtree(old, ignore_errors=True)
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


class Cache:
    """Render and pair-metrics entries under ``root`` (normally ``OUT/.cache``)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def sweep_temporaries(self, max_age_s: float = 3600.0) -> int:
        """Remove temporary entry dirs (``.<name>.*``) left by killed runs and older than ``max_age_s``."""
        import time

        removed = 0
        for sub in ("render", "pair"):
            d = self.root / sub
            if not d.is_dir():
                continue
            for p in d.iterdir():
                try:
                    if p.name.startswith(".") and time.time() - p.stat().st_mtime > max_age_s:
                        shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink()
                        removed += 1
                except OSError:
                    pass
        return removed

    def render_dir(self, key: str) -> Path:
        return self.root / "render" / key

    def pair_dir(self, key: str) -> Path:
        return self.root / "pair" / key

    # -- renders -------------------------------------------------------------------------------------------
    def load_render(self, key: str) -> dict[str, Any] | None:
        """The entry's ``meta.json`` (plus ``dir``) if it is complete, else None."""
        d = self.render_dir(key)
        meta = _read_json(d / "meta.json")
        if meta is None or meta.get("key") != key or not (d / "image.exr").exists():
            return None
        meta["dir"] = str(d)
        return meta

    def store_render(self, key: str, image: Any, meta: Mapping[str, Any],
                     engine_inputs: Mapping[str, str]) -> dict[str, Any]:
        """Store a finished render: ``image.exr`` (+ ``image.png``), engine inputs, then ``meta.json``."""
        from harness.images import write_render
        from harness.results import jsonable

        full = dict(jsonable(meta))
        full["key"] = key
        full["engine_inputs"] = sorted(engine_inputs)

        def fill(tmp: Path) -> None:
            write_render(tmp / "image.exr", image)
            if engine_inputs:
                (tmp / "inputs").mkdir()
                for name, text in engine_inputs.items():
                    (tmp / "inputs" / Path(name).name).write_text(text, encoding="utf-8")
            (tmp / "meta.json").write_text(json.dumps(full, indent=1, allow_nan=False), encoding="utf-8")

        d = _write_entry(self.render_dir(key), fill)
        full["dir"] = str(d)
        return full

    # -- pair metrics ---------------------------------------------------------------------------------------
    def load_pair(self, key: str) -> dict[str, Any] | None:
        d = self.pair_dir(key)
        m = _read_json(d / "metrics.json")
        if m is None or m.get("key") != key:
            return None
        m["dir"] = str(d)
        return m

    def store_pair(self, key: str, metrics: Mapping[str, Any], maps: Mapping[str, Callable[[Path], None]]
                   ) -> dict[str, Any]:
        """Store pair metrics; ``maps`` maps a file name to a writer ``f(path)`` (error-map images)."""
        full = dict(metrics)
        full["key"] = key
        full["files"] = sorted(maps)

        def fill(tmp: Path) -> None:
            for name, writer in maps.items():
                writer(tmp / name)
            (tmp / "metrics.json").write_text(json.dumps(full, indent=1, allow_nan=False), encoding="utf-8")

        d = _write_entry(self.pair_dir(key), fill)
        full["dir"] = str(d)
        return full


def copy_atomic(src: str | Path, dst: str | Path) -> None:
    """Copy a file so that ``dst`` is always either absent/old or complete (temp file + ``os.replace``).

    A hard link where the file system allows it (cache entries are written once and never modified, so the
    report's images share the cache's bytes on disk), else a byte copy."""
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dst.name}.", dir=dst.parent)
    os.close(fd)
    try:
        try:
            os.unlink(tmp)
            os.link(src, tmp)
        except OSError:
            shutil.copyfile(src, tmp)
        os.replace(tmp, dst)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
