"""rtbench harness: scene model, converters, renderer adapters, metrics, suite runner and report.

``harness.__version__`` is :func:`harness.version.version` (the source tree's pyproject.toml, else the installed
distribution's metadata), read on first use: ``rtbench render`` does not pay for it.
"""

from typing import Any


def __getattr__(name: str) -> Any:
    if name == "__version__":
        from harness.version import version

        return version()
    raise AttributeError(f"module 'harness' has no attribute {name!r}")
