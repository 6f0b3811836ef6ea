"""rtbench installed the way a user adds a tool to their CI: a wheel (not editable) in a fresh virtual environment,
used from another directory, without the repository.

The wheel is built from a copy of this checkout's files (``git ls-files --cached --others --exclude-standard``:
what a clean clone of the working tree holds, committed in a throw-away repository so the build hook has a
commit to record). The fresh environment lives inside a *user's* git repository with a commit of its own (the
provenance must name the wheel's commit, not that one). It borrows this environment's third-party packages as
one symbolic link per entry of this site-packages (installing numba, mitsuba … afresh would take minutes): its
site-packages then looks like a real ``pip install``'s, every distribution beside ``harness/`` (a ``.pth``
line appending this folder would hide them from code that looks beside ``harness/``, as the cache fingerprint
does). The entries of this environment's editable rtbench (its ``__editable__`` finder and ``.pth``, its
dist-info) are not linked, so only the wheel's rtbench is importable (checked: ``harness.__file__`` is in the
new site-packages). Every command runs from a directory of the user's repository with ``rtbench`` of the new
environment, and afterwards nothing but ``__pycache__`` (bytecode and numba's cache of the installed kernels,
where numba keeps it) is new or changed in site-packages.

Costs (2 cores): the build and install take seconds; the first compare compiles the installed reference kernels
(numba's cache is per source path, so the checkout's cache does not serve the wheel); the selftest reuses that
cache. ``rtbench bench --no-base`` times one row of the installed kernels (its history record goes to a file of
the test's, not the user's history).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.povray,
              pytest.mark.skipif(shutil.which("povray") is None, reason="povray not installed")]

ROOT = Path(__file__).resolve().parents[2]
#: Two small canonical scenes (one sphere on a plane; four diffuse spheres), rendered at 1/4 size.
SCENES = ("hard-shadows", "ambient-diffuse")
#: The cheapest mutant (POV-Ray on hard-shadows, max_depth 1, at 1/4 size): one clean and one mutant cell.
MUTANT = "povray-light-intensity-x0.8"
#: One benchmark row of `rtbench bench --quick --no-base`.
BENCH_ROW = "plane"


@dataclass
class Installed:
    """The wheel, its fresh environment and the user's working directory."""

    wheel: Path
    commit: str  # the commit the wheel was built from
    user_commit: str  # the commit of the user's repository holding the environment
    venv: Path
    site: Path
    cwd: Path
    env: dict[str, str]
    before: dict[str, tuple[int, int]]
    times: dict[str, float] = field(default_factory=dict)

    def rtbench(self, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
        t0 = time.perf_counter()
        proc = subprocess.run([str(self.venv / "bin" / "rtbench"), *args], cwd=self.cwd, env=self.env,
                              capture_output=True, text=True, timeout=timeout)
        self.times[args[0]] = time.perf_counter() - t0
        print(f"wheel test: rtbench {' '.join(args)}: {self.times[args[0]]:.1f} s")
        return proc

    def site_changes(self) -> list[str]:
        """Files of site-packages that are new or changed since the install, outside ``__pycache__``."""
        now = _snapshot(self.site)
        return sorted(p for p, st in now.items() if self.before.get(p) != st)


def _run(cmd: list[str], cwd: Path, timeout: float = 300, env: dict[str, str] | None = None) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    assert proc.returncode == 0, f"{' '.join(cmd)}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def _git(cwd: Path, *args: str) -> str:
    return _run(["git", "-c", "user.name=rtbench-test", "-c", "user.email=test@example.org", *args], cwd).strip()


def _snapshot(site: Path) -> dict[str, tuple[int, int]]:
    out: dict[str, tuple[int, int]] = {}
    for dirpath, dirnames, filenames in os.walk(site):
        dirnames[:] = [d for d in dirnames if d != "__pycache__"]
        for name in filenames:
            st = (Path(dirpath) / name).stat()
            out[str((Path(dirpath) / name).relative_to(site))] = (st.st_size, st.st_mtime_ns)
    return out


def _copy_checkout(dst: Path) -> str:
    """This checkout's files (tracked and untracked-but-not-ignored, as in the working tree) in ``dst``, committed
    in a new repository there; its commit."""
    listed = _run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], ROOT)
    for rel in filter(None, listed.split("\0")):
        src = ROOT / rel
        if src.is_file():  # a deleted, not yet committed file is still listed
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / rel)
    _git(dst, "init", "-q")
    _git(dst, "add", "-A")
    _git(dst, "commit", "-q", "-m", "rtbench as built by the wheel test")
    return _git(dst, "rev-parse", "HEAD")


