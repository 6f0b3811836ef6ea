"""The pixel trace (reference_tracer/pixel_trace.py) equals the render kernel's pixel, and its tree is the formula.

Every canonical scene at 64×48: 200 pixels drawn with a fixed seed, plus the corners, the centre, the pixels
of largest local contrast (silhouettes and shadow edges, where offsets and grazing rays matter) and the worst
pixel of the float32 reference against the float64 one (where the arithmetic matters most; the worst pixels of
a compare run's failed cells are traced by tests/harness/commands/test_trace.py); each trace must equal
``reference_tracer.render``'s pixel to 1e-12 (in practice: bit for bit). The scenes' glass, mirrors,
shadows, total internal reflection and ray attenuation must be among the traced trees (checked, not hoped).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rt_scenes import material, scene, sphere, three_spheres

import reference_tracer as rt
from harness.scene import load_scene
from reference_tracer import vecmath
from reference_tracer.pixel_trace import RayNode, plain, trace_pixel

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
W, H = 64, 48
N_RANDOM = 200
TOL = 1e-12
#: float32 traces: a few ulps (today they are bit for bit; a render kernel that sums in another order may
#: differ by rounding, and that is no disagreement about the lecture model).
TOL32 = {"rtol": 1e-6, "atol": 1e-7}


def assert_same_pixel(traced: Any, kernel: np.ndarray, msg: str = "") -> None:
    """The traced pixel equals the kernel's: ≤ 1e-12 in float64, a few ulps in float32."""
    value = np.asarray(traced)
    assert value.dtype == kernel.dtype, msg
    if kernel.dtype == np.float64:
        np.testing.assert_allclose(value, kernel, rtol=0, atol=TOL, err_msg=msg)
    else:
        np.testing.assert_allclose(value, kernel, err_msg=msg, **TOL32)

#: What the traced pixels of a scene must show, beyond what its materials imply (see :func:`_implied`).
EXPECTED_EXTRA = {
    "hard-shadows": {"blocked"},
    "transparent-shadow": {"blocked", "partial-shadow"},
    "glass-sphere": {"partial-shadow"},
    "cornell-box": {"blocked"},
    "whitted-1980": {"blocked", "partial-shadow"},
    "total-internal-reflection": {"tir"},
    "tir-reflective-prism": {"tir"},
}


def _implied(sc: dict[str, Any]) -> set[str]:
    """Ray kinds the scene's used materials imply once it has secondary rays."""
    if sc["scene"].get("max_depth", 4) < 2:
        return set()
    used = [sc["material"][o["material"]] for o in sc["object"]]
    out = set()
    if any(m.get("kr", m.get("ks", 0.0)) > 0 for m in used):
        out.add("reflected")
    if any(m.get("kt", 0.0) > 0 for m in used):
        out.add("refracted")
    if sc["scene"].get("ray_attenuation") is not None:
        out.add("ray-attenuation")
    return out


def _rays(node: RayNode) -> Iterator[RayNode]:
    yield node
    for c in node.children:
        yield from _rays(c)


def _features(trace: Any) -> set[str]:
    out: set[str] = set()
    for s in trace.samples:
        for n in _rays(s.root):
            out.add(n.kind)
            if n.attenuation is not None:
                out.add("ray-attenuation")
            for li in n.lights:
                if li.blocked:
                    out.add("blocked")
                elif li.s is not None and 0 < li.s < 1:
                    out.add("partial-shadow")
    return out


def _check_blockers(trace: Any) -> None:
    """The listed crossings of each shadow segment give the kernel's S (Π kt; opaque: none ⇔ lit)."""
    for s in trace.samples:
        for n in _rays(s.root):
            for li in n.lights:
                if li.s is None:
                    continue
                prod = math.prod(float(b.kt) for b in li.blockers)
                assert prod == pytest.approx(float(li.s), rel=TOL, abs=0.0), (n, li)


