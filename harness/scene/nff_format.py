"""The NFF scene format (Eric Haines's Neutral File Format 3.9, the Standard Procedural Databases' format):
:func:`parse_nff` (the ``*.nff`` reader :func:`~harness.scene.files.load_scene` calls), :func:`nff_to_dict`
(the file as the scene schema's dict), :func:`read_options` (a project file's ``[nff]`` table).

Entities (NFF.TXT, and as SPD's ``lib*.c`` and ``readnff.c`` write and read them)::

    v  from Fx Fy Fz  at Ax Ay Az  up Ux Uy Uz  angle A  [hither H]  [resolution W H]
    b  R G B                      background (default black)
    l  X Y Z [R G B]              positional light, 3 or 6 numbers
    f  R G B Kd Ks Shine T ior    material of the objects that follow
    c  bx by bz br  ax ay az ar   open cylinder (br = ar) or cone (SPD prints it on one line)
    s  x y z r                    sphere
    p  n   then n × (x y z)       polygon, vertices counter-clockwise seen from the front
    pp n   then n × (x y z nx ny nz)   polygonal patch (vertex normals: smooth shading)
    #  ...                        a comment, from ``#`` to the end of the line, anywhere on a line

The file is read as whitespace-separated tokens (line breaks carry no meaning, so ``c``'s numbers may follow on
its own line or the next two); an entity is a keyword and the numbers up to the next keyword. ``v`` is followed
by its sub-keywords in any order, each at most once; ``hither`` and ``resolution`` are optional. Objects before
any ``f`` get the **default material** :data:`DEFAULT_FILL` (``f 1 1 1 1 0 1 0 1``: white, Kd = 1, no
specular, no reflection, opaque). Every error names the file, the line and what was expected
(``x.nff:1203: "p 4": expected 4 vertices, found 3 before "s"``; :class:`~harness.scene.errors.FieldError`
with its ``line``), and the reader raises nothing but :class:`~harness.scene.errors.SceneError`.

Mapping to the lecture model (README "NFF"); ``L`` = the number of lights:

==================  =============================================================================================
NFF                 rtbench scene
==================  =============================================================================================
``f`` R G B         ``color`` = [R, G, B]
Kd                  ``kd`` = Kd, and ``ka`` = Kd: the ambient light is reflected by the only reflectance NFF
                    gives (the issue's hand conversion; SPD Readme: "an ambient component should be used for
                    all objects")
Ks                  ``ks`` = Ks and ``kr`` = Ks (SPD's ``lib_output_color`` writes its *reflection* weight ks in
                    this field: the lecture's "add k_s I_r")
Shine               ``n`` = 4·Shine (``[nff] shine_to_n``). NFF's Shine is a Phong power (R·V)^Shine, the lecture
                    model's is Blinn's (N·H)^n. In the plane of incidence the angle between R and V is exactly
                    twice the angle θ between N and H, so R·V = cos 2θ, and near the peak
                    cos(2θ)^s ≈ exp(−2sθ²) while cos(θ)^n ≈ exp(−nθ²/2): the lobes agree to second order when
                    n = 4s. SPD's own POV-Ray exporter uses the same rule for Blinn's ``specular``
                    (``roughness 1/(4·phong_pow)``, libpr1.c). Shine = 100000 (SPD: "essentially invisible")
                    gives n = 4e5, inside the validator's bound 1e6
T, ior              ``kt`` = T, ``ior`` = ior (``ior 0`` is accepted where T = 0: SPD writes it; unused there)
``l`` X Y Z [RGB]   a light at [X, Y, Z], ``intensity`` = [R, G, B] × I_L (colour default [1, 1, 1]),
                    I_L = sqrt(L)/(2L) (Haines's rule, SPD Readme) or ``[nff] light_intensity``; no attenuation
(none)              ``[scene] ambient`` = [I_A]·3, I_A = sqrt(L)/(2L) (the same rule; L = 0 counts as 1) or
                    ``[nff] ambient``
``b`` R G B         ``background`` (default [0, 0, 0])
``v`` from at up    ``eye``, ``look_at``, ``up``
angle               vertical ``fov`` with tan(fov/2) = tan(angle/2)·H/(H − 1): NFF's angle spans the centres of
                    the top and bottom pixel rows, rtbench's fov their outer edges. NFF's aspect is 1 and its
                    angle also spans the left and right column centres; rtbench's pixels are square, so when
                    W ≠ H the **vertical** angle wins and the horizontal one between column centres is
                    2·atan(tan(angle/2)·(W − 1)/(H − 1)) (a warning says so)
hither              read; a warning names the objects nearer the eye than it (rtbench's engines do not clip)
resolution W H      ``width`` W, ``height`` H (H ≥ 2: the angle needs two rows); absent: 512 × 512 (SPD Readme
                    rule 6)
(none)              ``max_depth`` = 5 (SPD Readme rule 7: "the maximum tree depth is 5"; ``[nff] max_depth``),
                    ``samples`` = 1, scene name = the file stem in lower case, other characters as ``-``
``s``               ``sphere``; ``p`` → ``polygon``; ``pp`` → ``polygon`` with ``normals`` (raw, as written);
                    ``c`` → ``cylinder`` {base, apex, radius} when the radii are equal, else ``cone`` {base,
                    base_radius, apex, apex_radius} (issue 26's shared schema). Negative radii (NFF: "only the
                    inside visible") are refused: rtbench has no inside-only surfaces
==================  =============================================================================================

Polygons are handed to the validator as arrays (:class:`~harness.scene.polygons.PolygonBlock`: one per run of
consecutive ``p`` or ``pp`` entities, found, counted and gathered with numpy), so a million-triangle file is no
million Python objects; the validator's errors about ``object[k]`` are given the line and entity of that object
(``x.nff:12: "p 3" (object[4].vertices): degenerate polygon …``).

Materials: each distinct ``f`` line's values are one material, named ``f1``, ``f2``, … in order of first
appearance (``default`` for :data:`DEFAULT_FILL`).

Polygons: NFF defines a polygon's plane by its first three vertices; rtbench uses Newell's normal of all of them
(a polygon's normal and plane are the same in every engine; for a planar polygon both agree). SPD prints
coordinates with ``%g`` (six significant digits), which moves each coordinate by up to 5e-6 of its own
magnitude, so the validator's planarity bound allows that rounding
(:data:`harness.scene.validate.PRINTED_PLANAR_TOL`) as well as its 1e-6·extent.

Overrides (a project file's ``[nff]`` table, :func:`read_options`): the ``rtbench.toml`` in the NFF file's own
directory may hold ``[nff] light_intensity = x, ambient = y, shine_to_n = k, max_depth = d``. It is read by
the reader, so every verb (validate, render, compare, sweep, trace, import) sees the same scene and the content
hash covers the values used. A directive inside the NFF file would not be NFF (other readers would choke on it);
the project file is where rtbench already keeps per-directory settings.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, replace
from itertools import compress
from pathlib import Path
from typing import Any

import numpy as np

from harness.scene.errors import FieldError, SceneError
from harness.scene.model import Scene
from harness.scene.polygons import PolygonBlock
from harness.scene.validate import scene_from_dict

#: The fill used by objects before any ``f``: R G B Kd Ks Shine T ior.
DEFAULT_FILL: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0)
#: Resolution when ``v`` has none (SPD Readme, rule 6: "render at a resolution of 512 x 512 pixels").
DEFAULT_RESOLUTION = (512, 512)
#: max_depth of an NFF scene (SPD Readme, rule 7: "the maximum tree depth is 5 (where the eye ray is of depth 1)").
DEFAULT_MAX_DEPTH = 5
#: n = SHINE_TO_N · Shine (module doc: the Phong lobe's curvature at its peak).
SHINE_TO_N = 4.0
#: The project-file table holding the overrides, and its keys.
OPTIONS_TABLE = "nff"
OPTION_KEYS = ("light_intensity", "ambient", "shine_to_n", "max_depth")

_COMMENT_RE = re.compile(rb"#[^\n]*")
#: ASCII whitespace exactly as ``bytes.split()`` splits on it.
_WS = np.zeros(256, dtype=bool)
_WS[[9, 10, 11, 12, 13, 32]] = True
_ENTITIES = (b"v", b"b", b"l", b"f", b"c", b"s", b"p", b"pp")
_VIEW_KEYS = {b"from": 3, b"at": 3, b"up": 3, b"angle": 1, b"hither": 1, b"resolution": 2}
_EXPECTED = "one of v, b, l, f, c, s, p, pp (or a # comment)"


@dataclass(frozen=True)
class NffOptions:
    """The ``[nff]`` overrides (module doc); None: Haines's rule."""

    light_intensity: float | None = None
    ambient: float | None = None
    shine_to_n: float = SHINE_TO_N
    max_depth: int = DEFAULT_MAX_DEPTH


