"""The scene value bounds: the largest image, samples and depth, and the limits on values.

Upper bounds (so that a valid scene renders to a finite image in every engine, POV-Ray's half-float EXR with
its maximum 65 504 included): every coordinate, direction and radius |x| ≤ :data:`MAX_COORDINATE` (1e9),
every radiometric or material number ≤ :data:`MAX_SCALAR` (1e6), and the lecture model's largest possible
radiance (:func:`radiance_bound`, from background, ambient, light intensities, the used materials and
``max_depth``) ≤ :data:`MAX_RADIANCE` (1e4).
"""

from __future__ import annotations

from harness.scene.model import Scene

MAX_IMAGE_SIDE = 16384
MAX_SAMPLES = 64
MAX_DEPTH = 32

# Upper bounds that keep every engine's image finite. A scene that validates must not render to ±inf or NaN in
# any engine: the tightest store is POV-Ray's half-float EXR (largest finite value 65 504); the float32 engines
# (reference in float32, Mitsuba) overflow only at 3.4e38.
#: Largest |coordinate| of any point, direction or radius (scene units). The stability families reach 1e8
#: (coverage-far, sphere at D = 1e8) and 1e6·(eye offset) for the scale sweep; a squared distance then stays
#: ≤ (2·√3·1e9)² ≈ 1.2e19, 19 orders of magnitude below float32's 3.4e38, so no intersection test overflows.
MAX_COORDINATE = 1e9
#: Largest value of any single radiometric or material number (colours, intensities, ambient, background,
#: ka, kd, ks, kr, n, ior, attenuation). It keeps each value finite after the float32 conversion and keeps a
#: product of three of them (≤ 1e18) finite, so an unused huge coefficient cannot become inf·0 = NaN.
MAX_SCALAR = 1e6
#: Largest radiance the lecture model may reach in the scene (:func:`radiance_bound`). 1e4 is 6.5× below the
#: half-float maximum 65 504 of POV-Ray's EXR, so rounding in any engine's accumulation cannot approach it.
MAX_RADIANCE = 1e4


def radiance_bound(scene: Scene) -> tuple[float, str]:
    """An upper bound of every pixel's radiance (any channel) under the lecture model, and where it is reached.

    With N·L, N·H, S_i and f_att all ≤ 1, a hit on material m returns at most
    ``local_m = max(I_a)·ka·max(O_d) + Σ_i max(I_p,i)·(kd·max(O_d) + ks)`` plus ``w_m·G`` for the secondary
    rays, where ``G`` bounds the next generation and ``w_m = kr + kt`` (``max(kr + kt, 1)`` when ``kt > 0``:
    total internal reflection replaces both terms by one mirror ray of weight 1). A miss returns
    ``B = max(background)``. Generation 1 (local only): ``G_1 = max(B, max_m local_m)``; then
    ``G_d = max(B, max_m (local_m + w_m·G_{d−1}))`` up to ``max_depth``. Box filtering cannot exceed it.
    """
    amb = max(scene.ambient)
    light_sum = sum(max(li.intensity) for li in scene.lights)
    mats = scene.used_materials()
    local = {m.name: amb * m.ka * max(m.color) + light_sum * (m.kd * max(m.color) + m.ks) for m in mats}
    weight = {m.name: (max(m.kr + m.kt, 1.0) if m.kt > 0 else m.kr) for m in mats}
    g, where = max(scene.background), "scene.background"
    for depth in range(1, scene.max_depth + 1):
        best, best_where = max(scene.background), "scene.background"
        for m in mats:
            v = local[m.name] + (weight[m.name] * g if depth > 1 else 0.0)
            if v > best:
                best, best_where = v, f"material.{m.name} after {depth} generation{'s' if depth > 1 else ''}"
        g, where = best, best_where
    return g, where