def _project_version() -> str:
    import tomllib

    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def _tool(name: str) -> Path | None:
    """A tool installed beside this interpreter (uv, put in the venv by tools/bootstrap.sh), else None."""
    cand = Path(sys.executable).parent / name
    return cand if cand.is_file() else None


def _borrow_packages(site: Path) -> None:
    """Link every entry of this environment's site-packages into ``site``, except this environment's rtbench."""
    ours = {Path(sysconfig.get_paths()["purelib"]), Path(sysconfig.get_paths()["platlib"])}
    for folder in ours:
        for entry in folder.iterdir():
            name = entry.name
            if (name.startswith(("__editable__", "rtbench-", "rtbench.", "__pycache__"))
                    or name in ("harness", "reference_tracer", "rtbench_scenes") or (site / name).exists()):
                continue
            (site / name).symlink_to(entry)


def _build_wheel(src: Path, out: Path) -> Path:
    """``uv build --wheel`` (again ``--offline`` if that fails: no network, setuptools in uv's cache, as
    tools/bootstrap.sh leaves it), else ``pip wheel --no-deps``; the wheel."""
    uv = _tool("uv")
    tries = ([[str(uv), "build", "--wheel", "--out-dir", str(out), str(src)],
              [str(uv), "build", "--offline", "--wheel", "--out-dir", str(out), str(src)]] if uv is not None else [])
    tries.append([sys.executable, "-m", "pip", "wheel", "--no-deps", "--wheel-dir", str(out), str(src)])
    failures = []
    for cmd in tries:
        proc = subprocess.run(cmd, cwd=src, capture_output=True, text=True, timeout=300)
        if proc.returncode == 0:
            (wheel,) = out.glob("rtbench-*.whl")
            return wheel
        failures.append(f"{' '.join(cmd)}: exit {proc.returncode}\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    raise AssertionError("cannot build the wheel:\n" + "\n".join(failures))


def _install(venv: Path, wheel: Path) -> None:
    uv = _tool("uv")
    if uv is not None:
        cmd = [str(uv), "pip", "install", "--no-deps", "--python", str(venv / "bin" / "python"), str(wheel)]
    else:
        cmd = [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "--no-deps",
               "--no-index", str(wheel)]
    _run(cmd, venv, timeout=300)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    if shutil.which("git") is None:
        pytest.skip("needs git (the wheel is built from a copy of the checkout)")
    base = tmp_path_factory.mktemp("wheel")
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    src = base / "src"
    commit = _copy_checkout(src)
    wheel = _build_wheel(src, base / "dist")
    times["build"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    user = base / "user-repo"
    (user / "ci").mkdir(parents=True)
    (user / "ci" / "README").write_text("the user's own project\n")
    _git(user, "init", "-q")
    _git(user, "add", "-A")
    _git(user, "commit", "-q", "-m", "the user's commit")
    venv = user / ".venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], user)
    py = venv / "bin" / "python"
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], user).strip())
    _borrow_packages(site)
    _install(venv, wheel)
    times["install"] = time.perf_counter() - t0

    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # as tools/run-tests: every child would recompile what it imports
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", RTBENCH_CACHE_DIR=str(base / "cache"))
    where = _run([str(py), "-c", "import harness, reference_tracer; print(harness.__file__); "
                  "print(reference_tracer.__file__)"], user / "ci", env=env).split()
    assert all(Path(w).is_relative_to(site) for w in where), f"not the wheel's rtbench: {where}"
    print(f"wheel test: build {times['build']:.1f} s, venv + install {times['install']:.1f} s")
    return Installed(wheel=wheel, commit=commit, user_commit=_git(user, "rev-parse", "HEAD"), venv=venv,
                     site=site, cwd=user / "ci", env=env, before=_snapshot(site), times=times)


