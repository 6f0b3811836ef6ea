"""The canonical triangulation of a polygon (issue 26): one ear clipping for every engine.

The algorithm lives in :mod:`reference_tracer.triangulate` (the reference tracer imports nothing from the
harness and packs smooth polygons with it); this is the harness's entry point, on a
:class:`~harness.scene.model.Polygon`. A polygon with ``normals`` is by definition these triangles (README
"Smooth patches"); POV-Ray's flat ``polygon`` needs none, Mitsuba's flat polygons have always been these.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from reference_tracer.triangulate import ear_clip

if TYPE_CHECKING:
    from harness.scene.model import Polygon


def triangulate(poly: Polygon) -> list[tuple[int, int, int]]:
    """Ear-clip a planar simple polygon; every triangle keeps the polygon's winding (its normal)."""
    return ear_clip(poly.vertices)
