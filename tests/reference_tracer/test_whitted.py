"""The lecture model end to end: hand-computed pixels, ray counts, transparent shadows, TIR, precisions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rt_scenes import material, plane, polygon, scene, sphere, three_spheres

import reference_tracer as rt


def centre(img: np.ndarray) -> np.ndarray:
    h, w, _ = img.shape
    assert h % 2 == 1 and w % 2 == 1
    return img[h // 2, w // 2].astype(np.float64)


def test_centre_pixel_of_lit_sphere_matches_the_formula_by_hand() -> None:
    """Camera on +z looks at a unit sphere: the centre ray hits p = (0, 0, 1) with N = V = (0, 0, 1).

    Light 1 at p + (3, 0, 4): L = (0.6, 0, 0.8), d = 5, f_att = 1/(1 + 0.1·5 + 0.01·25) = 1/1.75.
    Light 2 behind the sphere (N·L < 0): adds nothing. Light 3 above, blocked by an opaque occluder: S = 0.
    """
    od = np.array([0.9, 0.5, 0.2])
    ka, kd, ks, n = 0.2, 0.6, 0.5, 20.0
    ia = np.array([0.3, 0.2, 0.1])
    ip1 = np.array([1.0, 0.9, 0.8])
    mats = {"m": material(tuple(od), ka=ka, kd=kd, ks=ks, n=n, kr=0.0), "o": material((1.0, 1.0, 1.0))}
    objs = [sphere((0.0, 0.0, 0.0), 1.0, "m"), sphere((0.0, 4.0, 1.0), 0.5, "o")]
    lights = [{"position": (3.0, 0.0, 5.0), "intensity": tuple(ip1), "attenuation": (1.0, 0.1, 0.01)},
              {"position": (0.0, 0.0, -6.0), "intensity": (5.0, 5.0, 5.0)},
              {"position": (0.0, 8.0, 1.0), "intensity": (5.0, 5.0, 5.0)}]
    sc = scene(objs, mats, lights, eye=(0.0, 0.0, 5.0), width=31, height=21, ambient=tuple(ia))
    nl = 0.8
    h = np.array([0.6, 0.0, 1.8]) / np.linalg.norm([0.6, 0.0, 1.8])
    nh = h[2]
    expected = ia * ka * od + (1 / 1.75) * ip1 * (kd * od * nl + ks * nh**n)
    res = rt.render(sc)
    np.testing.assert_allclose(centre(res.image), expected, rtol=1e-12)
    res32 = rt.render(sc, precision="float32")
    assert res32.image.dtype == np.float32
    np.testing.assert_allclose(centre(res32.image), expected, rtol=2e-5)


def test_mirror_adds_kr_times_background_and_depth_limits() -> None:
    """A mirror sphere's centre ray reflects straight back to the camera side and misses: + kr·background."""
    bg = np.array([0.2, 0.4, 0.6])
    od = np.array([0.5, 0.5, 0.5])
    mats = {"m": material(tuple(od), ka=1.0, kd=0.0, ks=0.0, kr=0.7)}
    sc = scene([sphere((0.0, 0.0, 0.0), 1.0, "m")], mats, [], width=11, height=11, ambient=(0.1, 0.1, 0.1),
               background=tuple(bg), max_depth=2)
    res = rt.render(sc)
    np.testing.assert_allclose(centre(res.image), 0.1 * od + 0.7 * bg, rtol=1e-14)
    # Corner pixels miss: background.
    np.testing.assert_allclose(res.image[0, 0], bg)
    one = rt.render(sc, max_depth=1)
    np.testing.assert_allclose(centre(one.image), 0.1 * od, rtol=1e-14)
    assert one.rays["reflected"] == 0


def test_ray_counts() -> None:
    sc = three_spheres(width=24, height=18)
    res = rt.render(sc)
    r = res.rays
    assert r["primary"] == 24 * 18
    assert r["reflected"] > 0 and r["refracted"] > 0 and r["shadow"] > 0
    assert r["total"] == r["primary"] + r["shadow"] + r["reflected"] + r["refracted"]
    assert rt.render(sc, samples=2).rays["primary"] == 4 * 24 * 18
    # max_depth 1: primary + shadow only.
    r1 = rt.render(sc, max_depth=1).rays
    assert r1["reflected"] == 0 and r1["refracted"] == 0 and r1["total"] == r1["primary"] + r1["shadow"]
    # No glass: no refracted rays, and shadows are any-hit only.
    no_glass = dict(sc)
    no_glass["object"] = [o for o in sc["object"] if o["material"] != "glass"]
    res2 = rt.render(no_glass)
    assert res2.rays["refracted"] == 0 and res2.rays["reflected"] > 0
    assert not res2.info["transparent_shadows"] and res.info["transparent_shadows"]
    # No mirror either (the red sphere has ks > 0 but kr = 0; the floor kr = 0): no reflected rays.
    dull = dict(no_glass)
    dull["object"] = [o for o in no_glass["object"] if o["material"] != "mirror"]
    assert rt.render(dull).rays["reflected"] == 0