def read_options(source: Path | None) -> NffOptions:
    """The ``[nff]`` table of the ``rtbench.toml`` beside ``source`` (defaults when there is none). Errors name
    that file and ``nff.KEY``."""
    from harness.scene.bounds import MAX_DEPTH, MAX_SCALAR

    if source is None:
        return NffOptions()
    project = Path(source).parent / "rtbench.toml"
    if not project.is_file():
        return NffOptions()
    label = str(project)
    try:
        data = tomllib.loads(project.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SceneError([FieldError(label, "", f"cannot read the project file: {exc}")]) from None
    table = data.get(OPTIONS_TABLE)
    if table is None:
        return NffOptions()
    if not isinstance(table, dict):
        raise SceneError([FieldError(label, OPTIONS_TABLE, "expected a table [nff]")])
    errors: list[FieldError] = []
    values: dict[str, Any] = {}
    for key, value in table.items():
        where = f"{OPTIONS_TABLE}.{key}"
        if key not in OPTION_KEYS:
            errors.append(FieldError(label, where, f"unknown key; expected one of: {', '.join(OPTION_KEYS)}"))
        elif key == "max_depth":
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_DEPTH:
                errors.append(FieldError(label, where, f"expected an integer in [1, {MAX_DEPTH}], got {value!r}"))
            else:
                values[key] = value
        elif (isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value)
              or value < 0 or value > MAX_SCALAR or (key == "shine_to_n" and value == 0)):
            lo = "> 0" if key == "shine_to_n" else "≥ 0"
            errors.append(FieldError(label, where, f"expected a number {lo} and ≤ {MAX_SCALAR:g}, got {value!r}"))
        else:
            values[key] = float(value)
    if errors:
        raise SceneError(errors)
    return NffOptions(**values)


def parse_nff(text: str | bytes, label: str = "<scene>", default_name: str | None = None,
              source: Path | None = None, options: NffOptions | None = None) -> Scene:
    """Read and validate NFF text (the ``*.nff`` reader); ``options`` default to :func:`read_options` of
    ``source``. The scene's ``notes`` carry the reader's warnings (hither, a non-square image)."""
    if options is None:
        options = read_options(source)
    reader = _Reader(text, label, options)
    data, notes = reader.read(scene_name(default_name))
    try:
        scene = scene_from_dict(data, label, source=source)
    except SceneError as exc:
        raise SceneError([reader.locate(e) for e in exc.errors]) from None
    origin = text if isinstance(text, str) else text.decode("utf-8", "surrogateescape")
    return replace(scene, notes=tuple(notes), origin={"nff": origin})


