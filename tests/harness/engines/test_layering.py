"""The engine layer's boundary, read from the AST of every module under ``harness/`` outside ``engines/`` (the
throughput benchmarks' driver and workers in ``harness/bench/`` included):

* no module imports an engine module (``harness.engines.<name>...``): engines are reached through the registry
  (``harness.engines``), the adapter interface (``harness.engines.base``), the specs (``harness.engines.spec``)
  and the fingerprint walker (``harness.engines.fingerprint``) only;
* no module holds an engine's mapping facts: no dict keyed by engine names, no tuple/list/set of engine names,
  no comparison with an engine name (``renderer == "povray"``, ``engine.startswith("mitsuba")``), no registry
  call with a literal engine name (``engines.get_adapter("povray")``: ask for a role instead). Names in
  CLI help, docstrings, messages and defaults stay fine: those are text, not facts the code acts on.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from harness import engines

ROOT = Path(__file__).resolve().parents[3]
HARNESS = ROOT / "harness"
#: the registry's public modules (everything else under harness/engines/ belongs to one engine)
INTERFACE = {"harness.engines", "harness.engines.base", "harness.engines.spec", "harness.engines.fingerprint"}
#: modules allowed to break the rules, with the reason (keep this short)
EXEMPT: set[str] = set()
ENGINE_NAMES = frozenset(engines.RENDERERS)

#: the throughput benchmarks' driver and workers: they reach the peer engines through the registry too
BENCH = HARNESS / "bench"
#: registry functions that take an engine name: called with a literal name, they hard-wire that engine
REGISTRY_CALLS = frozenset({"get_adapter", "spec", "find", "hook", "thresholds", "thresholds_for"})


def _modules() -> list[Path]:
    found = [p for p in HARNESS.rglob("*.py") if not p.is_relative_to(HARNESS / "engines")]
    assert any(p.is_relative_to(BENCH) for p in found), f"{BENCH}: the benchmarks' modules are not walked"
    return sorted(p for p in found if str(p.relative_to(ROOT)) not in EXEMPT)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(tree: ast.AST, module: str, is_package: bool) -> list[tuple[int, str]]:
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            out.append((node.lineno, base))
            out += [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return out


def _engine_module(name: str) -> bool:
    if not name.startswith("harness.engines.") or name in INTERFACE:
        return False
    return (HARNESS / "engines" / name.split(".")[2]).is_dir()  # an engine is a folder; the interface files


def _is_name(node: ast.AST) -> bool:
    return isinstance(node, ast.Constant) and node.value in ENGINE_NAMES


def _facts(tree: ast.AST) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict) and sum(_is_name(k) for k in node.keys if k is not None) >= 2:
            found.append((node.lineno, "a dict keyed by engine names"))
        elif isinstance(node, (ast.Tuple, ast.List, ast.Set)) and sum(_is_name(e) for e in node.elts) >= 2:
            found.append((node.lineno, "a collection of engine names"))
        elif isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            named = [s for s in sides if _is_name(s)]
            named += [e for s in sides if isinstance(s, (ast.Tuple, ast.List, ast.Set)) for e in s.elts
                      if _is_name(e)]
            if named:
                found.append((node.lineno, f"a comparison with the engine name {named[0].value!r}"))
        elif (isinstance(node, ast.Call) and node.args and _is_name(node.args[0])
              and (node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", ""))
              in REGISTRY_CALLS):
            found.append((node.lineno, f"a registry call naming the engine {node.args[0].value!r}"))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr in ("startswith", "endswith") and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and any(n.startswith(node.args[0].value) for n in ENGINE_NAMES)):
            found.append((node.lineno, f"a name test .{node.func.attr}({node.args[0].value!r})"))
    return found


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_engine_imports_or_facts_outside_engines(path: Path) -> None:
    tree = ast.parse(path.read_bytes(), filename=str(path))
    module = _module_name(path)
    bad = [f"line {n}: imports {m}" for n, m in _imported(tree, module, path.name == "__init__.py")
           if _engine_module(m)]
    bad += [f"line {n}: {what}" for n, what in _facts(tree)]
    assert not bad, f"{path.relative_to(ROOT)} reaches engines around the registry:\n  " + "\n  ".join(bad)


def test_the_checks_catch_what_they_are_for() -> None:
    """The rules themselves, on planted code (a test that cannot fail proves nothing)."""
    planted = ast.parse('DEFAULTS = {"povray": 1, "mitsuba": 2}\n'
                        'ORDER = ("reference", "povray")\n'
                        'if r == "reference": pass\n'
                        'if e.startswith("mitsuba"): pass\n'
                        'help = "engines: reference, povray"\n'
                        'x = {"reference": rays}\n'
                        'a = engines.get_adapter("povray")\n'
                        'b = get_adapter(name)\n')
    kinds = [what.split(" ")[1] for _, what in _facts(planted)]
    assert kinds == ["dict", "collection", "comparison", "name", "registry"], _facts(planted)
    assert _engine_module("harness.engines.povray.converter")
    assert _engine_module("harness.engines.mitsuba")
    assert not _engine_module("harness.engines.base") and not _engine_module("harness.engines")
    tree = ast.parse("from harness.engines import povray\nfrom .engines.mitsuba import adapter\n")
    names = [m for _, m in _imported(tree, "harness.x", False)]
    assert any(_engine_module(m) for m in names if m.startswith("harness.engines.povray"))
    assert "harness.engines.mitsuba.adapter" in names


def test_every_builtin_engine_has_its_folder_and_spec() -> None:
    for name, package in engines.BUILTIN.items():
        folder = HARNESS / Path(*package.split(".")[1:])
        assert (folder / "__init__.py").is_file(), folder
        s = engines.spec(name)
        assert s.name == name and s.package == package
        assert s.adapter.startswith(package + "."), f"{name}: its adapter lives outside its folder"
