"""The object-ID conversion check: every engine renders a flat-colour scene version through its normal path.

:func:`object_id_scene` gives each object its own material (``ka = 1``, ``kd = ks = kr = kt = 0``, colour = a
unique id colour), ``ambient = 1``, no lights, ``max_depth = 1``, one sample per pixel and a black background,
so the rendered pixel colour *is* the id of the object seen there. :func:`object_id_masks` turns an image back
into object indices (nearest id colour; -1 for the background) and :func:`compare_masks` counts the pixels
where two masks disagree, ignoring silhouette pixels (pixels with a differently-labelled 8-neighbour in
either mask, where sub-pixel differences between engines legitimately flip a label). A non-zero count on an
asymmetric, non-square scene means a handedness, field-of-view, aspect or orientation mistake in a converter.

A mesh is one object (one id). :func:`triangle_id_scene` adds the per-triangle pass: every triangle of each
mesh of at most :data:`PER_TRIANGLE_MAX` triangles gets its own id, through the engine's real per-triangle
material path (``triangle_materials``: POV-Ray's ``mesh2`` ``texture_list``, Mitsuba's per-material
sub-meshes), so a permuted, shifted or mis-mirrored index or vertex inside a mesh shows as wrong labels.
(Winding does not: flat ambient colour does not depend on the normal's sign. In the lecture model the
winding reaches the image only through refraction, entering vs leaving; the glass-mesh canonical scene
judges that.)
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from harness.scene import Material, Mesh, Scene

BACKGROUND = (0.0, 0.0, 0.0)
#: Meshes up to this many triangles get one id per triangle in :func:`triangle_id_scene` (issue 16: ≤ 256).
#: 256 triangles + the other objects need a 7-level RGB grid (342 colours, 1/6 apart): still far from any
#: engine's colour error, so the nearest-colour labelling is exact off silhouettes.
PER_TRIANGLE_MAX = 256


def id_colours(count: int) -> list[tuple[float, float, float]]:
    """``count`` distinct, non-black colours on a regular RGB grid (as coarse as possible: well separated)."""
    levels = 2
    while levels ** 3 - 1 < count:
        levels += 1
    steps = [i / (levels - 1) for i in range(levels)]
    grid = [c for c in itertools.product(steps, repeat=3) if c != BACKGROUND]
    # spread consecutive ids over the grid (neighbouring objects get clearly different colours)
    stride = _coprime_stride(len(grid))
    return [grid[(i * stride) % len(grid)] for i in range(count)]


def _coprime_stride(n: int) -> int:
    import math

    for s in range(max(1, n // 2 - 1), 0, -1):
        if math.gcd(s, n) == 1:
            return s
    return 1


def object_id_scene(scene: Scene) -> Scene:
    """The flat-colour id scene of ``scene``: object ``i`` gets material ``id<i>`` of ``id_colours()[i]``."""
    objects = tuple(replace(obj, material=f"id{i}", **({"triangle_materials": None} if isinstance(obj, Mesh)
                                                       else {}))
                    for i, obj in enumerate(scene.objects))
    return _flat(scene, objects, len(scene.objects))


def triangle_labels(scene: Scene, max_triangles: int = PER_TRIANGLE_MAX) -> list[tuple[int, int]]:
    """Label ``l`` of :func:`triangle_id_scene` → (object index, triangle index; -1 for a whole object)."""
    out: list[tuple[int, int]] = []
    for k, obj in enumerate(scene.objects):
        if isinstance(obj, Mesh) and obj.geometry.triangle_count <= max_triangles:
            out += [(k, j) for j in range(obj.geometry.triangle_count)]
        else:
            out.append((k, -1))
    return out


def triangle_id_scene(scene: Scene, max_triangles: int = PER_TRIANGLE_MAX) -> Scene:
    """The per-triangle id scene (module doc): labels by :func:`triangle_labels`, material ``id<label>``."""
    labels = triangle_labels(scene, max_triangles)
    first = {}
    for lab, (k, _j) in enumerate(labels):
        first.setdefault(k, lab)
    objects = []
    for k, obj in enumerate(scene.objects):
        lab = first[k]
        if isinstance(obj, Mesh) and obj.geometry.triangle_count <= max_triangles:
            names = tuple(f"id{lab + j}" for j in range(obj.geometry.triangle_count))
            objects.append(replace(obj, material=names[0], triangle_materials=names))
        else:
            objects.append(replace(obj, material=f"id{lab}", **({"triangle_materials": None}
                                                                if isinstance(obj, Mesh) else {})))
    return _flat(scene, tuple(objects), len(labels))


def _flat(scene: Scene, objects: tuple, count: int) -> Scene:
    colours = id_colours(count)
    materials = {f"id{i}": Material(name=f"id{i}", color=colours[i], ka=1.0, kd=0.0, ks=0.0, n=1.0, kr=0.0,
                                    kt=0.0, ior=1.0) for i in range(count)}
    return replace(scene, name=f"{scene.name}-object-id"[:200], description="object-id check",
                   materials=materials, objects=objects, lights=(), max_depth=1, ambient=(1.0, 1.0, 1.0),
                   background=BACKGROUND, camera=replace(scene.camera, samples=1), thresholds={})


def object_id_masks(image: np.ndarray, scene: Scene, count: int | None = None) -> np.ndarray:
    """Object index per pixel (``-1`` = background) of an image rendered from ``object_id_scene(scene)``
    (``scene`` may be the original or the id scene: only its object count is used); ``count`` = the number of
    labels instead (``len(triangle_labels(scene))`` for :func:`triangle_id_scene`)."""
    palette = np.array([BACKGROUND, *id_colours(len(scene.objects) if count is None else count)],
                       dtype=np.float64)
    img = np.asarray(image, dtype=np.float64)[..., :3]
    d2 = ((img[:, :, None, :] - palette[None, None, :, :]) ** 2).sum(axis=-1)
    return d2.argmin(axis=-1).astype(np.int32) - 1


def silhouette(mask: np.ndarray) -> np.ndarray:
    """Pixels that have an 8-neighbour with a different label."""
    m = np.asarray(mask)
    edge = np.zeros(m.shape, dtype=bool)
    h, w = m.shape
    for dy, dx in itertools.product((-1, 0, 1), repeat=2):
        if dy == 0 and dx == 0:
            continue
        ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
        xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
        diff = m[ys, xs] != m[yd, xd]
        edge[ys, xs] |= diff
    return edge


def compare_masks(a: np.ndarray, b: np.ndarray) -> int:
    """Pixels where masks ``a`` and ``b`` disagree, excluding silhouette pixels of either mask."""
    a = np.asarray(a)
    b = np.asarray(b)
    if a.shape != b.shape:
        raise ValueError(f"mask shapes differ: {a.shape} vs {b.shape}")
    keep = ~(silhouette(a) | silhouette(b))
    return int(((a != b) & keep).sum())
