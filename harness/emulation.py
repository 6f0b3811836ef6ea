"""Emulated reference images: the lecture model with an engine's declared approximation switched on.

A :class:`~harness.engines.base.Deviation` that may excuse a failing cell carries its ``emulation``: a list
of *edits* of the canonical scene dict (``Scene.to_dict()``, the reference tracer's input), scoped to the
lights / objects / materials the deviation names. The suite renders the reference tracer once with every
declared emulation of a cell applied together (render option ``emulate``, read by
:class:`~harness.engines.reference.adapter.ReferenceAdapter`) and judges the engine against that image with the
cell's normal thresholds: ``expected-deviation`` only when it passes (:func:`harness.thresholds.classify`).

Edits (JSON objects, applied in order):

=====================================================  ===============================================
edit                                                    effect on the scene dict
=====================================================  ===============================================
``{"light": i, "set": {field: value, ...}}``            ``light[i][field] = value``; fields
                                                        ``attenuation`` ([c1, c2, c3]) and
                                                        ``attenuation_law`` (``lecture`` | ``unclamped`` |
                                                        ``povray-fade``, see
                                                        :data:`reference_tracer.pack.ATTENUATION_LAWS`)
``{"material": name, "set": {field: value, ...}}``      ``material[name][field] = value`` (``color``,
                                                        ``ka`` … ``ior``)
``{"object": k, "replace": {object dict}}``             ``object[k]`` replaced (e.g. an infinite plane by
                                                        the finite rectangle an engine renders, as a
                                                        4-vertex polygon)
``{"scene": {"remove": [field, ...]}}``                  ``scene[field]`` removed (back to its default);
                                                        fields :data:`SCENE_REMOVABLE` (e.g. a setting an
                                                        engine does not convert: POV-Ray renders the
                                                        scene without ``ray_attenuation``)
=====================================================  ===============================================

Examples: POV-Ray's fade without the lecture's clamp → ``{"light": 1, "set": {"attenuation_law":
"unclamped"}}``; POV-Ray's fitted fade → ``{"light": 2, "set": {"attenuation_law": "povray-fade",
"attenuation": [scale, fade_distance, fade_power]}}``; Mitsuba's rectangle → ``{"object": 0, "replace":
{"type": "polygon", "vertices": [...], "material": "floor"}}``. These are runtime data for the one compiled
kernel (no emulation-specific kernels).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

#: The render option (``RenderSettings.options``) of the reference adapter that carries the edits.
OPTION = "emulate"
#: Fields an edit may set, per target.
LIGHT_FIELDS = frozenset({"attenuation", "attenuation_law"})
MATERIAL_FIELDS = frozenset({"color", "ka", "kd", "ks", "n", "kr", "kt", "ior"})
_LAWS = ("lecture", "unclamped", "povray-fade")
#: ``[scene]`` settings an edit may remove.
SCENE_REMOVABLE = frozenset({"ray_attenuation"})


class EmulationError(ValueError):
    """A malformed edit: the message names the edit (``emulate[k]``), its field and what was expected."""


def _fail(k: int, field: str, expected: str, got: Any) -> EmulationError:
    return EmulationError(f"emulate[{k}].{field}: expected {expected}, got {got!r}")


def apply_emulation(scene: Mapping[str, Any], edits: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """A deep copy of the canonical scene dict with ``edits`` applied (see the module table). Raises
    :class:`EmulationError` naming the edit, its field and what was expected."""
    d = copy.deepcopy(dict(scene))
    lights = d.get("light") or []
    objects = d.get("object") or []
    materials = d.get("material") or {}
    for k, e in enumerate(edits):
        if not isinstance(e, Mapping):
            raise _fail(k, "", "an object", e)
        targets = [t for t in ("light", "object", "material", "scene") if t in e]
        if len(targets) != 1:
            raise _fail(k, "", "exactly one of light, object, material, scene", sorted(e))
        t = targets[0]
        if t == "scene":
            spec = e["scene"]
            fields_ = spec.get("remove") if isinstance(spec, Mapping) else None
            if not isinstance(fields_, Sequence) or isinstance(fields_, str) or not fields_ \
                    or not set(fields_) <= SCENE_REMOVABLE:
                raise _fail(k, "scene.remove", f"a non-empty list of {sorted(SCENE_REMOVABLE)}", fields_)
            for name in fields_:
                (d.get("scene") or {}).pop(name, None)
            continue
        if t == "object":
            i = e["object"]
            if not isinstance(i, int) or not 0 <= i < len(objects):
                raise _fail(k, "object", f"an object index in [0, {len(objects)})", i)
            rep = e.get("replace")
            if not isinstance(rep, Mapping) or "type" not in rep or "material" not in rep:
                raise _fail(k, "replace", "an object dict with type and material", rep)
            if rep["material"] not in materials:
                raise _fail(k, "replace.material", f"one of {sorted(materials)}", rep["material"])
            objects[i] = copy.deepcopy(dict(rep))
            continue
        fields = e.get("set")
        if not isinstance(fields, Mapping) or not fields:
            raise _fail(k, "set", "a non-empty object of fields", fields)
        if t == "light":
            i = e["light"]
            if not isinstance(i, int) or not 0 <= i < len(lights):
                raise _fail(k, "light", f"a light index in [0, {len(lights)})", i)
            bad = sorted(set(fields) - LIGHT_FIELDS)
            if bad:
                raise _fail(k, f"set.{bad[0]}", f"one of {sorted(LIGHT_FIELDS)}", bad[0])
            law = fields.get("attenuation_law", "lecture")
            if law not in _LAWS:
                raise _fail(k, "set.attenuation_law", f"one of {', '.join(_LAWS)}", law)
            att = fields.get("attenuation")
            if att is not None and (not isinstance(att, Sequence) or len(att) != 3):
                raise _fail(k, "set.attenuation", "[c1, c2, c3]", att)
            target = lights[i]
        else:
            name = e["material"]
            if name not in materials:
                raise _fail(k, "material", f"one of {sorted(materials)}", name)
            bad = sorted(set(fields) - MATERIAL_FIELDS)
            if bad:
                raise _fail(k, f"set.{bad[0]}", f"one of {sorted(MATERIAL_FIELDS)}", bad[0])
            target = materials[name]
        for key, value in fields.items():
            target[key] = copy.deepcopy(value)
    return d


def emulation_edits(deviations: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Every declared emulation of a cell's deviations (dicts), concatenated in declaration order."""
    out: list[dict[str, Any]] = []
    for dev in deviations:
        out.extend(copy.deepcopy(list(dev.get("emulation") or [])))
    return out


def emulated_features(deviations: Iterable[Mapping[str, Any]]) -> list[str]:
    """The features of the deviations that carry an emulation (unique, in order)."""
    return list(dict.fromkeys(str(d["feature"]) for d in deviations if d.get("emulation")))


def unemulated_causes(deviations: Iterable[Mapping[str, Any]]) -> list[str]:
    """The features of deviations that name lecture terms but cannot be emulated: they excuse nothing and
    are listed as probable causes of a failure (notes with ``terms = ()`` are not causes)."""
    return list(dict.fromkeys(str(d["feature"]) for d in deviations
                              if not d.get("emulation") and d.get("terms")))
