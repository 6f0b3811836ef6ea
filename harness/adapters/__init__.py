"""Renderer adapters, one module per engine; :func:`get_adapter` maps a renderer name to its adapter."""

from __future__ import annotations

from harness.adapters.base import RendererAdapter

#: Renderer name → (module, class). Imported lazily: Mitsuba's import costs seconds and the CLI stays quick.
ADAPTERS: dict[str, tuple[str, str]] = {
    "reference": ("harness.adapters.reference", "ReferenceAdapter"),
    "povray": ("harness.adapters.povray", "PovRayAdapter"),
    "mitsuba": ("harness.adapters.mitsuba_lecture", "MitsubaLectureAdapter"),
    "mitsuba-physical": ("harness.adapters.mitsuba_physical", "MitsubaPhysicalAdapter"),
}

RENDERERS: tuple[str, ...] = tuple(ADAPTERS)


def get_adapter(name: str) -> RendererAdapter:
    """The adapter for renderer ``name`` (one of :data:`RENDERERS`)."""
    import importlib

    if name not in ADAPTERS:
        raise KeyError(f"unknown renderer {name!r}; expected one of: {', '.join(RENDERERS)}")
    module, cls = ADAPTERS[name]
    return getattr(importlib.import_module(module), cls)()