@pytest.mark.parametrize("kt", [0.6, 0.0])
def test_transparent_shadow_passes_kt_squared(kt: float) -> None:
    """The floor point under a glass sphere, light straight above: the shadow segment crosses the sphere
    twice, S = kt² (no tint, no refraction of the shadow ray); an opaque sphere gives S = 0."""
    od = np.array([0.7, 0.6, 0.5])
    mats = {"floor": material(tuple(od), ka=0.5, kd=0.8),
            "glass": material((0.2, 0.9, 0.2), ka=0.0, kd=0.0, ks=0.0, kt=kt, ior=1.5)}
    objs = [plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), "floor"), sphere((0.0, 2.0, 0.0), 0.5, "glass")]
    lights = [{"position": (0.0, 5.0, 0.0), "intensity": (1.0, 1.0, 1.0)}]
    sc = scene(objs, mats, lights, eye=(0.0, 1.0, 3.0), look_at=(0.0, 0.0, 0.0), width=9, height=9,
               ambient=(0.2, 0.2, 0.2), max_depth=1)
    res = rt.render(sc)
    expected = 0.2 * 0.5 * od + kt**2 * 0.8 * od * 1.0
    np.testing.assert_allclose(centre(res.image), expected, rtol=1e-12)


def test_total_internal_reflection_replaces_kr_and_kt_by_one_mirror_ray_of_weight_1() -> None:
    """Camera inside a glass sphere (r = 10, ior 1.5) at (0, 0, z0) looking along +x: the ray meets the
    surface with sin θ = z0/10. z0 = 9: sin θ·ior = 1.35 > 1, TIR (TEAM.md, POV-Ray 3.7): the kr·I_r and
    kt·I_t terms are replaced by ONE mirror ray of weight 1, I = local + 1·I_r; at max_depth 2 that ray returns
    the inner surface's local (ambient) shading. No separate kr ray is traced even though kr > 0.
    z0 = 3: it refracts out (kt·background) and the kr ray sees the inner wall (kr·local)."""
    od = np.array([0.4, 0.6, 0.8])
    bg = np.array([0.9, 0.1, 0.3])
    kt = 0.75
    for kr in (0.0, 0.2):
        mats = {"glass": material(tuple(od), ka=1.0, kd=0.0, ks=0.0, kr=kr, kt=kt, ior=1.5)}
        for z0, tir in ((9.0, True), (3.0, False)):
            sc = scene([sphere((0.0, 0.0, 0.0), 10.0, "glass")], mats, [], eye=(0.0, 0.0, z0),
                       look_at=(1.0, 0.0, z0), width=1, height=1, ambient=(0.5, 0.5, 0.5),
                       background=tuple(bg), max_depth=2)
            res = rt.render(sc)
            local = 0.5 * od
            expected = local + 1.0 * local if tir else local + kt * bg + kr * local
            np.testing.assert_allclose(res.image[0, 0], expected, rtol=1e-12, err_msg=f"kr={kr} z0={z0}")
            if tir:  # one mirror ray (counted as reflected, as POV-Ray does), no kr ray, no refracted ray
                assert res.rays["reflected"] == 1 and res.rays["refracted"] == 0
            else:
                assert res.rays["refracted"] == 1 and res.rays["reflected"] == (1 if kr > 0 else 0)
            res32 = rt.render(sc, precision="float32")
            np.testing.assert_allclose(res32.image[0, 0], expected, rtol=1e-5)


def test_refraction_through_glass_slab_shifts_but_keeps_direction() -> None:
    """A ray through a parallel glass slab (two polygons) exits parallel: it sees the same background and the
    slab only scales by kt per crossing."""
    bg = np.array([0.3, 0.3, 0.3])
    mats = {"glass": material((1.0, 1.0, 1.0), ka=0.0, kd=0.0, ks=0.0, kr=0.0, kt=0.5, ior=1.5)}
    sq = [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)]
    front = polygon([(x, y, 0.0) for x, y in sq], "glass")
    back = polygon([(x, y, -1.0) for x, y in sq[::-1]], "glass")
    sc = scene([front, back], mats, [], eye=(0.0, 0.0, 5.0), width=3, height=3, background=tuple(bg),
               ambient=(0.0, 0.0, 0.0), max_depth=3)
    res = rt.render(sc)
    np.testing.assert_allclose(res.image, np.broadcast_to(0.25 * bg, res.image.shape), rtol=1e-12)
    assert res.rays["refracted"] == 2 * 9


