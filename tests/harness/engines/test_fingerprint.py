"""An engine's cache fingerprint covers every project file it can import (harness.engines.fingerprint), found
without importing anything, so a change to any of them invalidates its cache entries."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from harness import cache, engines
from harness.engines import fingerprint

ROOT = Path(__file__).resolve().parents[3]


def _rel(paths: list[Path]) -> set[str]:
    return {str(p.relative_to(ROOT)) for p in paths if p.is_relative_to(ROOT)}


def test_sources_cover_the_shared_modules_the_old_lists_missed() -> None:
    files = {n: _rel(cache.engine_source_files(n)) for n in engines.RENDERERS}
    for name, fs in files.items():
        assert "harness/scene/model.py" in fs, name  # Polygon.normal etc. feed every converter/adapter
        assert "harness/engines/base.py" in fs, name
    assert "harness/images.py" in files["mitsuba"]  # box_downsample of the n·W × n·H film
    assert "harness/images.py" in files["povray"]  # read_image, box_downsample
    assert "harness/emulation.py" in files["reference"]
    assert any(f.startswith("reference_tracer/") for f in files["reference"])
    # the worker runs as `python -m`: declared as a subprocess, it brings the integrator into both Mitsuba engines
    for name in ("mitsuba", "mitsuba-physical"):
        assert {"harness/engines/mitsuba/worker.py", "harness/engines/mitsuba/whitted.py"} <= files[name], name
    # one engine's folder is not in another's fingerprint (the registry imports them by name)
    assert not any(f.startswith("harness/engines/povray/") for f in files["mitsuba"])
    assert not any(f.startswith("harness/engines/mitsuba") for f in files["povray"])


def test_static_sources_include_everything_the_adapter_imports_at_run_time() -> None:
    """The dynamic truth: the project files loaded by importing each adapter (and probing its converter) are a
    subset of the statically found ones."""
    code = (
        "import json, sys\n"
        "from harness import engines\n"
        "out = {}\n"
        "for n in engines.RENDERERS:\n"
        "    before = set(sys.modules)\n"
        "    mod = engines.spec(n).adapter.split(':')[0]\n"
        "    __import__(mod)\n"
        "out = sorted({getattr(m, '__file__', None) or '' for m in sys.modules.values()})\n"
        "print(json.dumps(out))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True,
                       env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    loaded = {f for f in _rel([Path(f) for f in json.loads(p.stdout) if f]) if f.startswith("harness/")}
    static = set().union(*(_rel(cache.engine_source_files(n)) for n in engines.RENDERERS))
    # the registry and specs of every engine are loaded by this script's registry calls, not by an adapter
    loaded -= {"harness/engines/fingerprint.py"}
    assert loaded <= static, sorted(loaded - static)


def test_fingerprint_imports_nothing() -> None:
    """A warm run learns its cache is valid without importing numpy, numba, Mitsuba or any adapter."""
    code = ("import sys\nfrom harness import cache, engines\n"
            "[cache.engine_fingerprint(n) for n in engines.RENDERERS]\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'numba', 'mitsuba', 'drjit')\n"
            "             or m.endswith('.adapter') or m.startswith('reference_tracer')))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True,
                       env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert p.stdout.strip() == "[]", p.stdout


@pytest.fixture
def project_copy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of harness/ and reference_tracer/ that the fingerprint reads instead of the checkout."""
    root = tmp_path / "project"
    for pkg in ("harness", "reference_tracer"):
        shutil.copytree(ROOT / pkg, root / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(fingerprint, "ROOT", root)
    cache._engine_fingerprint.cache_clear()
    yield root
    cache._engine_fingerprint.cache_clear()


def _fingerprints() -> dict[str, str]:
    cache._engine_fingerprint.cache_clear()
    return {n: cache.engine_fingerprint(n) for n in engines.RENDERERS}


def test_a_change_to_any_imported_file_invalidates_the_cache_entry(project_copy: Path) -> None:
    before = _fingerprints()
    files = {n: _rel_to(project_copy, cache.engine_source_files(n)) for n in engines.RENDERERS}
    assert "harness/images.py" in files["mitsuba"]
    keys = {n: cache.render_key("h", n, {}, 1) for n in engines.RENDERERS}
    every = sorted(set().union(*files.values()))
    assert len(every) > 20
    for rel in every:
        path = project_copy / rel
        original = path.read_bytes()
        path.write_bytes(original + b"\n# changed\n")
        try:
            after = _fingerprints()
            for n in engines.RENDERERS:
                changed = after[n] != before[n]
                assert changed == (rel in files[n]), (rel, n)
                if changed:
                    assert cache.render_key("h", n, {}, 1) != keys[n]
        finally:
            path.write_bytes(original)
    assert _fingerprints() == before


def _rel_to(root: Path, paths: list[Path]) -> set[str]:
    return {str(p.relative_to(root)) for p in paths if p.is_relative_to(root)}


def test_a_new_import_is_followed(project_copy: Path) -> None:
    """Adding an import of another project module to an engine file brings that module in (nothing to list)."""
    target = project_copy / "harness" / "engines" / "povray" / "converter.py"
    assert "harness/pareto.py" not in _rel_to(project_copy, cache.engine_source_files("povray"))
    target.write_text(target.read_text() + "\n\ndef _late():\n    from harness import pareto  # noqa: F401\n")
    assert "harness/pareto.py" in _rel_to(project_copy, cache.engine_source_files("povray"))


def test_static_imports_resolve_relative_and_from_imports(tmp_path: Path) -> None:
    f = tmp_path / "m.py"
    f.write_text("import a.b\nfrom . import c\nfrom ..d import e\nfrom x import (y, z)\n"
                 "def f():\n    import late\n")
    got = fingerprint.static_imports(f, "pkg.sub.m")
    assert {"a.b", "pkg.sub", "pkg.sub.c", "pkg.d", "pkg.d.e", "x", "x.y", "x.z", "late"} <= got


def test_an_installed_wheel_follows_only_rtbench_s_own_packages(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """In site-packages every distribution's packages sit beside harness/: numpy is not project code (taking
    every package made a compare parse ≈2 300 files for 12 s), while harness and reference_tracer still are."""
    for pkg in ("harness", "reference_tracer", "numpy", "dask"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
    monkeypatch.setattr(fingerprint, "ROOT", tmp_path)
    assert fingerprint.project_packages() == {"harness", "reference_tracer"}
    (tmp_path / "reference_tracer" / "__init__.py").unlink()  # a selftest mutant tree: harness/ alone
    assert fingerprint.project_packages() == {"harness"}
