"""Hand-written scene dicts for the reference-tracer tests (small images; the canonical scenes live elsewhere)."""

from __future__ import annotations

import copy
from typing import Any


def material(color: tuple[float, float, float] = (0.8, 0.8, 0.8), **kw: float) -> dict[str, Any]:
    m: dict[str, Any] = {"color": list(color), "ka": 0.1, "kd": 0.7, "ks": 0.0, "n": 10.0, "kt": 0.0, "ior": 1.0}
    m.update(kw)
    m.setdefault("kr", m["ks"])
    return m


def scene(objects: list[dict[str, Any]], materials: dict[str, dict[str, Any]], lights: list[dict[str, Any]],
          *, eye: tuple[float, ...] = (0.0, 0.0, 5.0), look_at: tuple[float, ...] = (0.0, 0.0, 0.0),
          up: tuple[float, ...] = (0.0, 1.0, 0.0), fov: float = 40.0, width: int = 33, height: int = 25,
          samples: int = 1, max_depth: int = 4, ambient: tuple[float, ...] = (0.1, 0.1, 0.1),
          background: tuple[float, ...] = (0.0, 0.0, 0.0)) -> dict[str, Any]:
    return {
        "scene": {"name": "test", "description": "", "max_depth": max_depth, "ambient": list(ambient),
                  "background": list(background)},
        "camera": {"eye": list(eye), "look_at": list(look_at), "up": list(up), "fov": fov, "width": width,
                   "height": height, "samples": samples},
        "light": [{"position": list(li["position"]), "intensity": list(li.get("intensity", (1.0, 1.0, 1.0))),
                   "attenuation": list(li.get("attenuation", (1.0, 0.0, 0.0)))} for li in lights],
        "material": materials,
        "object": objects,
    }


def sphere(center: tuple[float, ...], radius: float, mat: str) -> dict[str, Any]:
    return {"type": "sphere", "center": list(center), "radius": radius, "material": mat}


def plane(point: tuple[float, ...], normal: tuple[float, ...], mat: str) -> dict[str, Any]:
    return {"type": "plane", "point": list(point), "normal": list(normal), "material": mat}


def polygon(vertices: list[tuple[float, ...]], mat: str) -> dict[str, Any]:
    return {"type": "polygon", "vertices": [list(v) for v in vertices], "material": mat}


def three_spheres(width: int = 48, height: int = 36, max_depth: int = 4) -> dict[str, Any]:
    """Three spheres (diffuse, mirror, glass) on a plane under two lights: every lecture term is exercised."""
    mats = {
        "red": material((0.8, 0.2, 0.2), ks=0.4, n=40.0, kr=0.0),
        "mirror": material((0.9, 0.9, 0.9), ka=0.05, kd=0.1, ks=0.6, n=80.0, kr=0.8),
        "glass": material((1.0, 1.0, 1.0), ka=0.0, kd=0.05, ks=0.5, n=120.0, kr=0.1, kt=0.85, ior=1.5),
        "floor": material((0.6, 0.6, 0.5), kd=0.8),
    }
    objs = [sphere((-1.3, 1.0, 0.0), 1.0, "red"), sphere((1.2, 1.0, -0.8), 1.0, "mirror"),
            sphere((0.1, 0.7, 1.6), 0.7, "glass"), plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), "floor")]
    lights = [{"position": (5.0, 8.0, 6.0), "intensity": (0.8, 0.8, 0.8)},
              {"position": (-6.0, 5.0, 4.0), "intensity": (0.4, 0.4, 0.5), "attenuation": (1.0, 0.01, 0.001)}]
    return scene(objs, mats, lights, eye=(0.0, 2.5, 7.0), look_at=(0.0, 0.8, 0.0), width=width, height=height,
                 max_depth=max_depth, background=(0.1, 0.2, 0.3))


def transform(sc: dict[str, Any], s: float, t: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict[str, Any]:
    """The scene scaled by ``s`` about the origin, then translated by ``t`` (camera and lights too).
    Light attenuation is rescaled so that f_att is unchanged."""
    out = copy.deepcopy(sc)

    def p(v: list[float]) -> list[float]:
        return [v[i] * s + t[i] for i in range(3)]

    out["camera"]["eye"] = p(sc["camera"]["eye"])
    out["camera"]["look_at"] = p(sc["camera"]["look_at"])
    for li in out["light"]:
        li["position"] = p(li["position"])
        c1, c2, c3 = li["attenuation"]
        li["attenuation"] = [c1, c2 / s, c3 / (s * s)]
    for o in out["object"]:
        if o["type"] == "sphere":
            o["center"] = p(o["center"])
            o["radius"] = o["radius"] * s
        elif o["type"] == "plane":
            o["point"] = p(o["point"])
        else:
            o["vertices"] = [p(v) for v in o["vertices"]]
    return out