def test_the_wheel_holds_every_tracked_scene_file_and_its_build_commit(installed: Installed) -> None:
    names = set(zipfile.ZipFile(installed.wheel).namelist())
    tracked = _run(["git", "ls-files", "scenes"], ROOT).split()
    missing = [f for f in tracked if f"rtbench_scenes/{Path(f).relative_to('scenes').as_posix()}" not in names]
    assert tracked and not missing, f"scene files not in the wheel: {missing}"
    info = json.loads(zipfile.ZipFile(installed.wheel).read("harness/_build_info.json"))
    assert info == {"commit": installed.commit, "dirty": False}
    assert not [n for n in names if n.startswith("tests/")]


def test_doctor_and_version(installed: Installed) -> None:
    p = installed.rtbench("doctor")  # exit 1 when anything is missing (e.g. chromium): judged per engine
    assert "Traceback" not in p.stderr, p.stderr
    for engine in ("reference", "povray"):
        assert re.search(rf"^ok\s+{engine}\s", p.stdout, re.M), p.stdout
    p = installed.rtbench("--version")
    assert p.returncode == 0 and installed.commit[:12] in p.stdout, p.stdout + p.stderr


def test_scenes_are_the_installed_package_data(installed: Installed) -> None:
    p = installed.rtbench("scenes")
    assert p.returncode == 0, p.stdout + p.stderr
    folder = installed.site / "rtbench_scenes"
    assert p.stdout.splitlines()[0].startswith(f"canonical scenes: {folder} ")
    for name in SCENES:
        assert f"{name}.toml" in p.stdout


def test_compare_two_canonical_scenes_from_a_user_directory(installed: Installed) -> None:
    p = installed.rtbench("compare", *SCENES, "--renderers", "reference,povray", "--size-scale", "0.25",
                          "--repeat", "1")
    assert p.returncode == 0, p.stdout + p.stderr
    out = installed.cwd / "reports" / "latest"
    doc = json.loads((out / "results.json").read_text())
    assert {(r["scene"], r["renderer"]): r["status"] for r in doc["records"]} == {
        (s, e): ("reference" if e == "reference" else "pass") for s in SCENES for e in ("reference", "povray")}
    for name in SCENES:
        assert Path(doc["scenes"][name]["file"]).parent == installed.site / "rtbench_scenes"
    prov = doc["provenance"]
    assert prov["rtbench_commit"] == installed.commit != installed.user_commit
    assert prov["rtbench_version"] == _project_version()
    assert (out / "index.html").is_file()  # the report's templates and static files are in the wheel too
    assert installed.site_changes() == []
    # the cache fingerprint hashes rtbench's own files only, not every package beside harness/ in site-packages
    code = ("from harness import cache, engines; print('\\n'.join(str(f) for e in engines.names() "
            "for f in cache.engine_source_files(e)))")
    files = _run([str(installed.venv / "bin" / "python"), "-c", code], installed.cwd, env=installed.env).split()
    assert files and {Path(f).relative_to(installed.site).parts[0] for f in files} <= {"harness", "reference_tracer"}


def test_selftest_catches_one_mutant_without_the_repository(installed: Installed) -> None:
    p = installed.rtbench("selftest", "--mutant", MUTANT, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    doc = json.loads((installed.cwd / "reports" / "latest" / "selftest.json").read_text())
    assert doc["clean_ok"] and [(m["name"], m["caught"]) for m in doc["mutants"]] == [(MUTANT, True)]
    assert Path(doc["source"]) == installed.site
    assert installed.site_changes() == []


def test_bench_one_row_without_a_base(installed: Installed) -> None:
    assert (installed.site / "harness" / "bench" / "cases.py").is_file(), "the benchmark is not in the wheel"
    history = installed.cwd / "bench-history.jsonl"
    p = installed.rtbench("bench", "--quick", "--no-base", "-k", BENCH_ROW, "--history", str(history), timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert BENCH_ROW in p.stdout
    assert (installed.cwd / "reports" / "latest" / "bench.json").is_file()
    assert installed.site_changes() == []
