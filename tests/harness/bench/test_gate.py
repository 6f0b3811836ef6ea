"""The throughput gate (harness/bench/: gate.py, stats.py, ref.py, history.py, oracle.py).

Unit tests of the verdict logic on planted measurements, of the baseline materialisation on a scratch git
repository, of the history file and of the oracle on planted wrong outputs; then end to end, bugs planted in
patched copies of ``reference_tracer`` (timed as the head with ``rtbench bench --head-tree``, against the
committed baseline commit) that the gate must catch:

    wrong hits, fast        the robust float32 sphere kernel returns the far root     → wrong-output    (CI)
    a 1.3× slowdown         the closest-hit kernel also re-traces 30 % of the rays    → regressed       (CI)
    lost parallelism        its ``prange`` became ``range``                           → regressed @all  (CI)
    twice the rays          every shadow ray of a frame is traced twice               → rays-changed    (CI)

The last one compiles the float64 render kernel of the patched tree (~10 s cold since issue 17; it was ~90 s and
ran only on request then).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from harness.bench import catalogue, oracle
from harness.bench import gate as bench
from harness.bench import history as bench_history
from harness.bench import meshes as bench_meshes
from harness.bench import ref as bench_ref
from harness.bench import stats as bench_stats

ROOT = Path(__file__).resolve().parents[3]


# ---------------------------------------------------------------------------------------------------------
# Verdicts on planted measurements


def _times(t: float, n: int = 9, jitter: float = 0.02, seed: int = 0) -> list[float]:
    rng = np.random.default_rng(seed)
    return list(t * (1 + jitter * rng.standard_normal(n)))


def test_same_times_pass() -> None:
    v = bench_stats.ab_verdict(_times(1.0, seed=1), _times(1.0, seed=2))
    assert v.status == "ok" and abs(v.ratio - 1) < 0.05


def test_a_1_3x_slowdown_regresses_and_a_speed_up_stops_the_gate_too() -> None:
    assert bench_stats.ab_verdict(_times(1.3, seed=1), _times(1.0, seed=2)).status == "regressed"
    v = bench_stats.ab_verdict(_times(1.0, seed=1), _times(1.4, seed=2))
    assert v.status == "improved" and v.ci_high < 1


def test_a_slowdown_inside_machine_drift_is_found_by_the_paired_test() -> None:
    """The machine's speed drifts ±50 % between rounds (both sides alike): an unpaired test loses a 1.3× slowdown
    in that spread, the paired one does not."""
    drift = np.array([1.0, 1.5, 1.1, 1.45, 0.9, 1.3, 1.0, 1.4, 0.95, 1.2, 1.05])
    base = list(1e-3 * drift)
    head = list(1.3e-3 * drift * (1 + 0.02 * np.random.default_rng(1).standard_normal(drift.size)))
    v = bench_stats.ab_verdict(head, base)
    assert v.status == "regressed" and v.p < 0.01
    from scipy.stats import mannwhitneyu

    assert mannwhitneyu(head, base).pvalue > 0.01  # what the unpaired test would have said


def test_below_the_minimum_effect_is_not_a_regression_even_if_significant() -> None:
    v = bench_stats.ab_verdict(_times(1.10, jitter=0.001, seed=1), _times(1.0, jitter=0.001, seed=2))
    assert v.p < bench_stats.ALPHA and v.status == "ok"


def test_a_large_but_noisy_difference_is_not_significant() -> None:
    head = [1.0, 2.5, 0.8, 2.6, 0.9, 2.4, 1.1, 2.2, 0.7]
    base = [1.0, 1.0, 1.1, 0.9, 2.0, 1.0, 2.1, 1.0, 2.2]
    v = bench_stats.ab_verdict(head, base)
    assert v.p > bench_stats.ALPHA and v.status == "ok"


def _bench(name: str = "sphere[robust-float32]", head: float = 1e-3, base: float | None = 1e-3,
           **extra: Any) -> dict[str, Any]:
    info: dict[str, Any] = {"benchmark": name, "thread_config": "1", "threads": 1, "clock": "cpu",
                            "kernel": "sphere", "dtype": "float32", "rays": 1000, "bytes_per_ray": 28,
                            "input_hash": "abc", "base_input_hash": "abc", "head_s": _times(head, seed=3),
                            "base_s": _times(base, seed=4) if base else [], "check": {"ok": True, "head": {}},
                            "bound": {"bytes_per_s": 28e9, "llc_bytes": 1 << 20}}
    info.update(extra)
    return {"name": name, "extra_info": info}


def test_rows_statuses() -> None:
    (ok,) = bench.rows({"benchmarks": [_bench()]})
    assert ok.status == "ok" and not ok.failed and ok.x_base is not None
    (slow,) = bench.rows({"benchmarks": [_bench(head=1.5e-3)]})
    assert slow.status == "regressed" and slow.failed and "time ×1.4" in slow.reason
    (fast,) = bench.rows({"benchmarks": [_bench(head=0.5e-3)]})
    assert fast.status == "improved" and fast.failed and "move the ref" in fast.reason
    wrong = {"ok": False, "head": {"checked": 10, "hit_mismatch": 3, "first_bad": {"ray": 7, "kernel": {"t": 1.0},
                                                                                  "oracle": {"t": 2.0}}}}
    (bad,) = bench.rows({"benchmarks": [_bench(check=wrong)]})
    assert bad.status == "wrong-output" and "hit mismatch 3" in bad.reason and "ray 7" in bad.reason
    (new,) = bench.rows({"benchmarks": [_bench(base=None, base_reason="kernel 'mesh' is not in this tree")]})
    assert new.status == "new" and not new.failed
    (differ,) = bench.rows({"benchmarks": [_bench(base_input_hash="xyz")]})
    assert differ.status == "inputs-differ" and differ.failed


def test_an_alarm_fails_only_when_a_majority_of_measurements_confirms_it() -> None:
    assert bench_stats.majority(["regressed"]) == "regressed"
    assert bench_stats.majority(["regressed", "ok", "ok"]) == "ok"
    assert bench_stats.majority(["improved", "improved"]) == "improved"
    assert bench_stats.majority(["regressed", "improved", "ok"]) == "ok"
    slow, same = _times(1.5e-3, seed=5), _times(1e-3, seed=6)
    burst = _bench(head=1.5e-3, attempts=[{"head_s": slow, "base_s": same}, {"head_s": same, "base_s": same},
                                          {"head_s": same, "base_s": _times(1e-3, seed=7)}])
    (row,) = bench.rows({"benchmarks": [burst]})
    assert row.status == "ok" and "not confirmed" in row.reason
    real = _bench(head=1.5e-3, attempts=[{"head_s": slow, "base_s": same}, {"head_s": slow, "base_s": same}])
    (row,) = bench.rows({"benchmarks": [real]})
    assert row.status == "regressed" and "confirmed by 2 of 2" in row.reason


def test_frame_rays_changed_fails_even_at_the_same_speed() -> None:
    check = {"ok": False, "head_rays": {"primary": 10, "shadow": 40}, "base_rays": {"primary": 10, "shadow": 20},
             "rays_equal": False, "psnr_db_vs_base": float("inf"), "head_finite": True}
    (row,) = bench.rows({"benchmarks": [_bench("frame", kernel="frame", check=check, bytes_per_ray=None,
                                               bound=None)]})
    assert row.status == "rays-changed" and row.failed and "shadow" in row.reason


def test_above_the_dram_bound_is_reported_as_a_measurement_error() -> None:
    (row,) = bench.rows({"benchmarks": [_bench(bound={"bytes_per_s": 1e6, "llc_bytes": 1 << 30})]})
    assert row.x_bound and row.x_bound["median"] > 1 and row.bound_note.startswith("measurement error")
    assert not row.failed  # information, not the gate


def test_missing_rows_fail() -> None:
    table = bench.rows({"benchmarks": [_bench()]})
    missing = bench.missing_rows(table, ["sphere[robust-float32]@1", "plane@1"])
    assert [m.name for m in missing] == ["plane@1"] and bench.gate_failed(missing)


# ---------------------------------------------------------------------------------------------------------
# The oracle catches wrong outputs


def test_oracle_catches_far_root_and_wrong_object() -> None:
    inputs = catalogue.make_inputs("sphere[robust-float32]", "quick")
    idx = oracle.sample_index(inputs["origins"].shape[0])
    want = oracle.expected("sphere", inputs, idx)
    good = {"t": want["t"].astype(np.float32)}
    assert oracle.check("sphere", inputs, idx, good, "float32")["ok"]
    near, far, _ = oracle.sphere_hits(inputs["origins"][idx], inputs["dirs"][idx], np.zeros((1, 3)), np.ones(1))
    wrong = {"t": far[:, 0].astype(np.float32)}  # the right hit rate, the wrong root
    report = oracle.check("sphere", inputs, idx, wrong, "float32")
    assert not report["ok"] and report["t_over_bound"] > 1000 and report["hit_mismatch"] == 0
    ci = catalogue.make_inputs("closest-hit[100]", "quick")
    idx = oracle.sample_index(ci["origins"].shape[0])
    w = oracle.expected("closest-hit", ci, idx)
    got = {"t": w["t"].astype(np.float32), "obj": np.where(w["obj"] >= 0, (w["obj"] + 1) % 100, -1)}
    report = oracle.check("closest-hit", ci, idx, got, "float32")
    assert not report["ok"] and report["obj_mismatch"] > 100


def test_mesh_oracle_passes_the_kernel_and_catches_a_mesh_with_holes() -> None:
    """The brute-force float64 mesh oracle accepts the reference's mesh closest hit (no ray through a shared
    edge or vertex lost) and fails a kernel that lost 5 % of the triangles (rays through the holes)."""
    from reference_tracer import bench_entry

    bm = bench_meshes
    v, f = bm.icosphere(3)
    o, d = bm.incoherent_rays(v, 3000, np.float32)
    inputs = {"origins": o, "dirs": d, "vertices": v, "triangles": f}
    idx = oracle.mesh_sample(len(o), len(f))
    good = bench_entry.prepare("mesh-closest", inputs)()
    report = oracle.check("mesh-closest", inputs, idx, {k: x[idx] for k, x in good.items()}, "float32")
    assert report["ok"] and report["lost"] == 0 and report["edge_lost"] == 0, report
    holes = bench_entry.prepare("mesh-closest", {**inputs, "triangles": f[np.arange(len(f)) % 20 != 0]})()
    report = oracle.check("mesh-closest", inputs, idx, {k: x[idx] for k, x in holes.items()}, "float32")
    assert not report["ok"] and report["lost"] > 10 and report["hit_mismatch"] > 0


# ---------------------------------------------------------------------------------------------------------
# The baseline commit and the history


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True).stdout


def test_materialise_is_stable_and_reused(tmp_path: Path) -> None:
    repo = tmp_path / "repo"
    (repo / "reference_tracer").mkdir(parents=True)
    (repo / "reference_tracer" / "__init__.py").write_text("X = 1\n")
    _git(repo, "init", "-q")
    _git(repo, "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qam", "one", "--allow-empty")
    _git(repo, "add", ".")
    _git(repo, "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "kernels")
    cache = tmp_path / "cache"
    base = bench_ref.materialise("HEAD", repo=repo, root=cache)
    f = base.path / "reference_tracer" / "__init__.py"
    assert f.read_text() == "X = 1\n" and f.stat().st_mtime == bench_ref.FIXED_MTIME
    assert base.path.name == base.tree_id and base.subject == "kernels"
    again = bench_ref.materialise(base.commit, repo=repo, root=cache)
    assert again.path == base.path
    with pytest.raises(bench_ref.BaselineRefError, match="not in this clone's history"):
        bench_ref.materialise("0123456789abcdef0123456789abcdef01234567", repo=repo, root=cache)
    with pytest.raises(bench_ref.BaselineRefError, match="not a git checkout"):
        bench_ref.materialise("HEAD", repo=tmp_path / "cache", root=cache)


def test_same_sources_ignores_caches_and_sees_any_byte(tmp_path: Path) -> None:
    """A base whose reference_tracer is byte-identical to the head's runs from the head's tree (one compile);
    numba's and Python's cache files do not count, any other byte does."""
    a, b = tmp_path / "a", tmp_path / "b"
    for t in (a, b):
        (t / "reference_tracer" / "__pycache__").mkdir(parents=True)
        (t / "reference_tracer" / "kernels.py").write_text("X = 1\n")
    (a / "reference_tracer" / "__pycache__" / "kernels.f-1.py311.nbi").write_bytes(b"cache")
    (b / "reference_tracer" / "kernels.cpython-311.pyc").write_bytes(b"cache")
    assert bench_ref.same_sources(a, b)
    (b / "reference_tracer" / "kernels.py").write_text("X = 2\n")
    assert not bench_ref.same_sources(a, b)
    (b / "reference_tracer" / "kernels.py").write_text("X = 1\n")
    (b / "reference_tracer" / "extra.py").write_text("")
    assert not bench_ref.same_sources(a, b)


def test_committed_baseline_names_a_commit_of_this_history() -> None:
    ref = bench_ref.read_baseline_ref()
    commit, _ = bench_ref.resolve(ref)
    assert _git(ROOT, "cat-file", "-e", f"{commit}:reference_tracer/bench_entry.py") == ""


def test_bad_baseline_file_names_the_field(tmp_path: Path) -> None:
    f = tmp_path / "baseline.toml"
    f.write_text("ref = 3\n")
    with pytest.raises(bench_ref.BaselineRefError, match=r"baseline.toml: ref: expected a commit"):
        bench_ref.read_baseline_ref(f)


def test_outside_a_checkout_a_base_needs_git_and_no_base_runs_none(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """An installed rtbench (its root is site-packages: no ``.git``) cannot read a baseline commit — the error
    says what can (a clone; ``--no-base``) — and its history record asks git nothing."""
    assert bench_ref.is_checkout(ROOT) and not bench_ref.is_checkout(tmp_path)
    with pytest.raises(bench_ref.BaselineRefError, match=r"not a git checkout of rtbench.*needs a git clone.*"
                                                         r"--no-base .*needs no git"):
        bench_ref.resolve("HEAD", repo=tmp_path)

    def no_git(*args: str, **kwargs: Any) -> None:
        raise AssertionError(f"git {' '.join(args)} was run outside a checkout")

    monkeypatch.setattr(bench_ref, "_git", no_git)
    from harness.version import commit

    # not a checkout (an installed rtbench): the commit its wheel was built from, found without bench_ref's git
    assert bench_ref.head_commit(tmp_path) == (commit(), False)
    monkeypatch.setattr(bench_ref, "is_checkout", lambda repo=ROOT: False)
    assert bench_history.make_record({"rows": []})["commit"] == commit()
    assert bench_history.trend([{"schema": bench_history.SCHEMA, "commit": None, "rtbench_version": "0.1.0",
                                 "config": "quick", "cpu": "X", "cores": 2, "figures": {"plane@1": {"mrays": 1.0}}}],
                               "quick") == {"plane@1": {"X ×2": [("v0.1.0", 1.0)]}}


def test_cli_outside_a_checkout_and_without_pytest_benchmark_are_usage_errors(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """``rtbench bench`` (its default base) and ``--compare-ref`` outside a git checkout of rtbench exit 2 before
    anything runs, naming --no-base; so does a Python without pytest-benchmark, naming the install command."""
    from harness import cli
    from harness.commands import bench as command

    out = tmp_path / "out"
    common = ["--output", str(out), "--history", str(tmp_path / "h.jsonl")]
    monkeypatch.setattr(bench_ref, "is_checkout", lambda repo=ROOT: False)
    for extra in ([], ["--compare-ref", "HEAD"]):
        assert cli.main(["bench", "--quick", *extra, *common]) == 2
        err = capsys.readouterr().err
        assert "not a git checkout of rtbench" in err and "--no-base" in err and "Traceback" not in err, err
    monkeypatch.setattr(command, "missing_pytest", lambda: ["pytest-benchmark"])
    assert cli.main(["bench", "--quick", "--no-base", *common]) == 2
    err = capsys.readouterr().err
    assert "pytest-benchmark is not installed" in err and "pip install pytest-benchmark" in err, err
    assert not out.exists() and not (tmp_path / "h.jsonl").exists()


def test_history_appends_reads_and_groups_by_cpu(tmp_path: Path) -> None:
    path = tmp_path / "h.jsonl"
    for commit, cpu, mr in (("aaaa", "X", 10.0), ("bbbb", "X", 9.0), ("aaaa", "Y", 20.0)):
        rec = {"schema": bench_history.SCHEMA, "commit": commit, "dirty": False, "cpu": cpu, "cores": 2,
               "config": "quick", "figures": {"plane@1": {"mrays": mr}}}
        bench_history.append(path, rec)
    with open(path, "a") as f:
        f.write('{"torn": ')
    recs = bench_history.read(path)
    assert len(recs) == 3
    tr = bench_history.trend(recs, "quick")["plane@1"]
    assert tr == {"X ×2": [("aaaa", 10.0), ("bbbb", 9.0)], "Y ×2": [("aaaa", 20.0)]}


# ---------------------------------------------------------------------------------------------------------
# End to end: planted bugs in copies of reference_tracer


BATCH = "reference_tracer/batch.py"
WHITTED = "reference_tracer/whitted.py"

FAR_ROOT = [(BATCH, "        num = cc if use_a else q\n        den = q if use_a else a\n",
             "        num = q if use_a else cc\n        den = a if use_a else q\n")]
# The slowdown and the serial kernel are planted in the closest-hit kernel (64 k rays against 100 spheres, BVH):
# compute-bound and long enough per call (~7 ms on one core) to scale on every core, unlike the 1-sphere kernel,
# whose quick-configuration call (~0.7 ms of cache-resident rays) gains nothing from a second thread here.
_CLOSEST_CALL = ("    _closest_kernel(ps, origins.reshape(-1), dirs.reshape(-1), _interval(tmin, n, dt), "
                 "_interval(tmax, n, dt),\n                    quadratic == \"textbook\", out_t, out_obj, out_tri)\n")
SLOWER_1_3 = [(BATCH, _CLOSEST_CALL, _CLOSEST_CALL + """    k = (3 * n) // 10
    _closest_kernel(ps, origins[:k].reshape(-1), dirs[:k].reshape(-1), _interval(tmin, k, dt),
                    _interval(tmax, k, dt), quadratic == "textbook", np.empty(k, dt), np.empty(k, np.int32),
                    np.empty(k, np.int32))
