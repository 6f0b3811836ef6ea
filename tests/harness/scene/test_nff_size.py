"""Size: a 1 M-triangle NFF (SPD tetra at size 10, 4^10 ``p 3``) loads, validates and hashes in under 10 s
(issue 26). The figures are printed; tools/nff_size_bench.py is the same measurement as a script."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import pytest

from harness.scene import load_scene

BENCH = Path(__file__).resolve().parents[3] / "tools" / "nff_size_bench.py"


def _bench():
    spec = importlib.util.spec_from_file_location("nff_size_bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def test_tetra_generator_is_the_recursive_tetrahedron():
    tris = _bench().tetra_triangles(3)
    assert tris.shape == (64, 3, 3)
    # every triangle has area, and the 4 faces of each small tetrahedron face outwards (normal · (centroid − centre))
    import numpy as np

    nrm = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    centre = tris.reshape(-1, 4, 3, 3).mean(axis=(1, 2)).repeat(4, axis=0)
    assert (np.einsum("ij,ij->i", nrm, tris.mean(axis=1) - centre) > 0).all()


@pytest.mark.slow
def test_million_triangle_nff_loads_validates_and_hashes_under_10_s(tmp_path: Path, capsys):
    path = tmp_path / "tetra-10.nff"
    assert _bench().write_tetra(path, 10) == 4**10
    # CPU time of this process: the load is single-threaded, and the test shares 2 cores with pytest-xdist's other
    # worker (and other users): wall time there measures their load, not ours
    w0, c0 = time.perf_counter(), time.process_time()
    scene = load_scene(path)
    w1, c1 = time.perf_counter(), time.process_time()
    h = scene.content_hash()
    w2, c2 = time.perf_counter(), time.process_time()
    with capsys.disabled():
        print(f"\n1 M-triangle NFF: load + validate {c1 - c0:.2f} s CPU ({w1 - w0:.2f} s wall), hash {c2 - c1:.2f} s "
              f"CPU ({w2 - w1:.2f} s wall)")
    assert len(scene.objects) == 4**10 and len(h) == 64
    # the bound; measured 5.2–5.5 s wall alone on the 2-core build machine (tools/nff_size_bench.py)
    assert c2 - c0 < 10.0