def scene_name(stem: str | None) -> str:
    """The scene name of an NFF file: its stem in lower case, other characters than [a-z0-9-] as ``-``."""
    name = re.sub(r"[^a-z0-9-]", "-", (stem or "nff").lower())
    return name or "nff"


def nff_to_dict(text: str | bytes, label: str = "<scene>", default_name: str | None = None,
                options: NffOptions | None = None, blocks: bool = False) -> tuple[dict[str, Any], list[str]]:
    """The NFF text as the scene schema's dict (the TOML layout, for :func:`scene_from_dict`) and the reader's
    warnings. Raises :class:`SceneError` (file, line, what was expected) for bad NFF. ``blocks``: each run of
    polygons stays one :class:`~harness.scene.polygons.PolygonBlock` of arrays (what :func:`parse_nff` hands the
    validator: no Python object per polygon), else polygon tables."""
    d, notes = _Reader(text, label, options or NffOptions()).read(scene_name(default_name))
    if not blocks:
        d["object"] = [x for o in d["object"] for x in (o.polygon_dicts() if isinstance(o, PolygonBlock) else [o])]
    return d, notes


def _fmt(x: float) -> str:
    return f"{x:.6g}"


class _Reader:
    """One NFF file as tokens: keywords (a token starting with an ASCII letter) and the numbers between them."""

    def __init__(self, text: str | bytes, label: str, options: NffOptions):
        self.label = label
        self.options = options
        raw = text.encode("utf-8", "surrogateescape") if isinstance(text, str) else bytes(text)
        self.data = _COMMENT_RE.sub(b"", raw)  # newlines stay: token positions keep their lines
        self.tokens = self.data.split()
        buf = np.frombuffer(self.data, dtype=np.uint8)
        self.buf = buf
        if buf.size:
            ws = _WS[buf]
            starts = np.flatnonzero(ws[:-1] & ~ws[1:]) + 1
            self.starts = np.concatenate([[0], starts]) if not ws[0] else starts
            ends = np.flatnonzero(~ws[:-1] & ws[1:]) + 1
            self.ends = np.concatenate([ends, [buf.size]]) if not ws[-1] else ends
            first = buf[self.starts] | 0x20  # ASCII lower case
            self.is_kw = (first >= 0x61) & (first <= 0x7A)
            # "nan", "inf", "infinity" are numbers to float() (and scanf): read them as numbers, refused as
            # non-finite with their line
            for i in np.flatnonzero(self.is_kw & ((first == 0x6E) | (first == 0x69))).tolist():
                if self.tokens[i].lower() in (b"nan", b"inf", b"infinity"):
                    self.is_kw[i] = False
        else:
            self.starts = self.ends = np.zeros(0, np.int64)
            self.is_kw = np.zeros(0, bool)
        assert self.starts.size == len(self.tokens)
        self._newlines: np.ndarray | None = None

    # -- errors ------------------------------------------------------------------------------------------
    def locate(self, e: FieldError) -> FieldError:
        """A validator error about ``object[k]…`` with the NFF line and entity of that object."""
        m = re.match(r"object\[(\d+)\]", e.field)
        if e.line is not None or m is None or int(m.group(1)) >= self.object_entity.size:
            return e
        j = int(self.object_entity[int(m.group(1))])
        word = self.word_of(j).decode("utf-8", "replace")
        what = f"{word} {int(self.nums[self.first_num[j]])}" if word in ("p", "pp") else word
        return FieldError(e.file, f"{json_quote(what)} ({e.field})", e.message, line=self.line(int(self.kw[j])))

    def line(self, token: int) -> int:
        """The 1-based line of token ``token`` (``len(tokens)``: the end of the file)."""
        if self._newlines is None:
            self._newlines = np.flatnonzero(np.frombuffer(self.data, dtype=np.uint8) == 10)
        pos = self.starts[token] if token < len(self.tokens) else len(self.data)
        return int(np.searchsorted(self._newlines, pos, side="left")) + 1

    def error(self, token: int, what: str, message: str) -> SceneError:
        return SceneError([FieldError(self.label, what, message, line=self.line(token))])

    def word(self, token: int) -> str:
        if token >= len(self.tokens):
            return "the end of the file"
        t = self.tokens[token].decode("utf-8", "replace")
        return json_quote(t if len(t) <= 40 else t[:37] + "...")

    # -- reading -----------------------------------------------------------------------------------------
    def read(self, name: str) -> tuple[dict[str, Any], list[str]]:
        tokens = self.tokens
        if not tokens:
            raise SceneError([FieldError(self.label, "", "empty NFF file: expected a view entity \"v\" and at "
                                                         "least one object")])
        if b"_" in self.data:  # float() would read "1_0" as 10; C's scanf (every NFF reader) stops at the "_"
            k = next(i for i, t in enumerate(tokens) if b"_" in t)
            raise self.error(k, self.word(k), "expected a number or an entity keyword (no \"_\" in NFF)")
        kw = np.flatnonzero(self.is_kw)
        if kw.size == 0 or kw[0] != 0:
            raise self.error(0, self.word(0), f"expected an entity keyword, {_EXPECTED}")
        # numbers after keyword j: tokens kw[j]+1 … kw[j+1]-1; the first of them is number kw[j] − j
        counts = np.diff(np.append(kw, len(tokens))) - 1
        first_num = kw - np.arange(kw.size)
        try:  # float() on each number token: correctly rounded (Python's dtoa), as C's strtod
            nums = np.fromiter(map(float, compress(tokens, (~self.is_kw).tolist())), dtype=np.float64,
                               count=len(tokens) - kw.size)
        except ValueError:
            raise self._bad_number() from None
        bad = ~np.isfinite(nums)
        if bad.any():
            k = self._number_token(int(np.flatnonzero(bad)[0]), kw, first_num)
            raise self.error(k, self.word(k), "expected a finite number")
        self.nums = nums
        self.kw, self.counts, self.first_num = kw, counts, first_num
        # polygons (p, pp: nearly every entity of a big file) are found with numpy; the other entities one by one
        st = self.starts[kw]
        length = self.ends[kw] - st
        c0 = self.buf[st]
        c1 = self.buf[np.minimum(st + 1, self.buf.size - 1)]
        is_p = (c0 == 0x70) & ((length == 1) | ((length == 2) & (c1 == 0x70)))
        self.name = name
        return self._entities(is_p)

    def word_of(self, j: int) -> bytes:
        """Keyword j's token."""
        return self.tokens[int(self.kw[j])]

    def _bad_number(self) -> SceneError:
        for i, (t, k) in enumerate(zip(self.tokens, self.is_kw.tolist(), strict=True)):
            if k:
                continue
            try:
                float(t)
            except ValueError:
                return self.error(i, self.word(i), "expected a number")
        raise AssertionError("float() failed on no token")  # pragma: no cover

    def _number_token(self, num: int, kw: np.ndarray, first_num: np.ndarray) -> int:
        """The token index of number ``num``."""
        j = int(np.searchsorted(first_num, num, side="right")) - 1
        return int(kw[j] + 1 + (num - first_num[j]))

    def numbers(self, j: int) -> np.ndarray:
        s = int(self.first_num[j])
        return self.nums[s:s + int(self.counts[j])]

    def count_error(self, j: int, what: str, expected: str) -> SceneError:
        found = int(self.counts[j])
        after = int(self.kw[j]) + 1 + found
        return self.error(int(self.kw[j]), what, f"expected {expected}, found {found} number"
                                                 f"{'s' if found != 1 else ''} before {self.word(after)}")

    def _entities(self, is_p: np.ndarray) -> tuple[dict[str, Any], list[str]]:
        view: dict[bytes, np.ndarray] | None = None
        view_j = -1
        background = [0.0, 0.0, 0.0]
        lights: list[tuple[np.ndarray, np.ndarray]] = []
        fills: list[tuple[int, tuple[float, ...]]] = []  # (entity index, values)
        objects: list[tuple[int, str, Any]] = []  # (entity index, kind, data)
        others = np.flatnonzero(~is_p).tolist()
        n = len(others)
        at = 0
        while at < n:
            j = others[at]
            w = self.word_of(j)
            what = json_quote(w.decode("utf-8", "replace")[:40])
            nums = self.numbers(j)
            if w == b"v":
                if view is not None:
                    raise self.error(int(self.kw[j]), what, f"a second view entity (the first is on line "
                                                            f"{self.line(int(self.kw[view_j]))}); expected one")
                if nums.size:
                    raise self.count_error(j, what, "its sub-keywords from, at, up, angle, hither, resolution")
                view, view_j = {}, j
                at += 1
                while at < n and others[at] == j + 1 and self.word_of(others[at]) in _VIEW_KEYS:
                    j = others[at]
                    key = self.word_of(j)
                    sub = json_quote(key.decode())
                    if key in view:
                        raise self.error(int(self.kw[j]), sub, "given twice in one view entity; expected once")
                    want = _VIEW_KEYS[key]
                    if int(self.counts[j]) != want:
                        raise self.count_error(j, sub, f"{want} number{'s' if want > 1 else ''}")
                    view[key] = self.numbers(j)
                    at += 1
                continue
            if w in _VIEW_KEYS:
                raise self.error(int(self.kw[j]), what, "outside a view entity; expected it after \"v\"")
            if w == b"b":
                if nums.size != 3:
                    raise self.count_error(j, what, "3 numbers (R G B)")
                background = self.colour(j, nums, what)
            elif w == b"l":
                if nums.size not in (3, 6):
                    raise self.count_error(j, what, "3 numbers (X Y Z) or 6 (X Y Z R G B)")
                colour = np.array(self.colour(j, nums[3:], what)) if nums.size == 6 else np.ones(3)
                lights.append((nums[:3], colour))
            elif w == b"f":
                if nums.size != 8:
                    raise self.count_error(j, what, "8 numbers (R G B Kd Ks Shine T index_of_refraction)")
                fills.append((j, self.fill(j, nums, what)))
            elif w == b"s":
                if nums.size != 4:
                    raise self.count_error(j, what, "4 numbers (x y z radius)")
                if nums[3] <= 0:
                    raise self.error(int(self.kw[j]), what, self.radius_message(nums[3]))
                objects.append((j, "s", nums))
            elif w == b"c":
                if nums.size != 8:
                    raise self.count_error(j, what, "8 numbers (base x y z radius, apex x y z radius)")
                for r in (nums[3], nums[7]):
                    if r < 0:
                        raise self.error(int(self.kw[j]), what, self.radius_message(r))
                objects.append((j, "c", nums))
            else:
                raise self.error(int(self.kw[j]), what, f"unknown entity; expected {_EXPECTED}")
            at += 1
        if view is None:
            raise SceneError([FieldError(self.label, "", "no view entity \"v\"; expected one (the camera: v, "
                                                         "from, at, up, angle)")])
        poly_objects = self.polygons(np.flatnonzero(is_p))
        return self.build(view, view_j, background, lights, fills, objects, poly_objects)

    def colour(self, j: int, rgb: np.ndarray, what: str) -> list[float]:
        if (rgb < 0).any():
            raise self.error(int(self.kw[j]), what, f"expected colour components ≥ 0, got "
                                                    f"{' '.join(map(_fmt, rgb.tolist()))}")
        return rgb.tolist()

    def radius_message(self, r: float) -> str:
        if r < 0:
            return (f"radius {_fmt(r)}: expected ≥ 0; NFF's negative radii (inside-only surfaces) are not "
                    "supported")
        return f"radius {_fmt(r)}: expected a radius > 0"

    def fill(self, j: int, nums: np.ndarray, what: str) -> tuple[float, ...]:
        r, g, b, kd, ks, shine, t, ior = nums.tolist()
        self.colour(j, nums[:3], what)
        for name, x in (("Kd", kd), ("Ks", ks), ("T", t), ("index_of_refraction", ior)):
            if x < 0:
                raise self.error(int(self.kw[j]), what, f"{name} {_fmt(x)}: expected a number ≥ 0")
        if t > 1:
            raise self.error(int(self.kw[j]), what, f"T {_fmt(t)}: expected 0 ≤ T ≤ 1 (a transmitted fraction)")
        if t > 0 and ior <= 0:
            raise self.error(int(self.kw[j]), what, f"index_of_refraction {_fmt(ior)}: expected > 0 where T > 0")
        if shine <= 0 and ks > 0:
            raise self.error(int(self.kw[j]), what, f"Shine {_fmt(shine)}: expected a Phong power > 0 where Ks > 0")
        return (r, g, b, kd, ks, shine, t, ior)

    def polygons(self, js: np.ndarray) -> list[_Polygons]:
        """Every ``p``/``pp`` entity (indices ``js``), checked together: the vertex count is a whole number ≥ 3
        and the numbers after it are exactly that many vertices."""
        if js.size == 0:
            return []
        counts = self.counts[js]
        empty = counts == 0
        if empty.any():
            j = int(js[np.flatnonzero(empty)[0]])
            raise self.count_error(j, json_quote(self.word_of(j).decode()), "the vertex count")
        nv_f = self.nums[self.first_num[js]]
        patch = (self.ends[self.kw[js]] - self.starts[self.kw[js]]) == 2
        per = np.where(patch, 6, 3)
        bad_n = (nv_f != np.floor(nv_f)) | (nv_f < 3) | (nv_f > 2**31 - 1)
        if bad_n.any():
            k = int(np.flatnonzero(bad_n)[0])
            j = int(js[k])
            raise self.error(int(self.kw[j]) + 1, f"\"{self.word_of(j).decode()} {_fmt(nv_f[k])}\"",
                             f"expected a whole vertex count in [3, {2**31 - 1}]")
        nv = nv_f.astype(np.int64)
        wrong = counts - 1 != nv * per
        if wrong.any():
            k = int(np.flatnonzero(wrong)[0])
            j = int(js[k])
            found = int(counts[k]) - 1
            size = "vertices" if not patch[k] else "vertices with normals"
            after = int(self.kw[j]) + 1 + int(counts[k])
            whole, part = divmod(found, int(per[k]))
            got = f"{whole}" if part == 0 else f"{found} numbers ({whole} {size} and {part} more)"
            raise self.error(int(self.kw[j]), f"\"{self.word_of(j).decode()} {nv[k]}\"",
                             f"expected {nv[k]} {size}, found {got} before {self.word(after)}")
        # every vertex's first number, all at once: polygon k's vertex i starts at first_num + 1 + per·i
        start = self.first_num[js] + 1
        vstart = np.concatenate([[0], np.cumsum(nv)])
        owner = np.repeat(np.arange(js.size), nv)
        first = start[owner] + per[owner] * (np.arange(int(vstart[-1])) - vstart[owner])
        xyz = self.nums[first[:, None] + np.arange(3)]
        normals = None
        if patch.any():
            normals = np.zeros_like(xyz)
            pv = patch[owner]
            normals[pv] = self.nums[first[pv][:, None] + np.arange(3, 6)]
        return [_Polygons(js, patch, xyz, normals, vstart)]

    def build(self, view: dict[bytes, np.ndarray], view_j: int, background: list[float],
              lights: list[tuple[np.ndarray, np.ndarray]], fills: list[tuple[int, tuple[float, ...]]],
              objects: list[tuple[int, str, Any]], polys: list[_Polygons]) -> tuple[dict[str, Any], list[str]]:
        opts = self.options
        notes: list[str] = []
        vline = self.line(int(self.kw[view_j]))
        for key in (b"from", b"at", b"up", b"angle"):
            if key not in view:
                raise self.error(int(self.kw[view_j]), "\"v\"", f"missing \"{key.decode()}\"; expected from, at, "
                                                                 "up and angle (hither, resolution optional)")
        angle = float(view[b"angle"][0])
        if not 0.0 < angle < 180.0:
            raise self.error(int(self.kw[view_j]), "\"angle\"", f"expected 0 < angle < 180 degrees, got {_fmt(angle)}")
        width, height = DEFAULT_RESOLUTION
        if b"resolution" in view:
            res = view[b"resolution"]
            if (res != np.floor(res)).any() or (res < 1).any() or (res > 16384).any() or res[1] < 2:
                raise self.error(int(self.kw[view_j]), "\"resolution\"",
                                 f"expected whole numbers W ≥ 1 and H ≥ 2 (≤ 16384; NFF's angle spans the centres "
                                 f"of the first and last rows), got {' '.join(map(_fmt, res.tolist()))}")
            width, height = int(res[0]), int(res[1])
        half = math.tan(math.radians(angle) / 2.0)
        fov = 2.0 * math.degrees(math.atan(half * height / (height - 1)))
        if width != height:
            horiz = 2.0 * math.degrees(math.atan(half * (width - 1) / (height - 1))) if width > 1 else 0.0
            notes.append(f"line {vline}: resolution {width} × {height} is not square: the NFF angle {_fmt(angle)}° "
                         f"is taken as the vertical one (between the centres of the top and bottom rows); with "
                         f"square pixels the angle between the centres of the left and right columns is "
                         f"{horiz:.6g}°, not {_fmt(angle)}° (NFF assumes aspect 1)")
        nl = len(lights)
        rule = math.sqrt(max(nl, 1)) / (2.0 * max(nl, 1))
        i_light = rule if opts.light_intensity is None else opts.light_intensity
        i_amb = rule if opts.ambient is None else opts.ambient

        # materials: one per distinct f, named in order of first appearance (module doc)
        names: dict[tuple[float, ...], str] = {}
        materials: dict[str, dict[str, Any]] = {}
        fill_j = np.array([j for j, _ in fills], dtype=np.int64)
        fill_name: list[str] = []
        for _, values in fills:
            if values not in names:
                names[values] = f"f{len(names) + 1}"
                materials[names[values]] = self.material(values)
            fill_name.append(names[values])

        def material_at(j: np.ndarray) -> np.ndarray:
            """The index into ``names_list`` of the material of the objects at entity indices ``j``."""
            k = np.searchsorted(fill_j, j, side="left") - 1
            return np.where(k >= 0, fill_index[np.maximum(k, 0)] if fill_index.size else 0, -1)

        names_list = list(materials)
        fill_index = np.array([names_list.index(n) for n in fill_name], dtype=np.int64)
        used_default = False
        pset = polys[0] if polys else None
        if not objects and pset is None:
            raise SceneError([FieldError(self.label, "", "no objects; expected at least one s, p, pp or c")])
        obj_j = np.array([j for j, _, _ in objects], dtype=np.int64)
        obj_mat = material_at(obj_j)
        entries: list[tuple[int, Any]] = []  # (entity index, object dict or PolygonBlock)
        block_js: list[tuple[int, np.ndarray]] = []  # (first entity index, every entity index) of each block
        for (j, kind, nums), m in zip(objects, obj_mat.tolist(), strict=True):
            used_default |= m < 0
            mat = names_list[m] if m >= 0 else "default"
            if kind == "s":
                entries.append((j, {"type": "sphere", "center": nums[:3].tolist(), "radius": float(nums[3]),
                                    "material": mat}))
            else:
                base, r0, apex, r1 = nums[:3].tolist(), float(nums[3]), nums[4:7].tolist(), float(nums[7])
                if r0 == r1:
                    entries.append((j, {"type": "cylinder", "base": base, "apex": apex, "radius": r0,
                                        "material": mat}))
                else:
                    entries.append((j, {"type": "cone", "base": base, "base_radius": r0, "apex": apex,
                                        "apex_radius": r1, "material": mat}))
        if pset is not None:
            pmat = material_at(pset.js)
            if (pmat < 0).any():
                used_default = True
            all_names = names_list + ["default"]
            pmat = np.where(pmat < 0, len(names_list), pmat)
            # runs of consecutive polygons: no other object between them, patches and polygons apart
            run = np.searchsorted(obj_j, pset.js)
            cut = np.flatnonzero((np.diff(run) != 0) | (np.diff(pset.patch) != 0)) + 1
            for a, b in zip(np.concatenate([[0], cut]).tolist(), np.concatenate([cut, [pset.js.size]]).tolist(),
                            strict=True):
                v0, v1 = int(pset.vstart[a]), int(pset.vstart[b])
                nrm = pset.normals[v0:v1] if pset.normals is not None and pset.patch[a] else None
                block_js.append((int(pset.js[a]), pset.js[a:b]))
                entries.append((int(pset.js[a]), PolygonBlock(
                    vertices=pset.xyz[v0:v1], offsets=pset.vstart[a:b + 1] - v0, materials=tuple(all_names),
                    material_index=pmat[a:b].astype(np.int32), normals=nrm)))
        if used_default:
            materials["default"] = self.material(DEFAULT_FILL)
        entries.sort(key=lambda e: e[0])
        objs = [e for _, e in entries]
        # the entity of each object of the scene, in order (errors of the validator name object[k]: its line)
        of_block = dict(block_js)
        self.object_entity = np.concatenate([of_block[j] if isinstance(e, PolygonBlock) else np.array([j])
                                             for j, e in entries]).astype(np.int64)
        eye, look_at = view[b"from"], view[b"at"]
        if b"hither" in view:
            notes.extend(self.hither_notes(float(view[b"hither"][0]), eye, look_at, objects, pset, vline))
        d: dict[str, Any] = {
            "scene": {"name": self.name, "description": "", "max_depth": opts.max_depth, "ambient": [i_amb] * 3,
                      "background": background},
            "camera": {"eye": eye.tolist(), "look_at": look_at.tolist(), "up": view[b"up"].tolist(), "fov": fov,
                       "width": width, "height": height, "samples": 1},
            "light": [{"position": p.tolist(), "intensity": (c * i_light).tolist(), "attenuation": [1.0, 0.0, 0.0]}
                      for p, c in lights],
            "material": materials,
            "object": objs,
        }
        return d, notes

    def material(self, values: tuple[float, ...]) -> dict[str, Any]:
        r, g, b, kd, ks, shine, t, ior = values
        n = self.options.shine_to_n * shine if shine > 0 else self.options.shine_to_n  # Shine ≤ 0 only where Ks = 0
        return {"color": [r, g, b], "ka": kd, "kd": kd, "ks": ks, "n": n, "kr": ks, "kt": t, "ior": ior}

    def hither_notes(self, hither: float, eye: np.ndarray, look_at: np.ndarray,
                     objects: list[tuple[int, str, Any]], polys: _Polygons | None, vline: int) -> list[str]:
        """A note naming the objects that a hither plane at ``hither`` would clip (depth interval along the view
        direction meets (0, hither)); rtbench's engines trace from the eye, without a near plane."""
        if hither <= 0:
            return []
        with np.errstate(all="ignore"):  # coordinates are bounded by the validator, which runs after the reader
            return self._hither_notes(hither, eye, look_at, objects, polys, vline)

    def _hither_notes(self, hither: float, eye: np.ndarray, look_at: np.ndarray,
                      objects: list[tuple[int, str, Any]], polys: _Polygons | None, vline: int) -> list[str]:
        view = look_at - eye
        length = float(np.linalg.norm(view))
        if length == 0.0:
            return []
        w = view / length
        near: list[int] = []
        for j, kind, nums in objects:
            if kind == "s":
                dc = float((nums[:3] - eye) @ w)
                lo, hi = dc - nums[3], dc + nums[3]
            else:
                d0, d1 = float((nums[:3] - eye) @ w), float((nums[4:7] - eye) @ w)
                r = max(float(nums[3]), float(nums[7]))
                lo, hi = min(d0, d1) - r, max(d0, d1) + r
            if lo < hither and hi > 0:
                near.append(j)
        if polys is not None:  # every polygon's depth interval from its vertices, all at once
            depth = (polys.xyz - eye) @ w
            lo_p = np.minimum.reduceat(depth, polys.vstart[:-1])
            hi_p = np.maximum.reduceat(depth, polys.vstart[:-1])
            near.extend(polys.js[(lo_p < hither) & (hi_p > 0)].tolist())
        if not near:
            return []
        near.sort()
        first = self.line(int(self.kw[near[0]]))
        return [f"line {vline}: hither {_fmt(hither)}: {len(near)} object{'s are' if len(near) > 1 else ' is'} "
                f"nearer the eye than the hither plane (first on line {first}); a renderer that clips at hither "
                "would cut them, rtbench's engines do not (rays start at the eye)"]


