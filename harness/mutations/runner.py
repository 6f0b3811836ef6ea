"""Run the clean tree and the mutants through the real ``rtbench compare`` and score them (``selftest.json``).

Every cell runs as a separate ``python -m harness.cli compare SCENE --renderers R --force --repeat 1
--size-scale F --no-report`` process whose ``PYTHONPATH`` starts with a tree of :mod:`harness.mutations.tree`
(the clean copy for the control runs): the CLI, its spawned workers and the Mitsuba subprocess all import that
tree, which each run checks (``import harness`` in the child environment must resolve inside the tree). The
cell's status is read from the run's ``results.json``, so the mutant is judged by exactly the verdict a user
gets — per-term diagnosis, declared deviations and all.

Order: the clean tree first, one run per (engine, size scale) over the scenes the selected mutants use; a
clean cell must have one of its mutant's ``clean_statuses`` (``pass``), else that mutant is not run and the
selftest fails. Then each mutant, one run each. A mutant is *caught* when its cell is ``fail``.

``selftest.json`` (schema ``rtbench.selftest`` v1)::

    {"schema": "rtbench.selftest", "schema_version": 1, "date", "quick", "source", "wall_s",
     "clean": [{"scene", "engine", "size_scale", "status", "reason", "psnr", "ok", "output"}],
     "clean_ok": bool,
     "mutants": [{<Mutant.to_dict()>, "status", "reason", "psnr", "caught", "escaped_by_known_hole",
                  "matched_deviations", "tree", "reproduce", "output", "wall_s"}],
     "score": {"caught", "planted", "fraction"}, "ok": bool}
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from harness.mutations.catalogue import EXPECTED, Mutant
from harness.mutations.tree import child_env, mutant_tree, prune_trees, pythonpath_parts, source_root

SCHEMA = "rtbench.selftest"
SCHEMA_VERSION = 1
#: Per-render timeout of the cells (seconds; the scenes are rendered at 1/4 size).
DEFAULT_TIMEOUT_S = 300.0
#: The whole compare run of one cell may take this long before it is stopped.
RUN_TIMEOUT_S = 900.0


@dataclass
class CellOutcome:
    """What one compare run said about one cell."""

    scene: str
    engine: str
    size_scale: float
    status: str
    reason: str
    psnr: float | None
    matched_deviations: list[str]
    output: str
    wall_s: float


def scene_file(scene: str, root: Path | None = None) -> Path:
    """The canonical scene ``<scene>.toml`` (:func:`harness.locations.canonical_scenes_dir`: a checkout's
    scenes/ or the installed package's; ``root``: that tree's scenes/); FileNotFoundError naming it when
    missing."""
    from harness.locations import canonical_scenes_dir

    folder = Path(root) / "scenes" if root is not None else canonical_scenes_dir()
    path = folder / f"{scene}.toml"
    if not path.is_file():
        raise FileNotFoundError(f"scene {scene!r}: expected the canonical scene file {path}")
    return path


def check_tree_is_imported(tree: Path, root: Path | None = None) -> None:
    """Raise RuntimeError unless a child process with :func:`child_env` imports ``harness`` from ``tree``."""
    proc = subprocess.run([sys.executable, "-c", "import harness, sys; sys.stdout.write(harness.__file__)"],
                          env=child_env(tree, root), cwd=str(tree), capture_output=True, text=True,
                          timeout=60)
    where = Path(proc.stdout.strip() or "?").resolve()
    if proc.returncode != 0 or Path(tree).resolve() not in where.parents:
        raise RuntimeError(f"a child process with PYTHONPATH={tree} imports harness from {where}, not from the "
                           f"mutant tree ({proc.stderr.strip()[-300:]})")


def run_compare(tree: Path, scenes: list[str], engine: str, size_scale: float, outdir: Path,
                timeout_s: float = DEFAULT_TIMEOUT_S, root: Path | None = None) -> dict[str, CellOutcome]:
    """One ``rtbench compare`` run of ``scenes`` × ``engine`` importing ``tree``; scene → outcome.

    The child runs in ``outdir`` (see below), so every path it is handed is absolute: a relative ``outdir``
    would make it write beneath itself, where this process never looks.
    """
    outdir = Path(outdir).resolve()
    shutil.rmtree(outdir, ignore_errors=True)
    outdir.mkdir(parents=True)
    cmd = [sys.executable, "-m", "harness.cli", "compare", *(str(scene_file(s, root)) for s in scenes),
           "--renderers", engine, "--output", str(outdir), "--force", "--repeat", "1", "--jobs", "1",
           "--size-scale", repr(float(size_scale)), "--timeout", repr(float(timeout_s)), "--no-report"]
    t0 = time.perf_counter()
    try:
        # cwd = the run's own directory: ``python -m`` puts the cwd first on sys.path, so it must hold no harness/
        proc = subprocess.run(cmd, env=child_env(tree, root), cwd=str(outdir), capture_output=True, text=True,
                              timeout=RUN_TIMEOUT_S)
        log, rc = proc.stdout + proc.stderr, proc.returncode
    except subprocess.TimeoutExpired as exc:
        log, rc = f"rtbench compare did not finish within {RUN_TIMEOUT_S:g} s: {exc}", None
    wall = time.perf_counter() - t0
    (outdir / "compare.log").write_text(log)
    records: dict[str, dict[str, Any]] = {}
    try:
        doc = json.loads((outdir / "results.json").read_text())
        records = {r["scene"]: r for r in doc.get("records", []) if r.get("renderer") == engine}
    except (OSError, ValueError):
        pass
    shutil.rmtree(outdir / ".cache", ignore_errors=True)  # the images are hard links: they stay
    out: dict[str, CellOutcome] = {}
    for s in scenes:
        rec = records.get(s)
        if rec is None:
            tail = " | ".join(log.strip().splitlines()[-3:])
            out[s] = CellOutcome(s, engine, size_scale, "error", f"no record (compare exit {rc}): {tail}", None, [],
                                 str(outdir), wall)
            continue
        psnr = (rec.get("metrics") or {}).get("psnr")
        out[s] = CellOutcome(s, engine, size_scale, str(rec["status"]), str(rec.get("reason") or ""),
                             psnr if isinstance(psnr, int | float) else None,
                             list(rec.get("matched_deviations") or []), str(outdir), wall)
    return out


def reproduce_command(tree: Path, m: Mutant, root: Path | None = None) -> str:
    """The shell command that renders ``m``'s cell with its tree, as the selftest did."""
    pythonpath = os.pathsep.join(pythonpath_parts(tree, root))
    return (f"PYTHONPATH={shlex.quote(pythonpath)} {shlex.quote(sys.executable)} -m harness.cli compare "
            f"{shlex.quote(str(scene_file(m.scene, root)))} --renderers {m.engine} --force --repeat 1 "
            f"--size-scale {m.size_scale:g}")