def _pixels(image: np.ndarray, image32: np.ndarray) -> list[tuple[int, int]]:
    """The deterministic pixel set: seeded random, corners, centre, the 8 of largest local contrast, the worst
    of ``image32`` against ``image``."""
    h, w, _ = image.shape
    rng = np.random.default_rng(14)
    picks = [(int(i % w), int(i // w)) for i in rng.choice(w * h, N_RANDOM, replace=False)]
    picks += [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1), (w // 2, h // 2)]
    lum = image.astype(np.float64).sum(axis=2)
    contrast = np.zeros_like(lum)
    contrast[:, 1:] = np.abs(np.diff(lum, axis=1))
    contrast[1:, :] = np.maximum(contrast[1:, :], np.abs(np.diff(lum, axis=0)))
    for i in np.argsort(contrast, axis=None)[::-1][:8]:
        picks.append((int(i % w), int(i // w)))
    picks.append(_worst(image, image32))
    return list(dict.fromkeys(picks))


def _worst(image: np.ndarray, other: np.ndarray) -> tuple[int, int]:
    """The pixel (x, y) of largest |other − image|."""
    i = int(np.argmax(np.abs(other.astype(np.float64) - image).max(axis=2)))
    return i % image.shape[1], i // image.shape[1]


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_trace_equals_the_kernel_pixel_on_every_canonical_scene(path: Path) -> None:
    sc = load_scene(path).with_camera(width=W, height=H).to_dict()
    image = rt.render(sc).image
    image32 = rt.render(sc, precision="float32").image
    pixels = _pixels(image, image32)
    x32, y32 = _worst(image, image32)  # the float32 cell's worst pixel, traced in float32 too
    assert_same_pixel(trace_pixel(sc, x32, y32, precision="float32").value, image32[y32, x32], path.stem)
    assert len(pixels) >= N_RANDOM
    seen: set[str] = set()
    for x, y in pixels:
        tr = trace_pixel(sc, x, y)
        assert np.max(np.abs(np.asarray(tr.value, np.float64) - image[y, x])) <= TOL, (path.stem, x, y)
        _check_blockers(tr)
        seen |= _features(tr)
    expected = _implied(sc) | EXPECTED_EXTRA.get(path.stem, set())
    assert expected <= seen, f"{path.stem}: the traced pixels never show {sorted(expected - seen)}"


@pytest.mark.parametrize("options", [
    {"quadratic": "textbook"}, {"offset": "fixed"}, {"offset": "fixed", "fixed_epsilon": 1e-3}, {"samples": 2},
    {"max_depth": 2}, {"accel": "bvh"}, {"precision": "float32"},
    {"precision": "float32", "offset": "fixed", "samples": 2}], ids=str)
def test_trace_equals_the_kernel_with_every_render_option(options: dict[str, Any]) -> None:
    """Precision, quadratic, offset strategy, samples (each sub-pixel ray traced), depth, BVH."""
    sc = three_spheres(16, 12)
    image = rt.render(sc, **options).image
    for y in range(12):
        for x in range(16):
            tr = trace_pixel(sc, x, y, **options)
            assert_same_pixel(tr.value, image[y, x], f"{options} ({x}, {y})")
            assert len(tr.samples) == options.get("samples", 1) ** 2


def test_the_tree_reads_like_the_formula_by_hand() -> None:
    """The centre ray of test_whitted's hand-computed pixel: p = (0, 0, 1), N = V = (0, 0, 1).

    Light 0 at p + (3, 0, 4): N·L = 0.8, d = 5, f_att = 1/(1 + 0.1·5 + 0.01·25) = 1/1.75; light 1 behind the
    sphere (N·L < 0) adds nothing; light 2 (N·L = 1/√5) is blocked by the opaque sphere object[1]: S = 0."""
    od = np.array([0.9, 0.5, 0.2])
    ka, kd, ks, n = 0.2, 0.6, 0.5, 20.0
    ia = np.array([0.3, 0.2, 0.1])
    ip1 = np.array([1.0, 0.9, 0.8])
    mats = {"m": material(tuple(od), ka=ka, kd=kd, ks=ks, n=n, kr=0.0), "o": material((1.0, 1.0, 1.0))}
    objs = [sphere((0.0, 0.0, 0.0), 1.0, "m"), sphere((0.0, 4.0, 3.0), 0.5, "o")]
    lights = [{"position": (3.0, 0.0, 5.0), "intensity": tuple(ip1), "attenuation": (1.0, 0.1, 0.01)},
              {"position": (0.0, 0.0, -6.0), "intensity": (5.0, 5.0, 5.0)},
              {"position": (0.0, 8.0, 5.0), "intensity": (5.0, 5.0, 5.0)}]
    sc = scene(objs, mats, lights, eye=(0.0, 0.0, 5.0), width=31, height=21, ambient=tuple(ia))
    np.testing.assert_allclose(rt.render(sc).image[10, 15], trace_pixel(sc, 15, 10).value, rtol=0)
    tr = trace_pixel(sc, 15, 10)
    root = tr.samples[0].root
    assert root.kind == "primary" and root.generation == 1 and root.children == []
    hit = root.hit
    assert hit is not None and hit.object == 0 and hit.kind == "sphere" and hit.material == "m"
    assert hit.entering and hit.t == pytest.approx(4.0, rel=1e-12)
    np.testing.assert_allclose(hit.point, (0, 0, 1), atol=1e-12)
    np.testing.assert_allclose(hit.n_shading, (0, 0, 1), atol=1e-12)
    l0, l1, l2 = root.lights
    h = np.array([0.6, 0.0, 1.8]) / np.linalg.norm([0.6, 0.0, 1.8])
    assert l0.n_dot_l == pytest.approx(0.8, rel=1e-12) and l0.distance == pytest.approx(5.0, rel=1e-12)
    assert l0.f_att == pytest.approx(1 / 1.75, rel=1e-12) and l0.s == 1.0 and l0.blockers == []
    assert l0.n_dot_h == pytest.approx(h[2], rel=1e-12)
    assert l0.diffuse == pytest.approx(kd * 0.8, rel=1e-12) and l0.specular == pytest.approx(ks * h[2] ** n, rel=1e-12)
    assert l1.skipped == "N·L ≤ 0" and l1.contribution is None
    assert l2.n_dot_l == pytest.approx(1 / math.sqrt(5), rel=1e-12)
    assert l2.blocked and l2.s == 0.0
    assert [(b.object, b.entering, b.kt) for b in l2.blockers] == [(1, True, 0.0), (1, False, 0.0)]
    assert l2.blockers[0].t < l2.blockers[1].t
    expected = ia * ka * od + (1 / 1.75) * ip1 * (kd * od * 0.8 + ks * h[2] ** n)
    np.testing.assert_allclose(tr.value, expected, rtol=1e-12)
    np.testing.assert_allclose(root.radiance, expected, rtol=1e-12)
    assert tr.rays == {"primary": 1, "shadow": 2, "reflected": 0, "refracted": 0, "total": 3}
    doc = tr.to_dict()
    assert doc["samples"][0]["root"]["lights"][2]["blockers"][0]["object"] == 1


def test_tree_terms_add_up_to_the_pixel() -> None:
    """I = local + kr·I_r + kt·I_t at every ray, the children's terms weighted by their k."""
    sc = three_spheres(16, 12)
    for x, y in [(8, 6), (10, 5), (4, 8), (12, 9)]:
        tr = trace_pixel(sc, x, y)
        root = tr.samples[0].root
        np.testing.assert_allclose(root.radiance, tr.value, rtol=1e-12, atol=1e-15)
        for node in _rays(root):
            for c in node.children:
                k = {"reflected": "kr", "refracted": "kt", "tir": "1"}[c.kind]
                assert k == "1" or c.k > 0
                np.testing.assert_allclose(c.weight, node.weight * c.k, rtol=1e-15)


def test_plain_helpers_keep_the_working_precision() -> None:
    """``plain`` runs the helpers as numba types them: float32 in, float32 out (sqrt included)."""
    length = plain(vecmath.length)
    v32 = (np.float32(3.0), np.float32(4.0), np.float32(0.0))
    assert type(length(v32)) is np.float32 and length(v32) == 5
    assert type(plain(vecmath.normalize)(v32)[0]) is np.float32


def test_bad_pixel_is_refused() -> None:
    with pytest.raises(ValueError, match="outside the 16×12 image"):
        trace_pixel(three_spheres(16, 12), 16, 0)