@dataclass(frozen=True)
class _Polygons:
    """Every p/pp entity of a file as arrays: entity indices, patch flags, vertices (V, 3), normals (V, 3) (rows
    of p polygons unused) or None, and each polygon's first vertex (P + 1,)."""

    js: np.ndarray
    patch: np.ndarray
    xyz: np.ndarray
    normals: np.ndarray | None
    vstart: np.ndarray


def json_quote(s: str) -> str:
    """``"s"`` with JSON escapes (a token as an error message shows it)."""
    import json

    return json.dumps(s, ensure_ascii=False)


# ---------------------------------------------------------------------------------------------------------
# Writing: a Scene as NFF, for programs that read NFF (command engines with ``input = "nff"``)


class NffInexpressible(ValueError):
    """The scene says something NFF (read with the default mapping of the module doc) cannot: ``reasons``."""

    def __init__(self, reasons: list[str]):
        self.reasons = reasons
        super().__init__("; ".join(reasons))


#: Relative tolerance of the ambient condition ``I_a·ka = I_A·kd``: the two sides are products of two rounded
#: numbers, so an exactly expressible scene meets it to a few ulps (2⁻⁵² ≈ 2.2e-16 each); 1e-12 is far above
#: that and far below any difference an image could show.
AMBIENT_RTOL = 1e-12


