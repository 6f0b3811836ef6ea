"""Turning exceptions into the one-line messages users see (file, field, what was expected)."""

from __future__ import annotations

import os


def describe_exception(exc: BaseException) -> str:
    """A user-facing description of ``exc``: SceneError lists its field errors; others give type and message.

    Set ``RTBENCH_DEBUG=1`` to get the traceback as well (for developers).
    """
    from harness.scene import SceneError

    if os.environ.get("RTBENCH_DEBUG"):
        import traceback

        traceback.print_exception(exc)
    if isinstance(exc, SceneError):
        return "\n".join(str(e) for e in exc.errors)
    if isinstance(exc, FileNotFoundError) and exc.filename:
        return f"{exc.filename}: file not found"
    text = str(exc) or exc.__class__.__name__
    return f"{exc.__class__.__name__}: {text}" if not isinstance(exc, OSError | ValueError) else text
