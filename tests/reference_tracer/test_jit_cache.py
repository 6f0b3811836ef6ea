"""reference_tracer.jit_cache: a module's numba cache is dropped exactly when it or a module it imports changed."""

from __future__ import annotations

from pathlib import Path

import pytest

from reference_tracer import jit_cache


@pytest.fixture
def package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    pkg = tmp_path / "reference_tracer"
    pkg.mkdir()
    (pkg / "vecmath.py").write_text("def dot(a, b):\n    return a\n")
    (pkg / "shading.py").write_text("from reference_tracer.vecmath import dot\n")
    (pkg / "whitted.py").write_text("from reference_tracer.shading import dot\nfrom . import camera\n")
    (pkg / "camera.py").write_text("import numpy as np\n")
    (pkg / "bvh.py").write_text("x = 1\n")
    (pkg / "api.py").write_text("from reference_tracer.whitted import render_kernel\n")
    monkeypatch.setattr(jit_cache, "PACKAGE_DIR", pkg)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    return pkg


def _cache_files(pkg: Path) -> set[str]:
    return {p.name for p in (pkg / "__pycache__").glob("*.nb?")}


def _fill_cache(pkg: Path) -> None:
    for module in ("vecmath", "shading", "whitted", "camera", "bvh"):
        for suffix in ("nbi", "1.nbc"):
            (pkg / "__pycache__" / f"{module}.f-3.py311.{suffix}").write_bytes(b"x")


def test_imports_are_read_statically() -> None:
    src = b"import numpy\nimport reference_tracer.pack\nfrom reference_tracer.vecmath import dot\n" \
          b"from . import camera\nfrom .offset import x\nfrom reference_tracer import bvh\n"
    assert jit_cache.package_imports(src) == {"pack", "vecmath", "camera", "offset", "bvh"}


def test_closure_hash_follows_transitive_imports(package: Path) -> None:
    before = jit_cache.closure_hashes()
    assert "api" not in before  # not jitted: never stamped
    (package / "vecmath.py").write_text("def dot(a, b):\n    return b\n")
    after = jit_cache.closure_hashes()
    changed = {m for m in before if before[m] != after[m]}
    assert changed == {"vecmath", "shading", "whitted"}


def test_only_stale_modules_lose_their_cache(package: Path) -> None:
    assert jit_cache.ensure_consistent_cache() == sorted(jit_cache.closure_hashes())  # no stamp yet: all stale
    _fill_cache(package)
    assert jit_cache.ensure_consistent_cache() == []
    assert len(_cache_files(package)) == 10
    (package / "shading.py").write_text("from reference_tracer.vecmath import dot\n# edited\n")
    assert jit_cache.ensure_consistent_cache() == ["shading", "whitted"]
    left = _cache_files(package)
    assert not any(n.startswith(("shading.", "whitted.")) for n in left)
    assert {n.split(".")[0] for n in left} == {"vecmath", "camera", "bvh"}
    (package / "api.py").write_text("# not a kernel module: editing it drops nothing\n")
    assert jit_cache.ensure_consistent_cache() == []


def test_user_cache_dir_is_covered(package: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "nc"))
    dirs = jit_cache.cache_dirs()
    assert dirs[0] == package / "__pycache__"
    assert dirs[1].parent == tmp_path / "nc" and dirs[1].name.startswith("reference_tracer_")
    jit_cache.ensure_consistent_cache()
    (dirs[1] / "bvh.build-1.py311.nbi").write_bytes(b"x")
    (package / "bvh.py").write_text("x = 2\n")
    assert jit_cache.ensure_consistent_cache() == ["bvh"]
    assert not (dirs[1] / "bvh.build-1.py311.nbi").exists()


def test_has_entries_looks_where_numba_reads_the_cache() -> None:
    """A kernel that has run in this process (loaded or compiled, so numba wrote or read its index) has
    entries; the check looks in the folder numba's own locator chose, whatever it is."""
    from numba import njit

    from reference_tracer import api
    from reference_tracer.whitted import render_rows

    api.compile_kernels("float64")
    assert jit_cache.has_entries(render_rows)
    assert str(jit_cache.cache_dir_of(render_rows)) == api.kernel_cache_dir()  # the notice names that folder
    assert not jit_cache.has_entries(njit(lambda x: x))  # not cached on disk
