"""The command that re-renders exactly one comparison cell, and the cell's worst pixel.

A failed or expected-deviation cell must say how to reproduce it: :func:`reproduce_command` writes
``rtbench compare SCENE.toml --renderers R --force`` followed by every ``rtbench compare`` option of the run
that changed the render of that cell, each only when it differs from the option's default:

=====================  ==================================  ==================================================
option                 from                                why it changes the render
=====================  ==================================  ==================================================
``--size-scale F``     ``SuiteOptions.size_scale``         the image size (every pixel moves)
``--timeout S``        ``SuiteOptions.timeout_s``          whether a slow render finishes or errors
``--adapter R=M:C``    ``SuiteOptions.adapters``           which engine code renders (the reference's and R's)
=====================  ==================================  ==================================================

The render settings that ``rtbench compare`` does not expose (precision ``float64``, the scene's own
``samples`` and ``max_depth``, seed 0) are fixed by the suite, so they need no option; :data:`FIXED_SETTINGS`
lists them and :func:`reproduce_command` refuses a settings dict that differs from them (a command that
cannot reproduce the cell must not be printed as if it did).

The worst pixel (:func:`worst_pixel`) is the first non-finite pixel when there is one, else the pixel of
``max_abs`` (``[x, y]``, x = column, y = row, 0 = top).
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping
from typing import Any

#: ``rtbench compare`` defaults of the options that change a render (see the module table).
DEFAULT_SIZE_SCALE = 1.0
DEFAULT_TIMEOUT_S = 600.0
#: Render settings the compare suite fixes (no command-line option changes them).
FIXED_SETTINGS: dict[str, Any] = {"precision": "float64", "samples": None, "max_depth": None, "spp": None,
                                  "seed": 0}


def reproduce_command(scene_file: str, renderer: str, *, size_scale: float = DEFAULT_SIZE_SCALE,
                      timeout_s: float = DEFAULT_TIMEOUT_S, adapters: Mapping[str, str] | None = None,
                      settings: Mapping[str, Any] | None = None) -> str:
    """The shell command (quoted for a POSIX shell) that re-renders exactly the cell ``scene × renderer``."""
    for key, fixed in FIXED_SETTINGS.items():
        if settings is not None and key in settings and settings[key] != fixed:
            raise ValueError(f"settings.{key} = {settings[key]!r} has no rtbench compare option "
                             f"(compare renders with {fixed!r}); the cell cannot be reproduced by a command")
    argv = ["rtbench", "compare", scene_file, "--renderers", renderer, "--force"]
    if size_scale != DEFAULT_SIZE_SCALE:
        argv += ["--size-scale", f"{size_scale:g}"]
    if timeout_s != DEFAULT_TIMEOUT_S:
        argv += ["--timeout", f"{timeout_s:g}"]
    from harness import engines

    project = engines.project_file() if renderer in engines.project_engines() else None
    if project:  # a command engine: the project file that declares it
        argv += ["--engines", project]
    for name in (engines.lecture_truth(), renderer):
        target = (adapters or {}).get(name)
        if target:
            argv += ["--adapter", f"{name}={target}"]
    return shlex.join(argv)


def worst_pixel(metrics: Mapping[str, Any] | None) -> list[int] | None:
    """``[x, y]`` of the cell's worst pixel: the first non-finite one, else ``max_abs_pixel``; None without
    metrics."""
    if not metrics:
        return None
    pix = metrics.get("nonfinite_pixel") or metrics.get("max_abs_pixel")
    return [int(pix[0]), int(pix[1])] if pix else None