def test_float32_agrees_with_float64() -> None:
    """Tolerance: mean |Δ| < 1e-5 and 99.5 % of pixels within 1e-3 (the rest: silhouette or shadow-edge
    pixels where a float32 ray legitimately lands on the other side of an edge)."""
    sc = three_spheres(width=48, height=36)
    a = rt.render(sc).image
    b = rt.render(sc, precision="float32").image.astype(np.float64)
    diff = np.abs(a - b).max(axis=2)
    assert diff.mean() < 1e-5
    assert np.mean(diff > 1e-3) < 0.005


def test_bvh_and_brute_force_agree() -> None:
    rng = np.random.default_rng(3)
    mats = {"d": material((0.7, 0.3, 0.3), ks=0.3, kr=0.3), "g": material(ka=0.0, kd=0.0, kt=0.7, ior=1.3),
            "f": material((0.5, 0.5, 0.5))}
    objs = [sphere(tuple(rng.uniform(-3, 3, 3) * (1, 0.3, 1) + (0, 1, 0)), float(rng.uniform(0.1, 0.5)),
                   "g" if i % 4 == 0 else "d") for i in range(60)]
    objs += [polygon([(-1.0 + i, 0.5, -4.0), (-0.2 + i, 0.5, -4.0), (-0.6 + i, 1.8, -4.0)], "d") for i in range(3)]
    objs.append(plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), "f"))
    sc = scene(objs, mats, [{"position": (2.0, 6.0, 5.0)}, {"position": (-4.0, 3.0, 2.0)}], eye=(0.0, 3.0, 9.0),
               look_at=(0.0, 0.5, 0.0), width=40, height=30)
    a = rt.render(sc, accel="bvh")
    b = rt.render(sc, accel="none")
    assert a.info["bvh"] and not b.info["bvh"]
    np.testing.assert_array_equal(a.image, b.image)
    assert a.rays == b.rays
    assert rt.render(sc).info["bvh"]  # 63 bounded objects > threshold


def test_supersampling_is_the_mean_of_the_sub_pixel_grid() -> None:
    """samples = n equals rendering at nW × nH and box-filtering n × n blocks."""
    sc = three_spheres(width=12, height=9, max_depth=2)
    ss = rt.render(sc, samples=3).image
    big = dict(sc)
    big["camera"] = dict(sc["camera"], width=36, height=27, samples=1)
    full = rt.render(big).image
    boxed = full.reshape(9, 3, 12, 3, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(ss, boxed, rtol=1e-9, atol=1e-12)


def test_threads_do_not_change_the_image() -> None:
    """Rows are interleaved over the threads (render_rows(first=t, step=n)): every row is rendered exactly once
    whatever the thread count, also with fewer rows than threads."""
    sc = three_spheres(width=24, height=17)
    one, two = rt.render(sc, threads=1), rt.render(sc, threads=2)
    np.testing.assert_array_equal(one.image, two.image)
    assert one.rays == two.rays and one.rays["primary"] == 24 * 17
    flat = three_spheres(width=5, height=1)
    np.testing.assert_array_equal(rt.render(flat, threads=1).image, rt.render(flat, threads=2).image)


def test_options_are_validated() -> None:
    sc = three_spheres(width=4, height=3)
    for kw in ({"precision": "float16"}, {"quadratic": "x"}, {"offset": "none"}, {"accel": "kd"}):
        with pytest.raises(ValueError):
            rt.render(sc, **kw)
    res = rt.render(sc, quadratic="textbook", offset="fixed")
    assert res.image.shape == (3, 4, 3) and math.isfinite(float(res.image.sum()))
    assert set(res.timing) == {"render_s", "compile_s", "pack_s"}


def _attenuated_mirror_scene(ray_attenuation: list[float] | None, back_plane: bool = True) -> dict:
    """Eye at z = 5 looks at a mirror plane z = 0 (ka 0.2, kr 0.5); behind the eye a purely ambient plane
    z = 8 facing −z (ka 1, colour ``BACK``) that primary rays never see. Ambient 0.5, no lights, depth 2."""
    mats = {"mirror": material((1.0, 1.0, 1.0), ka=0.2, kd=0.0, ks=0.0, kr=0.5),
            "back": material(BACK, ka=1.0, kd=0.0, ks=0.0, kr=0.0)}
    objs = [plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "mirror")]
    if back_plane:
        objs.append(plane((0.0, 0.0, 8.0), (0.0, 0.0, -1.0), "back"))
    sc = scene(objs, mats, [], eye=(0.0, 0.0, 5.0), width=5, height=3, fov=40.0, ambient=(0.5, 0.5, 0.5),
               background=(0.2, 0.4, 0.6), max_depth=2)
    if ray_attenuation is not None:
        sc["scene"]["ray_attenuation"] = ray_attenuation
    return sc