def _num(x: float) -> str:
    """A float as the shortest decimal that reads back to the same float64 (``repr``)."""
    return repr(float(x))


def _light_colour(intensity: float, rule: float) -> float:
    """A colour component c ≥ 0 with ``c·rule == intensity`` in float64 (the reader's product), or NaN."""
    if intensity == 0.0:
        return 0.0
    c = intensity / rule
    for cand in (c, math.nextafter(c, math.inf), math.nextafter(c, 0.0)):
        if cand * rule == intensity:
            return cand
    return math.nan


def nff_reasons(scene: Scene) -> list[str]:
    """Why NFF (read with the default mapping) cannot say ``scene`` (empty: it can)."""
    from harness.scene.model import Cone, Cylinder, Mesh, Plane, Polygon, Sphere

    reasons: list[str] = []
    planes = [k for k, o in enumerate(scene.objects) if isinstance(o, Plane)]
    if planes:
        reasons.append(f"infinite planes (object {', '.join(map(str, planes[:5]))}): NFF has none, and a large "
                       "polygon is not the same scene")
    other = [k for k, o in enumerate(scene.objects)
             if not isinstance(o, Sphere | Plane | Polygon | Mesh | Cylinder | Cone)]
    if other:
        reasons.append(f"objects of types NFF's writer does not know (object {other[0]})")
    even = [k for k, o in enumerate(scene.objects) if isinstance(o, Cone) and o.base_radius == o.apex_radius]
    if even:
        reasons.append(f"a cone with equal radii (object {', '.join(map(str, even[:5]))}): NFF's c with equal "
                       "radii reads back as a cylinder, another object of the scene model")
    if scene.ray_attenuation is not None:
        reasons.append("ray_attenuation: NFF has no distance attenuation of reflected or refracted rays")
    if any(tuple(li.attenuation) != (1.0, 0.0, 0.0) for li in scene.lights):
        reasons.append("light attenuation: NFF's lights have none")
    if (scene.uses_reflection or scene.uses_refraction) and scene.max_depth != DEFAULT_MAX_DEPTH:
        reasons.append(f"max_depth {scene.max_depth} with reflection or refraction: an NFF reader traces "
                       f"{DEFAULT_MAX_DEPTH} generations (SPD Readme rule 7)")
    if scene.camera.samples != 1:
        reasons.append(f"samples {scene.camera.samples}: NFF has one ray per pixel (declare supersample = true)")
    if scene.camera.height < 2:
        reasons.append("an image of one row: NFF's angle spans the centres of the first and last rows")
    nl = max(len(scene.lights), 1)
    rule = math.sqrt(nl) / (2.0 * nl)
    for i, li in enumerate(scene.lights):
        if any(math.isnan(_light_colour(x, rule)) for x in li.intensity):
            reasons.append(f"light[{i}].intensity: no colour c gives c × {rule!r} (sqrt(L)/(2L)) exactly")
    amb = scene.ambient
    if not amb[0] == amb[1] == amb[2]:
        reasons.append("a coloured ambient: NFF's ambient (sqrt(L)/(2L)) is grey")
    for m in scene.used_materials():
        if m.kr != m.ks:
            reasons.append(f"material {m.name}: kr {m.kr!r} ≠ ks {m.ks!r} (NFF's Ks is both)")
        # the ambient term I_a·ka·O_d must be NFF's I_A·Kd·O_d with Kd = kd (the diffuse term fixes Kd·O_d)
        lhs, rhs = amb[0] * m.ka, rule * m.kd
        if max(m.color) > 0 and abs(lhs - rhs) > AMBIENT_RTOL * max(abs(lhs), abs(rhs)):
            reasons.append(f"material {m.name}: ambient {amb[0]!r} × ka {m.ka!r} ≠ sqrt(L)/(2L) {rule!r} × kd "
                           f"{m.kd!r} (an NFF reader reflects the rule's ambient with ka = Kd)")
    return reasons


