"""The project file: ``[engines.NAME]`` tables declaring command engines (``rtbench.toml`` beside the scenes,
or ``--engines FILE``), validated into :class:`CommandEngine` s and registered as :class:`EngineSpec` s.

===============  ==========================================  ==================================================
key              value                                       default
===============  ==========================================  ==================================================
``command``      array of strings: the program and its       (required)
                 arguments, with placeholders (below)
``input``        ``"json"`` | ``"toml"`` | ``"nff"`` |        ``"json"``
                 ``"pov"`` | ``"mitsuba-xml"``: what
                 ``{scene}`` is
``output``       ``"exr"`` | ``"pfm"`` | ``"hdr"`` | ``"png"``  ``"exr"``
``supersample``  true: the program renders ``{width}``·n ×    false
                 ``{height}``·n at one ray per pixel centre
                 and rtbench box-filters n×n blocks
``timeout_s``    seconds before the program is killed        the run's ``--timeout``
``version``      array of strings: a command printing the    (none: the version is "")
                 version (first non-empty output line)
``thresholds``   table of :data:`harness.scene.THRESHOLD_KEYS`  float outputs 60 dB, png 40 dB
                 numbers, over the defaults                  (:mod:`harness.engines.command`)
``knobs``        table NAME → array of values: extra          none
                 placeholders ``{NAME}`` the sweep varies
                 (the first value is the default)
===============  ==========================================  ==================================================

Placeholders (:data:`PLACEHOLDERS`, written ``{name}`` anywhere inside an argument): ``{scene}`` the input file,
``{output}`` the file the program must write, ``{width}`` ``{height}`` its size in pixels, ``{samples}`` the n of
the n×n sub-pixel grid the program traces (1 with ``supersample = true``: rtbench makes the grid),
``{threads}``, ``{seed}``, ``{workdir}`` the per-render directory holding ``{scene}`` and every file the scene
references. A program path with a ``/`` is relative to the project file's directory, which is also the
program's working directory.

Every problem is a :class:`ProjectError` listing ``file: field: what was expected`` (the CLI exits 2 with it).
"""

from __future__ import annotations

import hashlib
import re
import shutil
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from harness.engines.command.outputs import FORMATS as OUTPUT_FORMATS
from harness.scene import THRESHOLD_KEYS, FieldError

#: what ``{scene}`` can be → the engine whose converter writes it (None: rtbench's own scene forms)
INPUT_CONVERTERS: dict[str, str | None] = {"json": None, "toml": None, "nff": None, "pov": "povray",
                                           "mitsuba-xml": "mitsuba"}
INPUT_FORMATS = tuple(INPUT_CONVERTERS)
PLACEHOLDERS = ("scene", "output", "width", "height", "samples", "threads", "seed", "workdir")
PLACEHOLDER_RE = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")
ENGINE_NAME_RE = re.compile(r"[a-z0-9][a-z0-9_-]*")
KEYS = ("command", "input", "output", "supersample", "timeout_s", "version", "thresholds", "knobs")


class ProjectError(ValueError):
    """Every problem of one project file (``file: field: message`` per line)."""

    def __init__(self, errors: list[FieldError]):
        self.errors = errors
        super().__init__("\n".join(str(e) for e in errors))