BACK = (0.3, 0.6, 0.9)


@pytest.mark.parametrize("precision,rtol", [("float64", 1e-12), ("float32", 2e-6)])
def test_ray_attenuation_weights_the_reflected_ray_by_its_segment_length(precision: str, rtol: float) -> None:
    """``[scene] ray_attenuation = [1, 0.1, 0.02]``, by hand at two pixels.

    The primary ray (direction (x, y, −1)/|·|, x, y from the camera convention) hits the mirror after
    5·√(x²+y²+1), unattenuated: local 0.2·0.5. The mirror ray travels z = 0 → 8: d = 8·√(x²+y²+1), and
    returns the back plane's ambient 0.5·BACK weighted by kr·w(d), w(d) = min(1, 1/(1 + 0.1 d + 0.02 d²)).
    Centre pixel (2, 1): d = 8, w = 1/3.08. Corner pixel (0, 0): x = −0.6·tan20°·5/3, y = (2/3)·tan20°."""
    c = (1.0, 0.1, 0.02)
    img = rt.render(_attenuated_mirror_scene(list(c)), precision=precision).image.astype(np.float64)
    tan = math.tan(math.radians(20.0))
    for px, py in ((2, 1), (0, 0)):
        x = (2 * (px + 0.5) / 5 - 1) * tan * 5 / 3
        y = (1 - 2 * (py + 0.5) / 3) * tan
        d = 8.0 * math.sqrt(x * x + y * y + 1.0)
        w = min(1.0, 1.0 / (c[0] + c[1] * d + c[2] * d * d))
        expected = 0.2 * 0.5 + 0.5 * w * 0.5 * np.array(BACK)
        np.testing.assert_allclose(img[py, px], expected, rtol=rtol)
    assert 1 / 3.08 == pytest.approx(min(1.0, 1.0 / (1 + 0.1 * 8 + 0.02 * 64)))


def test_ray_attenuation_off_and_neutral_and_misses() -> None:
    """Off (no key) and [1, 0, 0] render the same image bit for bit; a secondary miss is at d = ∞: w = 0 when
    c2 or c3 > 0, min(1, 1/c1) otherwise; a primary miss is never attenuated."""
    off = rt.render(_attenuated_mirror_scene(None)).image
    neutral = rt.render(_attenuated_mirror_scene([1.0, 0.0, 0.0])).image
    assert np.array_equal(off, neutral)
    bg = np.array([0.2, 0.4, 0.6])
    far = rt.render(_attenuated_mirror_scene([1.0, 0.1, 0.0], back_plane=False)).image
    np.testing.assert_allclose(far[1, 2], [0.1, 0.1, 0.1], rtol=1e-14)  # 0.2·0.5 + 0.5·0·bg
    half = rt.render(_attenuated_mirror_scene([2.0, 0.0, 0.0], back_plane=False)).image
    np.testing.assert_allclose(half[1, 2], 0.1 + 0.5 * 0.5 * bg, rtol=1e-14)
    mats = {"m": material((0.5, 0.5, 0.5), ka=1.0, kd=0.0, ks=0.0, kr=0.7)}
    sc = scene([sphere((0.0, 0.0, 0.0), 1.0, "m")], mats, [], width=11, height=11, ambient=(0.1, 0.1, 0.1),
               background=tuple(bg), max_depth=2)
    sc["scene"]["ray_attenuation"] = [1.0, 1.0, 0.0]
    img = rt.render(sc).image
    np.testing.assert_allclose(img[0, 0], bg)  # the corner's primary ray misses: background, unweighted
    np.testing.assert_allclose(centre(img), 0.1 * 0.5 * np.ones(3), rtol=1e-14)  # its mirror ray misses: w = 0