def scene_to_nff(scene: Scene) -> str:
    """The scene as NFF text that the reader (default options) reads back to the same lecture-model scene: every
    number as ``repr`` (exact), the fov as NFF's angle between row centres, each light's intensity as the colour
    that the rule's sqrt(L)/(2L) scales back to it exactly, Shine = n/4 (exact: a power of two). Raises
    :class:`NffInexpressible` with every reason (:func:`nff_reasons`) when NFF cannot say the scene. A cylinder
    or cone is ``c`` in NFF.TXT's layout (the keyword, then base x y z radius and apex x y z radius on a line
    each; equal radii read back as a cylinder)."""
    from harness.scene.model import Cone, Cylinder, Mesh, Polygon, Sphere

    reasons = nff_reasons(scene)
    if reasons:
        raise NffInexpressible(reasons)
    cam = scene.camera
    h = cam.height
    angle = 2.0 * math.degrees(math.atan(math.tan(math.radians(cam.fov) / 2.0) * (h - 1) / h))
    v3 = lambda p: " ".join(_num(x) for x in p)  # noqa: E731
    out = [f"# {scene.name}: written by rtbench (harness/scene/nff_format.py)", "v", f"from {v3(cam.eye)}",
           f"at {v3(cam.look_at)}", f"up {v3(cam.up)}", f"angle {_num(angle)}", "hither 0",
           f"resolution {cam.width} {h}", f"b {v3(scene.background)}"]
    nl = max(len(scene.lights), 1)
    rule = math.sqrt(nl) / (2.0 * nl)
    for li in scene.lights:
        out.append(f"l {v3(li.position)} {v3([_light_colour(x, rule) for x in li.intensity])}")
    current: str | None = None

    def fill(name: str) -> None:
        nonlocal current
        if name != current:
            m = scene.materials[name]
            out.append(f"f {v3(m.color)} {_num(m.kd)} {_num(m.ks)} {_num(m.n / SHINE_TO_N)} {_num(m.kt)} "
                       f"{_num(m.ior)}")
            current = name

    for o in scene.objects:
        if isinstance(o, Sphere):
            fill(o.material)
            out.append(f"s {v3(o.center)} {_num(o.radius)}")
        elif isinstance(o, Cylinder | Cone):
            fill(o.material)
            out += ["c", f"{v3(o.base)} {_num(o.base_radius)}", f"{v3(o.apex)} {_num(o.apex_radius)}"]
        elif isinstance(o, Polygon):
            fill(o.material)
            out.append(f"p {len(o.vertices)}")
            out.extend(v3(p) for p in o.vertices)
        elif isinstance(o, Mesh):  # each triangle is a polygon of the lecture model (README "Meshes")
            v, t = o.geometry.vertices, o.geometry.triangles
            names = o.triangle_materials or (o.material,) * len(t)
            for tri, name in zip(t.tolist(), names, strict=True):
                fill(name)
                out.append("p 3")
                out.extend(v3(v[i]) for i in tri)
    return "\n".join(out) + "\n"
