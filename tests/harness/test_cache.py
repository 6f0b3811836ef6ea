"""The render/metrics cache: what changes the key, round trips, atomic entries, ignoring torn ones."""

from __future__ import annotations

import json
import os

import numpy as np

from harness.cache import Cache, copy_atomic, engine_fingerprint, pair_key, render_key

S = {"threads": 1, "seed": 0}


def test_key_depends_on_every_part():
    k = render_key("h", "povray", S, 3, fingerprint="fp")
    assert k == render_key("h", "povray", dict(S), 3, fingerprint="fp")
    assert len({k, render_key("h2", "povray", S, 3, fingerprint="fp"),
                render_key("h", "mitsuba", S, 3, fingerprint="fp"),
                render_key("h", "povray", {**S, "seed": 1}, 3, fingerprint="fp"),
                render_key("h", "povray", S, 1, fingerprint="fp"),
                render_key("h", "povray", S, 3, fingerprint="fp2")}) == 6
    assert pair_key("a", "b", 1, 0.01) != pair_key("a", "b", 1, 0.02) != pair_key("b", "a", 1, 0.02)


def test_engine_fingerprint_is_cheap_and_stable(monkeypatch):
    import sys

    before = set(sys.modules)
    fp = engine_fingerprint("mitsuba")
    assert fp == engine_fingerprint("mitsuba")
    assert engine_fingerprint("povray") != fp
    assert "mitsuba" not in set(sys.modules) - before and "numba" not in set(sys.modules) - before


def test_render_round_trip(tmp_path):
    c = Cache(tmp_path)
    img = np.random.default_rng(0).random((4, 5, 3)).astype(np.float32)
    c.store_render("k1", img, {"timing": {"render_s": 1.0}, "extra": {"noise": np.float64(0.1)}},
                   {"scene.pov": "sphere {}"})
    meta = c.load_render("k1")
    assert meta["timing"]["render_s"] == 1.0 and meta["extra"]["noise"] == 0.1
    d = c.render_dir("k1")
    assert (d / "image.exr").exists() and (d / "image.png").exists()
    assert (d / "inputs" / "scene.pov").read_text() == "sphere {}"
    from harness.images import read_image

    assert np.allclose(read_image(d / "image.exr"), img)
    # replacing an entry (--force) works and leaves no temporary directories
    c.store_render("k1", img * 0, {"timing": {"render_s": 2.0}}, {})
    assert c.load_render("k1")["timing"]["render_s"] == 2.0
    assert sorted(os.listdir(tmp_path / "render")) == ["k1"]


def test_torn_or_foreign_entries_are_misses(tmp_path):
    c = Cache(tmp_path)
    assert c.load_render("nope") is None
    d = c.render_dir("k2")
    d.mkdir(parents=True)
    (d / "meta.json").write_text("{not json")
    assert c.load_render("k2") is None
    (d / "meta.json").write_text(json.dumps({"key": "k2"}))  # no image.exr: torn
    assert c.load_render("k2") is None
    (d / "meta.json").write_text(json.dumps({"key": "other"}))
    assert c.load_pair("k2") is None


def test_pair_round_trip(tmp_path):
    c = Cache(tmp_path)
    c.store_pair("p", {"metrics": {"psnr": 40.0}}, {"a.txt": lambda p: p.write_text("x")})
    m = c.load_pair("p")
    assert m["metrics"]["psnr"] == 40.0 and (c.pair_dir("p") / "a.txt").read_text() == "x"


def test_copy_atomic(tmp_path):
    (tmp_path / "a").write_text("hello")
    copy_atomic(tmp_path / "a", tmp_path / "sub" / "b")
    assert (tmp_path / "sub" / "b").read_text() == "hello"
    assert os.listdir(tmp_path / "sub") == ["b"]
