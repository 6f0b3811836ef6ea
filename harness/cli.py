"""The ``rtbench`` command line: one verb per job; each verb's options and code live in ``harness.commands.<verb>``.

Exit codes (every verb): 0 success, 1 a render/comparison failed (a ``fail`` or ``error`` result), 2 bad usage or
bad input (the message names the file, the field and what was expected). No traceback reaches the user.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from harness.commands.inputs import ENGINE_VERBS, add_engines_argument

#: verb → one-line help. The verb's module is ``harness.commands.<verb>`` (``-`` becomes ``_``; a Python keyword
#: gets a trailing ``_``: ``import`` → ``harness.commands.import_``).
VERBS: dict[str, str] = {
    "validate": "check scene files; print every error of the first bad file",
    "render": "render one scene with one engine to a linear float32 EXR + sRGB PNG",
    "compare": "run the comparison suite: every scene × engine against the reference tracer",
    "report": "rebuild the HTML report from a results directory",
    "doctor": "list the engines found, their versions, the Mitsuba variant chosen, and what is missing",
    "sweep": "measure the speed–accuracy trade of every engine's quality settings",
    "stability": "run the numerical-stability suite at extreme scales, distances and angles",
    "bench": "run the intersection-throughput benchmarks (pytest-benchmark) and the CI gate",
    "selftest": "plant known engine-port bugs in copies of the harness; print the mutation score",
    "trace": "the reference's ray tree for one pixel, term by term, beside every engine's value there",
    "schema": "print a published JSON Schema (scene: the JSON input of a command engine)",
    "scenes": "print where the canonical scenes are and list them (name, file, size, description)",
    "import": "convert a scene file of another format (nff) into an rtbench TOML scene",
    "spd": "write one of Haines's Standard Procedural Databases (balls, gears, ...) as NFF",
}

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's default exit code is already 2; keep its message short
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; ``only`` = one verb: import just that verb's module (``rtbench render`` must start
    fast; the other verbs' modules import the sweep, the stability suite and the metric libraries)."""
    parser = _Parser(prog="rtbench", description="Validation and benchmark harness for ray tracers.")
    from harness.version import describe

    parser.add_argument("--version", action="version", version=f"rtbench {describe()}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    for verb, help_text in VERBS.items():
        if only is not None and verb != only:
            sub.add_parser(verb, help=help_text)
            continue
        module = _verb_module(verb)
        p = sub.add_parser(verb, help=help_text, description=(module.__doc__ or help_text).strip(),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        if verb in ENGINE_VERBS:
            add_engines_argument(p)
    return parser


def _verb_module(verb: str):
    import keyword

    name = verb.replace("-", "_")
    return importlib.import_module(f"harness.commands.{name}{'_' if keyword.iskeyword(name) else ''}")


def _fast_exit(rc: int) -> None:
    """End a finished ``rtbench render`` process now: interpreter teardown (numba's and OpenImageIO's thread
    pools, module finalisers) costs ≈0.25 s of a ≈1.2 s render here and does no useful work — every output
    file is already closed and renamed into place; only Python's own stream buffers remain, flushed here."""
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(rc)


def main(argv: list[str] | None = None) -> int:
    argv_is_process = argv is None  # called as the `rtbench` program, not from Python code or a test
    argv = sys.argv[1:] if argv is None else list(argv)
    verb = next((a for a in argv if not a.startswith("-")), None)
    if verb in ENGINE_VERBS:  # command engines are registered before parsing: defaults and --help name them
        from harness.commands.inputs import UsageError, activate_project, pre_parse

        try:
            activate_project(pre_parse(argv))
        except UsageError as exc:
            print(f"rtbench {verb}: {exc}", file=sys.stderr)
            return EXIT_USAGE
    parser = build_parser(only=verb if verb in VERBS else None)
    args = parser.parse_args(argv)
    if not args.verb:
        parser.print_help()
        return EXIT_USAGE
    try:
        rc = int(_verb_module(args.verb).run(args) or 0)
        if args.verb == "render" and argv_is_process:
            _fast_exit(rc)
        return rc
    except KeyboardInterrupt:
        print("rtbench: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # the last line of defence: a message, never a traceback
        from harness.errors import describe_exception

        print(f"rtbench {args.verb}: {describe_exception(exc)}", file=sys.stderr)
        return EXIT_USAGE if _is_input_error(exc) else EXIT_FAILED


def _is_input_error(exc: Exception) -> bool:
    from harness.scene import SceneError

    return isinstance(exc, SceneError | FileNotFoundError | ValueError)


if __name__ == "__main__":
    sys.exit(main())