def _clean_runs(mutants: list[Mutant]) -> dict[tuple[str, float], list[str]]:
    groups: dict[tuple[str, float], list[str]] = {}
    for m in mutants:
        scenes = groups.setdefault((m.engine, m.size_scale), [])
        if m.scene not in scenes:
            scenes.append(m.scene)
    return groups


def run_selftest(mutants: list[Mutant], outdir: Path, quick: bool = False, jobs: int = 1,
                 timeout_s: float = DEFAULT_TIMEOUT_S, progress: Callable[[str], None] | None = None,
                 root: Path | None = None) -> dict[str, Any]:
    """Run the clean cells, then the mutants (``jobs`` compare runs at a time); the selftest document."""
    say = progress or (lambda _msg: None)
    outdir = Path(outdir).resolve()  # the compare children run elsewhere: hand them absolute paths
    runs_dir = outdir / "selftest-runs"
    t0 = time.perf_counter()
    trees = {m.name: mutant_tree(m.patches, root=root) for m in mutants}  # every patch applies once, or raise
    clean_tree = mutant_tree((), root=root)
    check_tree_is_imported(clean_tree, root)

    clean: dict[tuple[str, str, float], CellOutcome] = {}
    groups = list(_clean_runs(mutants).items())

    def clean_run(item: tuple[tuple[str, float], list[str]]) -> dict[str, CellOutcome]:
        (engine, scale), scenes = item
        say(f"clean tree: {engine} on {', '.join(scenes)}")
        return run_compare(clean_tree, scenes, engine, scale, runs_dir / f"clean-{engine}-{scale:g}", timeout_s,
                           root)

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        for ((engine, scale), _), got in zip(groups, pool.map(clean_run, groups), strict=True):
            for s, oc in got.items():
                clean[(s, engine, scale)] = oc

    def clean_ok(m: Mutant) -> bool:
        return clean[m.cell].status in m.clean_statuses

    def mutant_run(m: Mutant) -> CellOutcome | None:
        if not clean_ok(m):
            return None
        check_tree_is_imported(trees[m.name], root)
        say(f"mutant {m.name}: {m.engine} on {m.scene}")
        oc = run_compare(trees[m.name], [m.scene], m.engine, m.size_scale, runs_dir / m.name, timeout_s, root)
        got = oc[m.scene]
        say(f"  {m.name}: {got.status}" + (" (caught)" if got.status == EXPECTED else " (ESCAPED)"))
        return got

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        results = list(pool.map(mutant_run, mutants))

    rows = []
    for m, got in zip(mutants, results, strict=True):
        row: dict[str, Any] = {**m.to_dict(), "tree": str(trees[m.name]),
                               "reproduce": reproduce_command(trees[m.name], m, root)}
        if got is None:
            c = clean[m.cell]
            row.update(status="not run", reason=f"the clean tree gives {c.status} on this cell, expected "
                       f"{' or '.join(m.clean_statuses)}: {c.reason}", psnr=None, matched_deviations=[],
                       output=None, wall_s=None, caught=False, escaped_by_known_hole=False)
        else:
            caught = got.status == EXPECTED
            row.update(status=got.status, reason=got.reason, psnr=got.psnr, matched_deviations=got.matched_deviations,
                       output=got.output, wall_s=round(got.wall_s, 2), caught=caught,
                       escaped_by_known_hole=bool(not caught and m.known_hole))
        rows.append(row)
    clean_rows = []
    for m in mutants:
        c = clean[m.cell]
        entry = {"scene": c.scene, "engine": c.engine, "size_scale": c.size_scale, "status": c.status,
                 "reason": c.reason, "psnr": c.psnr, "ok": clean_ok(m), "output": c.output,
                 "expected": list(m.clean_statuses)}
        if entry not in clean_rows:
            clean_rows.append(entry)
    prune_trees([clean_tree, *trees.values()])
    caught = sum(r["caught"] for r in rows)
    clean_all_ok = all(c["ok"] for c in clean_rows)
    return {"schema": SCHEMA, "schema_version": SCHEMA_VERSION,
            "date": datetime.now(UTC).isoformat(timespec="seconds"), "quick": bool(quick),
            "source": str(root or source_root()), "wall_s": round(time.perf_counter() - t0, 1),
            "clean": clean_rows, "clean_ok": clean_all_ok, "mutants": rows,
            "score": {"caught": caught, "planted": len(rows), "fraction": caught / len(rows) if rows else None},
            "ok": clean_all_ok and caught == len(rows)}


def write_selftest(outdir: Path, doc: dict[str, Any]) -> Path:
    """Write ``selftest.json`` into ``outdir`` atomically; its path."""
    from harness.results import write_json

    path = Path(outdir) / "selftest.json"
    write_json(path, doc)
    return path
