"""The catalogue of planted bugs (mutants) that ``rtbench selftest`` and ``tests/mutations/`` run.

Each :class:`Mutant` is one bug of a kind a real engine port gets wrong, as exact-text patches to files of
``harness/`` (converters, adapters, the Mitsuba integrator), run on the smallest canonical scene that exercises
the term it breaks, at a reduced size. Every mutant must make its cell ``fail``: never ``pass``, ``warn`` or
``expected-deviation``. :data:`QUICK` is the subset CI runs (< 3 minutes with its clean cells on 2 cores).

``clean_statuses`` is what the *unpatched* copy must give on the same cell (``pass`` unless the scene declares a
deviation the engine really has, e.g. POV-Ray's fade on the attenuation scene: ``expected-deviation``).
``known_hole`` names a verdict rule that is not in this tree yet and lets the mutant escape: the mutant stays in
the score (an escape counts against it) and the report and the tests say why.

How a new engine gets mutants (docs/TEAM.md has the checklist): for each lecture term its adapter or converter
maps, add a :class:`Mutant` that breaks that mapping the way a port would (a factor, an off-by-one, a missing
compensation, an axis, a forgotten condition), on a scene of ``scenes/`` that exercises the term; run
``rtbench selftest --mutant NAME``; if the mutant escapes, the harness is blind to that bug: fix the verdict,
not the mutant.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: The status every mutant must produce.
EXPECTED = "fail"
#: Image size factor of the mutant and clean cells (320×240 scenes → 80×60: every term still covers pixels).
DEFAULT_SIZE_SCALE = 0.25

@dataclass(frozen=True)
class Patch:
    """Replace ``old`` by ``new`` in ``file`` (a path relative to the repository root, under ``harness/``);
    ``old`` must occur exactly once."""

    file: str
    old: str
    new: str

    def to_dict(self) -> dict[str, str]:
        return {"file": self.file, "old": self.old, "new": self.new}


@dataclass(frozen=True)
class Mutant:
    """One planted bug: ``kind`` says what a port got wrong, ``engine`` is the renderer whose cell must fail on
    ``scenes/<scene>.toml``."""

    name: str
    kind: str
    engine: str
    scene: str
    patches: tuple[Patch, ...]
    quick: bool = False
    size_scale: float = DEFAULT_SIZE_SCALE
    clean_statuses: tuple[str, ...] = ("pass",)
    known_hole: str = ""
    expected: str = field(default=EXPECTED, init=False)

    @property
    def cell(self) -> tuple[str, str, float]:
        """(scene, engine, size scale): the cell this mutant is judged on (and the clean tree first)."""
        return (self.scene, self.engine, self.size_scale)

    def to_dict(self) -> dict[str, object]:
        return {"name": self.name, "kind": self.kind, "engine": self.engine, "scene": self.scene,
                "size_scale": self.size_scale, "expected": self.expected, "quick": self.quick,
                "clean_statuses": list(self.clean_statuses), "known_hole": self.known_hole,
                "patches": [p.to_dict() for p in self.patches]}


_POV = "harness/engines/povray/converter.py"
_MI_DICT = "harness/engines/mitsuba/converter.py"
_MI_INT = "harness/engines/mitsuba/whitted.py"
_MI_ADAPTER = "harness/engines/mitsuba/adapter.py"

MUTANTS: tuple[Mutant, ...] = (
    # -- POV-Ray: the SDL converter ---------------------------------------------------------------------------
    Mutant("povray-light-intensity-x0.8", "a light's intensity off by a factor (× 0.8)", "povray", "hard-shadows",
           (Patch(_POV, "color rgb {vec(_scale(light.intensity, fade.scale))}",
                  "color rgb {vec(_scale(light.intensity, 0.8 * fade.scale))}"),), quick=True),
    Mutant("povray-specular-exponent-off-by-one", "specular exponent mapping off by one (roughness 1/(n+1))",
           "povray", "blinn-phong-exponents",
           (Patch(_POV, "rough = 1e12 if m.n <= 0 else 1.0 / m.n", "rough = 1e12 if m.n <= 0 else 1.0 / (m.n + 1.0)"),),
           quick=True),
    Mutant("povray-missing-transmit-compensation", "missing 1 − kt compensation of ambient and diffuse "
           "(POV-Ray scales both by 1 − transmit)", "povray", "transparent-shadow",
           (Patch(_POV, 'finish = [f"ambient {num(m.ka / opacity)}", f"diffuse {num(m.kd / opacity)}"]',
                  'finish = [f"ambient {num(m.ka)}", f"diffuse {num(m.kd)}"]'),), quick=True),
    # Not "z never mirrored": with explicit camera vectors, mirroring nothing is as exact as mirroring
    # everything (an equivalent mutant); the port bug is one path that skips the conversion.
    Mutant("povray-light-z-not-mirrored", "a handedness flip of one axis (the lights' z not mirrored into "
           "POV-Ray's left-handed world)", "povray", "polygons",
           (Patch(_POV, 'body = [f"  {vec(_scale(pov_point(light.position), ws))}",',
                  'body = [f"  {vec(_scale(light.position, ws))}",'),), quick=True),
    Mutant("povray-fov-horizontal", "the camera's fov treated as horizontal", "povray", "hard-shadows",
           (Patch(_POV, "right = _scale(u, 2.0 * th * aspect)\n    up = _scale(v, 2.0 * th)",
                  "right = _scale(u, 2.0 * th)\n    up = _scale(v, 2.0 * th / aspect)"),)),
    Mutant("povray-max-trace-level-off-by-one", "max_depth off by one (max_trace_level counts from 0)", "povray",
           "facing-mirrors",
           (Patch(_POV, "max_trace_level {depth}\\n", "max_trace_level {depth - 1}\\n"),)),
    Mutant("povray-ambient-light-default", "ambient_light left at POV-Ray 3.7's default of 1", "povray",
           "ambient-diffuse",
           (Patch(_POV, 'f"  ambient_light rgb {vec(scene.ambient)}\\n}}\\n"',
                  'f"  ambient_light rgb <1, 1, 1>\\n}}\\n"'),)),
    Mutant("povray-attenuation-c1-squared", "a c1-only light's f_att written as 1/c1² (37 % too dark at c1 = 1.6)",
           "povray", "attenuation",
           (Patch(_POV, "return Fade(min(1.0, 1.0 / c1)), None", "return Fade(min(1.0, 1.0 / c1 ** 2)), None"),),
           clean_statuses=("expected-deviation",), quick=True),
    # -- Mitsuba lecture mode: the scene converter, the adapter and the Whitted integrator ---------------------
    Mutant("mitsuba-light-intensity-x1.01", "a light's intensity off by a factor (× 1.01)", "mitsuba",
           "hard-shadows",
           (Patch(_MI_DICT, 'vector(f"light_{k}_intensity", li.intensity)',
                  'vector(f"light_{k}_intensity", tuple(1.01 * c for c in li.intensity))'),)),
    Mutant("mitsuba-specular-exponent-off-by-one", "specular exponent off by one ((N·H)^(n−1))", "mitsuba",
           "blinn-phong-exponents",
           (Patch(_MI_INT, "shininess = n_kr_kt.x\n", "shininess = n_kr_kt.x - 1.0\n"),)),
    Mutant("mitsuba-shadow-kt-not-kt2", "kt instead of kt² in a shadow through a sphere (only entering crossings "
           "filter)", "mitsuba", "transparent-shadow",
           (Patch(_MI_INT, "trans = dr.select(hit, trans * kt, trans)",
                  "trans = dr.select(hit & (dr.dot(ldir, si.n) < 0.0), trans * kt, trans)"),), quick=True),
    Mutant("mitsuba-camera-x-mirrored", "a handedness flip of one axis (the camera's x axis mirrored)", "mitsuba",
           "polygons",
           (Patch(_MI_DICT, 'Node("transform", {"name": "to_world"}, [Node("lookat", {',
                  'Node("transform", {"name": "to_world"}, [Node("scale", {"x": "-1"}), Node("lookat", {'),)),
    Mutant("mitsuba-fov-horizontal", "the camera's fov treated as horizontal (fov_axis x)", "mitsuba",
           "hard-shadows", (Patch(_MI_DICT, 's("fov_axis", "y")', 's("fov_axis", "x")'),), quick=True),
    Mutant("mitsuba-reflection-rays-where-kr-0", "reflection rays spawned where kr = 0 (right image, wrong rays)",
           "mitsuba", "glass-sphere",
           (Patch(_MI_INT, "push_r = can_branch & (kr > 0.0) & no_tir", "push_r = can_branch & no_tir"),)),
    Mutant("mitsuba-tir-adds-kr", "total internal reflection adds kr·I_r to the weight-1 mirror ray", "mitsuba",
           "tir-reflective-prism",
           (Patch(_MI_INT, "push_r = can_branch & (kr > 0.0) & no_tir", "push_r = can_branch & (kr > 0.0)"),),
           quick=True),
    Mutant("mitsuba-nan-pixel", "one NaN pixel in the image (a 0/0 in a port's normalisation)", "mitsuba",
           "hard-shadows",
           (Patch(_MI_ADAPTER, 'image = box_downsample(result.images[0], ms.samples).astype("float32")\n',
                  'image = box_downsample(result.images[0], ms.samples).astype("float32")\n'
                  '            image[image.shape[0] // 2, image.shape[1] // 3] = float("nan")\n'),), quick=True),
    Mutant("mitsuba-tir-weight-kr", "total internal reflection weighted kr instead of 1", "mitsuba",
           "total-internal-reflection",
           (Patch(_MI_INT, "trans_w = dr.select(tir, w, w * kt)", "trans_w = dr.select(tir, w * kr, w * kt)"),),
           quick=True),
    Mutant("mitsuba-polygon-normal-flipped", "polygon normals flipped (triangle winding reversed)", "mitsuba",
           "total-internal-reflection",
           (Patch(_MI_DICT, "faces += [(base + a, base + b_, base + c) for a, b_, c in triangulate(poly)]",
                  "faces += [(base + a, base + c, base + b_) for a, b_, c in triangulate(poly)]"),)),
    Mutant("mitsuba-refraction-eta-inverted", "Snell's ratio inverted (ior entering, 1/ior leaving)", "mitsuba",
           "glass-sphere",
           (Patch(_MI_INT, "eta = dr.select(entering, 1.0 / ior, ior)", "eta = dr.select(entering, ior, 1.0 / ior)"),)),
    Mutant("mitsuba-max-depth-off-by-one", "one ray generation too many (g ≤ max_depth)", "mitsuba", "cornell-box",
           (Patch(_MI_INT, "can_branch = hit & (g < max_depth)", "can_branch = hit & (g <= max_depth)"),)),
    Mutant("mitsuba-ambient-without-colour", "the ambient term without the object colour O_d", "mitsuba",
           "ambient-diffuse",
           (Patch(_MI_INT, "result = self.ambient * ka * color", "result = self.ambient * ka"),)),
    Mutant("mitsuba-attenuation-linear-as-quadratic", "f_att's linear term applied to d² instead of d", "mitsuba",
           "attenuation",
           (Patch(_MI_INT, "1.0 / (c1 + c2 * dist + c3 * dist * dist)",
                  "1.0 / (c1 + c2 * dist * dist + c3 * dist * dist)"),)),
)

#: The quick subset (CI): both engines; POV-Ray's converter, Mitsuba's converter, adapter and integrator.
QUICK: tuple[str, ...] = tuple(m.name for m in MUTANTS if m.quick)


def by_name(name: str) -> Mutant:
    """The mutant called ``name``; ``KeyError`` naming the known mutants otherwise."""
    for m in MUTANTS:
        if m.name == name:
            return m
    raise KeyError(f"unknown mutant {name!r}; expected one of: {', '.join(m.name for m in MUTANTS)}")


def select(names: list[str] | None = None, quick: bool = False) -> list[Mutant]:
    """The mutants to run: ``names`` (in catalogue order), else the quick subset, else all of them."""
    if names:
        wanted = {by_name(n).name for n in names}
        return [m for m in MUTANTS if m.name in wanted]
    return [m for m in MUTANTS if m.quick] if quick else list(MUTANTS)
