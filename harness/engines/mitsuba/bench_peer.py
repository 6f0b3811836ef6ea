"""Mitsuba 3 as the throughput benchmarks' kernel peer (``EngineSpec.bench.kernel_peer``): the same rays as the
reference kernels through ``scene.ray_intersect_preliminary`` / ``scene.ray_test``, timed in the benchmark's peer
worker (``python -m harness.bench.worker --role peer``) beside the kernel under test (information, never gated).

:class:`MitsubaBenchPeer` is the interface the worker uses: ``MitsubaBenchPeer(threads)`` (raises when Mitsuba's
llvm variant does not work here), ``name``, ``version``, and ``prepare(kind, inputs)`` → a zero-argument callable
timing one query of the benchmark kind (``sphere``, ``plane``, ``polygon``, ``triangle``, ``any-hit``,
``closest-hit``: the catalogue's ``Benchmark.peer``) on the catalogue's inputs, or None for a kind it has no
counterpart of.

Mitsuba's variant is process-global and a wrong LLVM aborts the whole process ("LLVM ERROR: Cannot select"),
so :func:`probe` first runs this file as a *subprocess* (``python bench_peer.py --probe``): only when that
child traced a ray with the llvm variant does the benchmark process import Mitsuba itself. In-process timing
lets each benchmark round time Mitsuba next to the kernel under test (same machine load), see
``harness.bench.driver``.

Timing excludes JIT compilation: :meth:`MitsubaPeer.prepare` runs the query twice (compile + cache) before any
timed call, and every timed call ends with ``dr.eval`` of the outputs and ``dr.sync_thread()``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

#: The LLVM that works with drjit on this CPU (the system LLVM 14/15 aborts with "Cannot select").
LLVM_PATH = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
VARIANT_PREFERENCE = ("llvm_ad_rgb", "llvm_rgb", "llvm_ad_mono", "llvm_mono")


def llvm_env() -> dict[str, str]:
    """The environment additions Mitsuba's llvm variant needs here: ``DRJIT_LIBLLVM_PATH`` from
    :func:`harness.engines.mitsuba.variant.choose_variant` (probed in child processes, cached on disk), else the known
    working path. Empty when nothing needs setting."""
    try:
        from harness.engines.mitsuba.variant import LLVM_VARIANT, choose_variant

        choice = choose_variant()
        if choice.variant == LLVM_VARIANT and choice.llvm_path:
            return {"DRJIT_LIBLLVM_PATH": choice.llvm_path}
        if choice.variant == LLVM_VARIANT:
            return {}
    except Exception:  # noqa: BLE001 — the probe module is optional here; fall back to the known path
        pass
    if "DRJIT_LIBLLVM_PATH" in os.environ or not os.path.exists(LLVM_PATH):
        return {}
    return {"DRJIT_LIBLLVM_PATH": LLVM_PATH}


def _set_variant() -> str:
    import mitsuba as mi

    available = mi.variants()
    for v in VARIANT_PREFERENCE:
        if v in available:
            mi.set_variant(v)
            return v
    raise RuntimeError(f"no llvm variant among {available}")


def probe(timeout_s: float = 60.0) -> tuple[bool, str]:
    """Can this machine run Mitsuba's llvm variant? ``(ok, variant or reason)``, tested in a child process."""
    env = {**os.environ, **llvm_env()}
    try:
        proc = subprocess.run([sys.executable, __file__, "--probe"], capture_output=True, text=True,
                              timeout=timeout_s, env=env)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"mitsuba probe failed: {exc}"
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or [f"exit {proc.returncode}"]
        return False, f"mitsuba probe failed: {tail[0]}"
    return True, proc.stdout.strip().splitlines()[-1]


class MitsubaPeer:
    """Mitsuba scenes of spheres and a timed preliminary-intersection query over a fixed ray set."""

    def __init__(self, threads: int = 0) -> None:
        os.environ.update(llvm_env())
        import drjit as dr
        import mitsuba as mi

        self.variant = _set_variant()
        if threads > 0:
            dr.set_thread_count(threads)
        self.version = mi.__version__
        self.dr = dr
        self.mi = mi

    def scene(self, centers: np.ndarray, radii: np.ndarray) -> Any:
        shapes = {f"s{i}": {"type": "sphere", "center": [float(x) for x in c], "radius": float(r)}
                  for i, (c, r) in enumerate(zip(centers, radii, strict=True))}
        return self.mi.load_dict({"type": "scene", **shapes})

    def prepare(self, centers: np.ndarray, radii: np.ndarray, o: np.ndarray,
                d: np.ndarray) -> Callable[[], None]:
        """A zero-argument callable: one timed query of the ``(3, N)`` float32 rays ``o, d`` against the
        spheres.
        Compiled and warmed before it is returned."""
        return self.prepare_scene(self.scene(centers, radii), o, d)

    def mesh_scene(self, vertices: np.ndarray, faces: np.ndarray) -> Any:
        """A scene of one triangle mesh (``vertices`` (V, 3), ``faces`` (F, 3) vertex indices)."""
        mi = self.mi
        mesh = mi.Mesh("bench-mesh", len(vertices), len(faces), has_vertex_normals=False,
                       has_vertex_texcoords=False)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(np.asarray(vertices, np.float32).ravel())
        params["faces"] = mi.UInt32(np.asarray(faces, np.uint32).ravel())
        params.update()
        return mi.load_dict({"type": "scene", "mesh": mesh})

    def prepare_scene(self, scene: Any, o: np.ndarray, d: np.ndarray,
                      tmax: np.ndarray | None = None, closest: bool = False) -> Callable[[], None]:
        """Like :meth:`prepare` for any Mitsuba ``scene``; with ``tmax`` the query is the any-hit
        ``scene.ray_test`` (shadow rays) unless ``closest`` (then ``ray_intersect_preliminary`` up to
        ``tmax``), otherwise ``ray_intersect_preliminary``."""
        mi, dr = self.mi, self.dr
        ray = mi.Ray3f(mi.Point3f(o[0], o[1], o[2]), mi.Vector3f(d[0], d[1], d[2]))
        if tmax is not None:
            ray.maxt = mi.Float(np.asarray(tmax, np.float32))
        dr.eval(ray)
        dr.sync_thread()

        if tmax is not None and not closest:
            def query() -> None:
                dr.eval(scene.ray_test(ray))
                dr.sync_thread()
        else:
            def query() -> None:
                pi = scene.ray_intersect_preliminary(ray)
                dr.eval(pi.t, pi.shape)
                dr.sync_thread()

        query()
        query()
        return query


