"""The engines: one folder per engine, one registry (this module).

=================================  ==================================================================================
where                              what
=================================  ==================================================================================
``harness/engines/<name>/``        one engine: ``__init__.py`` holds its :class:`~harness.engines.spec.EngineSpec`
                                   (``ENGINE``: roles, default thresholds, install command, fingerprint parts,
                                   sweep and stability facts); ``adapter.py`` its adapter; ``converter.py`` its
                                   scene conversion and declared deviations (where it has one)
``harness/engines/base.py``        the adapter interface (RendererAdapter, RenderSettings, RenderOutput, Deviation,
                                   EngineInfo, Conversion, EngineUnavailable, RenderError)
``harness/engines/spec.py``        EngineSpec and the roles (plain data, imports nothing heavy)
``harness/engines/fingerprint.py`` an engine's cache fingerprint from the static imports of its folder
=================================  ==================================================================================

Code outside ``engines/`` reaches an engine only through this registry: by name (:func:`get_adapter`,
:func:`spec`, :func:`names`) or by **role** (:func:`lecture_truth` — the reference every image is compared
with —, :func:`physical_truth`, :func:`benchmark_peers`), never by importing an engine module
(``tests/harness/engines/test_layering.py`` walks the AST to keep it so).

Third-party engines: a distribution adds one with an entry point in the group :data:`ENTRY_POINT_GROUP`
(``rtbench.engines``) whose object is an :class:`~harness.engines.spec.EngineSpec` (or a callable returning one)::

    [project.entry-points."rtbench.engines"]
    mytracer = "mytracer_rtbench:ENGINE"

Built-in engines come first, in :data:`BUILTIN` order (the column order of the report); an entry point whose
name is a built-in one is ignored (with a note in :func:`plugin_errors`), as is one that fails to load.

Command engines (a user's tracer as an external program, :mod:`harness.engines.command`) come last: the
``[engines.NAME]`` tables of a project file (:data:`PROJECT_FILE` beside the scenes, or ``--engines FILE``)
registered by :func:`use_project`. Their validated declarations are kept in the environment variable
:data:`PROJECT_ENV`, so every process started from this one (the spawned cell workers, ``rtbench selftest``'s
runs) has the same engines; a Dask worker gets them with :func:`project_payload` / :func:`install_payload`.
"""

from __future__ import annotations

import importlib
import json
import os
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from harness.engines.spec import BENCHMARK_PEER, LECTURE_TRUTH, PHYSICAL_TRUTH, EngineSpec

if TYPE_CHECKING:
    from harness.engines.base import RendererAdapter

ENTRY_POINT_GROUP = "rtbench.engines"

#: The built-in engines: renderer name → the package whose ``ENGINE`` is its spec (imported by name, so an
#: engine's cache fingerprint does not cover the other engines' folders).
BUILTIN: dict[str, str] = {
    "reference": "harness.engines.reference",
    "povray": "harness.engines.povray",
    "mitsuba": "harness.engines.mitsuba",
    "mitsuba-physical": "harness.engines.mitsuba_physical",
}

#: The built-in renderer names (CLI defaults); :func:`names` adds the installed third-party engines.
RENDERERS: tuple[str, ...] = tuple(BUILTIN)

_PLUGIN_ERRORS: list[str] = []

#: The project file rtbench looks for beside the scenes (never read as a scene file).
PROJECT_FILE = "rtbench.toml"
#: Environment variable holding the registered command engines (JSON: {"file", "engines": [declarations]}).
PROJECT_ENV = "RTBENCH_PROJECT_ENGINES"


def _load_builtin(package: str) -> EngineSpec:
    s = importlib.import_module(package).ENGINE
    return s if s.package else _with_package(s, package)


def _with_package(s: EngineSpec, package: str) -> EngineSpec:
    from dataclasses import replace

    return replace(s, package=package)


def _entry_points() -> list[Any]:
    from importlib.metadata import entry_points

    return list(entry_points(group=ENTRY_POINT_GROUP))


@cache
def specs() -> dict[str, EngineSpec]:
    """Every engine's spec by name: the built-ins, then the entry points of :data:`ENTRY_POINT_GROUP`."""
    out = {name: _load_builtin(pkg) for name, pkg in BUILTIN.items()}
    _PLUGIN_ERRORS.clear()
    for ep in _entry_points():
        if ep.name in out:
            _PLUGIN_ERRORS.append(f"{ep.name} ({ep.value}): a built-in engine has this name; ignored")
            continue
        try:
            obj = ep.load()
            s = obj() if callable(obj) and not isinstance(obj, EngineSpec) else obj
            if not isinstance(s, EngineSpec):
                raise TypeError(f"expected an EngineSpec, got {type(s).__name__}")
        except Exception as exc:  # a broken plug-in is reported, never fatal
            _PLUGIN_ERRORS.append(f"{ep.name} ({ep.value}): {type(exc).__name__}: {exc}")
            continue
        if s.name != ep.name:
            _PLUGIN_ERRORS.append(f"{ep.name} ({ep.value}): its spec is named {s.name!r}; ignored")
            continue
        out[s.name] = s if s.package else _with_package(s, s.adapter.partition(":")[0].rpartition(".")[0])
    for name, s in _project_specs().items():
        if name in out:
            _PLUGIN_ERRORS.append(f"{name} (project file): another engine has this name; ignored")
            continue
        out[name] = s
    return out