@dataclass(frozen=True)
class CommandEngine:
    """One validated ``[engines.NAME]`` table (module doc), with the paths resolved."""

    name: str
    command: tuple[str, ...]
    input: str = "json"
    output: str = "exr"
    supersample: bool = False
    timeout_s: float | None = None
    version: tuple[str, ...] = ()
    thresholds: Mapping[str, float] = field(default_factory=dict)
    knobs: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    #: the project file and its directory (the program's working directory)
    file: str = ""
    cwd: str = "."
    #: SHA-256 of the program and of every argument naming an existing file (the cache fingerprint's part)
    program_files: Mapping[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["command"], d["version"] = list(self.command), list(self.version)
        d["knobs"] = {k: list(v) for k, v in self.knobs.items()}
        d["thresholds"], d["program_files"] = dict(self.thresholds), dict(self.program_files)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CommandEngine:
        return cls(**{**d, "command": tuple(d["command"]), "version": tuple(d.get("version") or ()),
                      "knobs": {k: tuple(v) for k, v in (d.get("knobs") or {}).items()}})

    def takes_samples(self) -> bool:
        """Whether the n of the n×n grid reaches the program: the json/toml input's ``camera.samples``, the
        ``{samples}`` placeholder, or ``supersample = true`` (rtbench makes the grid)."""
        return self.input in ("json", "toml") or self.supersample or "samples" in self.placeholders()

    def placeholders(self) -> set[str]:
        """The placeholder names the command uses."""
        return {m for arg in self.command for m in PLACEHOLDER_RE.findall(arg)}


def resolve_program(program: str, cwd: str | Path) -> str | None:
    """The executable ``program`` names: a path with ``/`` relative to ``cwd``, else looked up on PATH."""
    if "/" in program:
        p = (Path(cwd) / program).resolve()
        return str(p) if p.is_file() and shutil.which(str(p)) else None
    return shutil.which(program)


def _program_binaries(engine: CommandEngine) -> tuple[str, ...]:
    """The program as the cache fingerprint looks it up (path, size, mtime): its absolute path when found."""
    prog = resolve_program(engine.command[0], engine.cwd)
    return (prog,) if prog else (engine.command[0],)


def _program_files(command: tuple[str, ...], cwd: Path) -> dict[str, str]:
    out: dict[str, str] = {}
    prog = resolve_program(command[0], cwd)
    candidates = [Path(prog)] if prog else []
    candidates += [cwd / a for a in command[1:] if a and not PLACEHOLDER_RE.search(a) and not a.startswith("-")]
    for p in candidates:
        try:
            if p.is_file():
                out[str(p.resolve())] = hashlib.sha256(p.read_bytes()).hexdigest()
        except OSError:
            continue
    return out


def _strings(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(s, str) for s in value)


def _describe(value: Any) -> str:
    return f"{type(value).__name__} {value!r}"[:80]


def parse_project(data: Mapping[str, Any], file: str, cwd: Path, reserved: tuple[str, ...] = ()
                  ) -> list[CommandEngine]:
    """Validate a project file's parsed TOML; ``reserved`` = engine names already taken (the built-ins)."""
    errors: list[FieldError] = []

    def err(where: str, message: str) -> None:
        errors.append(FieldError(file, where, message))

    for key in data:
        if key not in ("engines", "nff"):  # [nff]: the NFF reader's options (harness.scene.nff_format.read_options)
            err(key, "unknown table; expected [engines.NAME] tables (and an optional [nff] table)")
    table = data.get("engines")
    if table is None:
        if "nff" in data and not errors:
            return []  # a project file of NFF options only
        err("engines", "missing; expected at least one [engines.NAME] table")
        raise ProjectError(errors)
    if not isinstance(table, dict):
        err("engines", f"expected a table of [engines.NAME] tables, got {_describe(table)}")
        raise ProjectError(errors)
    out: list[CommandEngine] = []
    for name, t in table.items():
        w = f"engines.{name}"
        if not ENGINE_NAME_RE.fullmatch(name):
            err(w, "expected an engine name of lower-case letters, digits, '-' and '_' ([a-z0-9][a-z0-9_-]*)")
            continue
        if name in reserved:
            err(w, f"{name!r} is a built-in engine; expected another name")
            continue
        if not isinstance(t, dict):
            err(w, f"expected a table, got {_describe(t)}")
            continue
        for key in t:
            if key not in KEYS:
                err(f"{w}.{key}", f"unknown key; expected one of: {', '.join(KEYS)}")
        command = t.get("command")
        if command is None:
            err(f"{w}.command", "missing; expected an array of strings, e.g. [\"./mytracer\", \"{scene}\", "
                                "\"{output}\"]")
        elif not _strings(command):
            err(f"{w}.command", f"expected a non-empty array of strings, got {_describe(command)}")
            command = None
        inp = t.get("input", "json")
        if inp not in INPUT_FORMATS:
            err(f"{w}.input", f"expected one of {', '.join(map(repr, INPUT_FORMATS))}, got {_describe(inp)}")
        outp = t.get("output", "exr")
        if outp not in OUTPUT_FORMATS:
            err(f"{w}.output", f"expected one of {', '.join(map(repr, OUTPUT_FORMATS))}, got {_describe(outp)}")
        ss = t.get("supersample", False)
        if not isinstance(ss, bool):
            err(f"{w}.supersample", f"expected true or false, got {_describe(ss)}")
        timeout = t.get("timeout_s")
        if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, int | float)
                                    or not 0 < timeout < float("inf")):
            err(f"{w}.timeout_s", f"expected a positive number of seconds, got {_describe(timeout)}")
        version = t.get("version", [])
        if version != [] and not _strings(version):
            err(f"{w}.version", f"expected a non-empty array of strings (a command), got {_describe(version)}")
            version = []
        thresholds = t.get("thresholds", {})
        if not isinstance(thresholds, dict):
            err(f"{w}.thresholds", f"expected a table such as {{ psnr = 60 }}, got {_describe(thresholds)}")
            thresholds = {}
        for k, v in thresholds.items():
            if k not in THRESHOLD_KEYS:
                err(f"{w}.thresholds.{k}", f"unknown threshold; expected one of: {', '.join(THRESHOLD_KEYS)}")
            elif isinstance(v, bool) or not isinstance(v, int | float) or v != v:
                err(f"{w}.thresholds.{k}", f"expected a number ({THRESHOLD_KEYS[k]}), got {_describe(v)}")
        knobs = t.get("knobs", {})
        if not isinstance(knobs, dict):
            err(f"{w}.knobs", f"expected a table NAME = [values], got {_describe(knobs)}")
            knobs = {}
        for k, v in knobs.items():
            if k in PLACEHOLDERS or not PLACEHOLDER_RE.fullmatch("{" + k + "}"):
                err(f"{w}.knobs.{k}", f"expected a knob name that is an identifier and not one of rtbench's "
                                      f"placeholders ({', '.join(PLACEHOLDERS)})")
            elif not isinstance(v, list) or not v or not all(isinstance(x, str | int | float) for x in v):
                err(f"{w}.knobs.{k}", f"expected a non-empty array of values (strings or numbers), got "
                                      f"{_describe(v)}")
        if command is not None:
            known = set(PLACEHOLDERS) | set(knobs)
            for i, arg in enumerate(command):
                for ph in PLACEHOLDER_RE.findall(arg):
                    if ph not in known:
                        err(f"{w}.command[{i}]", f"unknown placeholder {{{ph}}}; expected one of: "
                                                 f"{', '.join('{' + p + '}' for p in sorted(known))}")
            used = {m for arg in command for m in PLACEHOLDER_RE.findall(arg)}
            for need in ("scene", "output"):
                if need not in used:
                    err(f"{w}.command", f"expected the placeholder {{{need}}} in some argument (the "
                                        f"{'input file' if need == 'scene' else 'file the program writes'})")
            for k in knobs:
                if k not in used:
                    err(f"{w}.knobs.{k}", f"the command does not use the placeholder {{{k}}}")
        if errors:
            continue
        out.append(CommandEngine(
            name=name, command=tuple(command), input=inp, output=outp, supersample=ss,
            timeout_s=None if timeout is None else float(timeout), version=tuple(version),
            thresholds={k: float(v) for k, v in thresholds.items()},
            knobs={k: tuple(v) for k, v in knobs.items()}, file=file, cwd=str(cwd),
            program_files=_program_files(tuple(command), cwd)))
    if errors:
        raise ProjectError(errors)
    return out


def load_project(path: str | Path, reserved: tuple[str, ...] = ()) -> list[CommandEngine]:
    """Read and validate a project file (:class:`ProjectError` for every problem)."""
    path = Path(path)
    label = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ProjectError([FieldError(label, "", "file not found")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProjectError([FieldError(label, "", f"cannot read the file: {exc}")]) from None
    except tomllib.TOMLDecodeError as exc:
        raise ProjectError([FieldError(label, "", f"not valid TOML: {exc}")]) from None
    return parse_project(data, label, path.resolve().parent, reserved)