class MitsubaBenchPeer:
    """The kernel peer of the throughput benchmarks (module doc)."""

    name = "mitsuba"

    def __init__(self, threads: int = 0) -> None:
        ok, info = probe()
        if not ok:
            raise RuntimeError(info)
        self.peer = MitsubaPeer(threads=threads)
        self.version = f"mitsuba {self.peer.version} {self.peer.variant}"

    def prepare(self, kind: str, inputs: dict[str, Any]) -> Callable[[], None] | None:
        """One timed query of benchmark ``kind`` on ``inputs`` (rays ``origins``/``dirs`` (N, 3); spheres
        ``centers``/``radii``; polygon or triangle ``vertices``; a mesh's ``vertices``/``triangles``; shadow rays'
        ``tmax``), or None."""
        o = np.ascontiguousarray(np.asarray(inputs["origins"], np.float32).T)
        d = np.ascontiguousarray(np.asarray(inputs["dirs"], np.float32).T)
        p = self.peer
        if kind == "sphere":
            return p.prepare(np.zeros((1, 3)), np.ones(1), o, d)
        if kind == "plane":
            quad = np.array([[-1e5, 0.0, -1e5], [1e5, 0.0, -1e5], [1e5, 0.0, 1e5], [-1e5, 0.0, 1e5]])
            return p.prepare_scene(p.mesh_scene(quad, np.array([[0, 2, 1], [0, 3, 2]])), o, d)
        if kind == "polygon":
            verts = np.asarray(inputs["vertices"], np.float32)
            return p.prepare_scene(p.mesh_scene(verts, ear_clip(verts[:, :2])), o, d)
        if kind == "triangle":
            return p.prepare_scene(p.mesh_scene(inputs["vertices"], np.array([[0, 1, 2]])), o, d)
        if kind == "any-hit":
            return p.prepare_scene(p.scene(inputs["centers"], inputs["radii"]), o, d, tmax=inputs["tmax"])
        if kind == "closest-hit":
            return p.prepare(inputs["centers"], inputs["radii"], o, d)
        if kind in ("mesh-closest", "mesh-any-hit"):
            return p.prepare_scene(p.mesh_scene(inputs["vertices"], inputs["triangles"]), o, d,
                                   tmax=inputs.get("tmax"), closest=kind == "mesh-closest")
        return None


def ear_clip(verts2d: np.ndarray) -> np.ndarray:
    """Triangulate a simple polygon (counter-clockwise 2-D vertices) by ear clipping; (m − 2, 3) indices."""
    idx = list(range(len(verts2d)))
    tris: list[tuple[int, int, int]] = []

    def cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    while len(idx) > 3:
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = verts2d[i0], verts2d[i1], verts2d[i2]
            if cross(a, b, c) <= 0:
                continue
            if any(cross(a, b, verts2d[j]) > 0 and cross(b, c, verts2d[j]) > 0 and cross(c, a, verts2d[j]) > 0
                   for j in idx if j not in (i0, i1, i2)):
                continue
            tris.append((i0, i1, i2))
            idx.pop(k)
            break
        else:
            raise ValueError("ear clipping found no ear: not a simple counter-clockwise polygon")
    tris.append((idx[0], idx[1], idx[2]))
    return np.array(tris, np.uint32)


def _probe_main() -> int:
    import mitsuba as mi

    variant = _set_variant()
    peer = MitsubaPeer()
    o = np.zeros((3, 64), np.float32)
    o[2] = 5.0
    d = np.zeros((3, 64), np.float32)
    d[2] = -1.0
    peer.prepare(np.zeros((1, 3)), np.ones(1), o, d)()
    print(f"mitsuba {mi.__version__} {variant}")
    return 0


if __name__ == "__main__":
    if sys.argv[1:] == ["--probe"]:
        sys.exit(_probe_main())
    print("usage: bench_peer.py --probe", file=sys.stderr)
    sys.exit(2)