def _project_specs() -> dict[str, EngineSpec]:
    raw = os.environ.get(PROJECT_ENV)
    if not raw:
        return {}
    from harness.engines.command import spec_for
    from harness.engines.command.project import CommandEngine

    try:
        doc = json.loads(raw)
        return {d["name"]: spec_for(CommandEngine.from_dict(d)) for d in doc.get("engines", [])}
    except (ValueError, KeyError, TypeError) as exc:  # a hand-edited variable: reported, never fatal
        _PLUGIN_ERRORS.append(f"{PROJECT_ENV}: cannot read the command engines ({type(exc).__name__}: {exc})")
        return {}


def use_project(path: str | Path) -> tuple[str, ...]:
    """Register the command engines of project file ``path`` (replacing any registered before) and return
    their names. Raises :class:`harness.engines.command.project.ProjectError` (a ValueError naming the file,
    the field and what was expected) for a bad file."""
    from harness.engines.command.project import load_project

    declared = load_project(path, reserved=tuple(n for n in _builtin_and_plugin_names()))
    # absolute: the payload travels to processes with another working directory (selftest runs, Dask workers)
    install_payload(json.dumps({"file": str(Path(path).resolve()), "engines": [e.to_dict() for e in declared]}))
    return tuple(e.name for e in declared)


def _builtin_and_plugin_names() -> list[str]:
    return [n for n, s in specs().items() if s.package != "harness.engines.command"]


def project_payload() -> str | None:
    """The registered command engines as the JSON text :func:`install_payload` takes (None: none registered)."""
    return os.environ.get(PROJECT_ENV) or None


def install_payload(payload: str | None) -> None:
    """Register the command engines of a :func:`project_payload` in this process (and its children)."""
    if payload:
        os.environ[PROJECT_ENV] = payload
    else:
        os.environ.pop(PROJECT_ENV, None)
    reload()


def worker_plugin() -> Any | None:
    """A Dask worker plugin registering this process's command engines on every worker (None: none)."""
    payload = project_payload()
    if not payload:
        return None
    from harness.engines.command.dask_plugin import ProjectEngines

    return ProjectEngines(payload)


def project_file() -> str | None:
    """The project file the registered command engines came from (None: none registered)."""
    payload = project_payload()
    return json.loads(payload).get("file") if payload else None


def project_engines() -> tuple[str, ...]:
    """The names of the registered command engines (from a project file)."""
    return tuple(n for n, s in specs().items() if s.package == "harness.engines.command")


def scene_schema() -> dict[str, Any]:
    """The published JSON Schema (draft 2020-12) of a command engine's JSON scene input."""
    from harness.engines.command.scene_json import schema

    return schema()


def plugin_errors() -> list[str]:
    """Why entry points of :data:`ENTRY_POINT_GROUP` were ignored (after :func:`specs`)."""
    specs()
    return list(_PLUGIN_ERRORS)


def reload() -> None:
    """Forget the loaded specs (tests that install or remove a plug-in)."""
    specs.cache_clear()


def names() -> tuple[str, ...]:
    """Every engine name, built-ins first."""
    return tuple(specs())


def spec(name: str) -> EngineSpec:
    """The spec of engine ``name`` (KeyError naming the known engines)."""
    all_specs = specs()
    if name not in all_specs:
        raise KeyError(f"unknown renderer {name!r}; expected one of: {', '.join(all_specs)}")
    return all_specs[name]


def find(name: str) -> EngineSpec | None:
    """The spec of engine ``name``, or None when no engine has that name."""
    return specs().get(name)


def get_adapter(name: str) -> RendererAdapter:
    """A new adapter for renderer ``name``."""
    s = spec(name)
    module, cls = s.adapter.split(":")
    return getattr(importlib.import_module(module), cls)(**dict(s.config))


def hook(name: str, hook_name: str) -> Any | None:
    """The engine's function ``hook_name`` (``EngineSpec.hooks``), imported on use; None when it has none."""
    s = find(name)
    target = (s.hooks if s else {}).get(hook_name)
    if not target:
        return None
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)


def with_role(role: str) -> list[str]:
    """The engines that have ``role``, in registry order."""
    return [n for n, s in specs().items() if s.has_role(role)]


def lecture_truth() -> str:
    """The engine every image is compared with (the reference tracer)."""
    found = with_role(LECTURE_TRUTH)
    if len(found) != 1:
        raise LookupError(f"expected exactly one engine with role {LECTURE_TRUTH}, found {found}")
    return found[0]


def physical_truth() -> str | None:
    """The sweep's physical ground truth (a path tracer), or None when no engine has the role."""
    found = with_role(PHYSICAL_TRUTH)
    return found[0] if found else None


def benchmark_peers() -> list[str]:
    """The engines ``rtbench bench --peers`` times beside the reference kernels."""
    return with_role(BENCHMARK_PEER)


def bench_kernel_peer() -> str | None:
    """The benchmark peer that times the intersection kernels on the same rays (``BenchSpec.kernel_peer``)."""
    return next((n for n in benchmark_peers() if spec(n).bench.kernel_peer), None)


def bench_frame_peer() -> str | None:
    """The benchmark peer whose own frame render time is the whole-frame yardstick (``BenchSpec.frame``)."""
    return next((n for n in benchmark_peers() if spec(n).bench.frame), None)


def thresholds(name: str) -> dict[str, float]:
    """The engine's default thresholds ({} = not gated; an unknown engine has none)."""
    s = find(name)
    return dict(s.thresholds or {}) if s else {}