""")]
_CLOSEST_LOOP = ("textbook: bool, out_t: np.ndarray, out_obj: np.ndarray, out_tri: np.ndarray) -> None:\n"
                 "    n_chunks = (out_t.shape[0] + CHUNK - 1) // CHUNK\n    for ch in {}(n_chunks):\n")
SERIAL = [(BATCH, _CLOSEST_LOOP.format("prange"), _CLOSEST_LOOP.format("range"))]
TWICE_THE_SHADOW_RAYS = [
    (WHITTED, "        counts[RAY_SHADOW] += 1\n", "        counts[RAY_SHADOW] += 2\n"),
    (WHITTED, "            s = transmittance(ps, so, sd, tmin, tmax, self_obj, inward, textbook)\n",
     "            s = transmittance(ps, so, sd, tmin, tmax, self_obj, inward, textbook) * lit(0.5, dist) + "
     "transmittance(ps, so, sd, tmin, tmax, self_obj, inward, textbook) * lit(0.5, dist)\n")]


def mutant_tree(patches: list[tuple[str, str, str]]) -> Path:
    """A patched copy of this checkout's ``reference_tracer`` in a stable directory named by its content (so a
    later run reuses its numba cache); every patch must apply exactly once."""
    sources = {p.relative_to(ROOT).as_posix(): p.read_text() for p in (ROOT / "reference_tracer").glob("*.py")}
    for path, old, new in patches:
        assert sources[path].count(old) == 1, f"patch does not apply to {path}: {old!r}"
        sources[path] = sources[path].replace(old, new)
    digest = hashlib.sha256(json.dumps(sorted(sources.items())).encode()).hexdigest()[:16]
    tree = bench_ref.cache_root() / "mutants" / digest
    if not (tree / ".complete").is_file():
        tmp = tree.with_name(tree.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        (tmp / "reference_tracer").mkdir(parents=True)
        for rel, text in sources.items():
            (tmp / rel).write_text(text)
        (tmp / ".complete").write_text("\n")
        shutil.rmtree(tree, ignore_errors=True)
        tmp.rename(tree)
    return tree


def _gate(tmp_path: Path, tree: Path, select: str, threads: str = "1,all") -> tuple[int, dict[str, Any], str]:
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "bench", "--quick", "--head-tree", str(tree),
                           "-k", select, "--threads", threads, "--json", str(out), "--output", str(tmp_path / "r"),
                           "--history", str(tmp_path / "history.jsonl")],
                          cwd=ROOT, capture_output=True, text=True, timeout=900)
    data = json.loads(out.read_text()) if out.is_file() else {}
    return proc.returncode, {r["name"]: r for r in (data.get("rtbench") or {}).get("rows", [])}, \
        proc.stdout + proc.stderr


SPHERE_F32 = "sphere and robust and float32"
CLOSEST_100 = "closest and 100 and not 1000"

#: the CI proofs' planted trees and the benchmark each one times
PROOF_TREES = {"far-root": (FAR_ROOT, "sphere[robust-float32]"), "slower": (SLOWER_1_3, "closest-hit[100]"),
               "serial": (SERIAL, "closest-hit[100]")}
_WARM = """import sys
sys.path.insert(0, sys.argv[1])
from harness.bench import catalogue
from reference_tracer import bench_entry
name = sys.argv[2]
bench_entry.prepare(catalogue.BY_NAME[name].kernel, catalogue.make_inputs(name, "quick"))()
"""


@pytest.fixture(scope="module")
def proof_trees() -> dict[str, Path]:
    """The planted trees of the CI proofs, each one's timed kernel compiled before any proof is timed: side by
    side, one process per tree, into the numba cache ``rtbench bench`` gives that tree (``NUMBA_CACHE_DIR`` =
    ``<rtbench cache>/numba/<tree>``, harness/bench/driver.py ``tree_env``). On an empty cache that is one
    compile per core instead of one after the other inside the timed runs."""
    trees = {k: mutant_tree(patches) for k, (patches, _) in PROOF_TREES.items()}
    procs = [subprocess.Popen([sys.executable, "-c", _WARM, str(trees[k]), name],
                              env={**os.environ, "NUMBA_CACHE_DIR": str(bench_ref.numba_cache_root() / trees[k].name)},
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for k, (_, name) in PROOF_TREES.items()]
    for proc in procs:
        _, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err[-2000:]
    return trees


@pytest.mark.timing
@pytest.mark.slow
def test_gate_catches_a_fast_kernel_with_wrong_hits(tmp_path: Path, proof_trees: dict[str, Path]) -> None:
    rc, rows, log = _gate(tmp_path, proof_trees["far-root"], SPHERE_F32, threads="1")
    assert rc == 1, log
    row = rows["sphere[robust-float32]@1"]
    assert row["status"] == "wrong-output", (row, log)
    assert row["check"]["head"]["t_over_bound"] > 0 and row["check"]["head"]["hit_mismatch"] == 0


@pytest.mark.timing
@pytest.mark.slow
def test_gate_catches_a_1_3x_slowdown(tmp_path: Path, proof_trees: dict[str, Path]) -> None:
    rc, rows, log = _gate(tmp_path, proof_trees["slower"], CLOSEST_100)
    assert rc == 1, log
    for cfg in ("1", "all") if os.cpu_count() and os.cpu_count() > 1 else ("1",):
        row = rows[f"closest-hit[100]@{cfg}"]
        assert row["status"] == "regressed", (row, log)
        assert 1.15 < row["verdict"]["ratio"] < 1.6, row["verdict"]


@pytest.mark.timing
@pytest.mark.slow
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: a serial kernel is as fast as a parallel one")
def test_gate_catches_a_kernel_that_lost_its_parallelism(tmp_path: Path, proof_trees: dict[str, Path]) -> None:
    rc, rows, log = _gate(tmp_path, proof_trees["serial"], CLOSEST_100)
    assert rc == 1, log
    assert rows["closest-hit[100]@all"]["status"] == "regressed", (rows, log)
    assert rows["closest-hit[100]@1"]["status"] == "ok", (rows, log)  # one thread cannot see it


@pytest.mark.timing
@pytest.mark.slow
def test_gate_catches_a_frame_that_traces_twice_the_rays(tmp_path: Path) -> None:
    rc, rows, log = _gate(tmp_path, mutant_tree(TWICE_THE_SHADOW_RAYS), "frame", threads="1")
    assert rc == 1, log
    row = rows["frame@1"]
    assert row["status"] == "rays-changed", (row, log)
    assert row["frame_rays"]["head"]["shadow"] == 2 * row["frame_rays"]["base"]["shadow"]


def test_unknown_ref_is_a_usage_error_before_anything_runs(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "bench", "--quick", "--compare-ref",
                           "no-such-ref-anywhere", "--output", str(tmp_path)], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "baseline commit 'no-such-ref-anywhere' is not in this clone's history" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "bench.json").exists()
