"""The lecture-model Whitted integrator, written in Python on Mitsuba 3's API (``rtbench_whitted``).

Import this module only **after** ``mi.set_variant(...)``: Mitsuba's Python plugin base classes
(``mi.SamplingIntegrator``, ``mi.BSDF``) exist only once a variant is set. :func:`register` registers two
plugins under *distinct* names (an integrator and a BSDF registered under one name silently overwrite each
other):

==========================  ===================================================================================
plugin                      role
==========================  ===================================================================================
``rtbench_whitted``         integrator: properties ``max_depth``, ``ambient`` (I_a), ``background``,
                            ``light_count`` and per light ``light_<i>_position`` / ``_intensity`` /
                            ``_attenuation`` (c1, c2, c3); optional ``ray_attenuation`` (c1, c2, c3),
                            ``shading_normals`` (bool: shade with ``si.sh_frame.n``)
``rtbench_lecture_material``  BSDF that only *carries* a lecture material (``color`` O_d, ``ka``, ``kd``,
                            ``ks``, ``n``, ``kr``, ``kt``, ``ior``); the integrator reads them per hit with
                            ``si.bsdf().eval_attribute_3/1`` (a virtual call, so they follow the hit shape)
==========================  ===================================================================================

The model (docs/TEAM.md), per hit with geometric normal ``n_g`` (``si.n``: Mitsuba's geometric normal, outward
for spheres, right-hand rule for meshes) and shading normal ``n_s`` (``si.sh_frame.n``: the normalised
interpolation of a mesh's vertex normals — the converter writes them unit, as the lecture rule normalises each
first — and ``si.n`` on every other shape):

    I = I_a ka O_d + Σ_i S_i f_att,i I_p,i [kd O_d (N·L_i) + ks max(N·H_i, 0)^n] + kr I_r + kt I_t

* ``N = n_s`` flipped to face ``V = -d`` by its own sign; ``n_g`` decides entering/leaving and the side new
  rays start on, nothing else (README "Smooth patches": POV-Ray 3.7's rules, no terminator or wrong-side fix);
  a light with ``N·L ≤ 0`` adds nothing; ``H = normalize(L + V)``;
* ``f_att = min(1, 1/(c1 + c2 d + c3 d²))``;
* ``S_i`` = product of ``kt`` of every surface crossing on the straight segment to the light (a loop of
  ``ray_intersect`` calls that steps past each crossing);
* reflection ``r = d - 2(d·N)N``, untinted, weight ``kr``; refraction by Snell about ``N`` with ``eta = 1/ior``
  entering (``d·n_g < 0``) and ``eta = ior`` leaving, weight ``kt``; on total internal reflection (POV-Ray 3.7's rule,
  the team convention) the surface reflects everything: ``kr I_r + kt I_t`` becomes one mirror ray of weight 1;
  secondary rays only while generation < ``max_depth``;
* a ray that misses returns ``background``;
* with ``ray_attenuation`` (the scene's ``[scene] ray_attenuation``), a reflected or refracted ray's radiance
  (its whole subtree) is weighted by ``w(d) = min(1, 1/(c1 + c2 d + c3 d²))``, d = ``si.t`` (unit directions),
  and by ``w(∞)`` (0 when c2 or c3 > 0, else min(1, 1/c1)) on a miss; primary and shadow rays are not.
  Without the property the traced kernel is the unchanged one (:meth:`WhittedIntegrator._ray_weight`).

The ray tree is evaluated depth-first with an explicit stack of ``max_depth + 2`` slots (loop-state variables
indexed by select chains in JIT variants, a Python list in scalar variants) inside one loop, so any
``max_depth`` compiles to one loop body (no 2^L unrolling). Every
I_r/I_t contribution is accumulated as (product of kr/kt weights) × local shading, which equals the recursive
sum. New rays (secondary and shadow) start at the hit point ``p = o + t·d`` pushed along the geometric normal
to the side the new ray leaves towards, by ``δ = OFFSET_REL·(‖p‖∞ + ‖o‖∞ + t)`` (a float32 error bound of
``p``, pbrt's ``OffsetRayOrigin`` idea; the reference tracer does the same in float64). Not along the new ray:
an offset along the ray of a fixed 1e-4·(1 + ‖p‖∞) jumped over surfaces closer than that along the ray — at a
wall's foot a shadow ray started beyond the wall and the light leaked through it (the ``attenuation`` and
``facing-mirrors`` scenes at 320×240). Not Mitsuba's ``spawn_ray``: its offset (~1e-4·(1 + ‖p‖∞) along the
normal) visibly shifts grazing refracted rays.
"""

from __future__ import annotations

from typing import Any

import drjit as dr
import mitsuba as mi

INTEGRATOR_NAME = "rtbench_whitted"
BSDF_NAME = "rtbench_lecture_material"

#: Clearance of secondary and shadow ray origins from the surface they leave, × (‖p‖∞ + ‖o‖∞ + t): 16 float32
#: ulps (2⁻²⁴ each) of the magnitudes that make up ``p = o + t·d``.
OFFSET_REL = 16 * 2.0**-24
#: At most this × the clearance is travelled along the new ray; the rest (grazing rays) along the normal.
ALONG_MAX = 2.0

_MATERIAL_KEYS = ("ka", "kd", "ks", "n", "kr", "kt", "ior")
#: The integrator's AOVs: rays traced per film sample, by kind, counted by the reference tracer's rules
#: (reference_tracer/whitted.py): one primary; one shadow ray per light test (light with non-zero intensity,
#: N·L > 0, kd > 0 or ks > 0), however many transparent crossings it walks; a reflected ray where kr > 0
#: and generation < max_depth, plus the TIR mirror ray; a refracted ray where kt > 0 without TIR. The film
#: holds them as extra channels after RGB (box filter, 1 sample per film pixel: the per-pixel value is the
#: exact integer count); the worker sums them (RAY_KINDS order).
#: ``rays_<kind>`` for harness.engines.mitsuba.adapter.RAY_KINDS (that module reads them in the parent process,
#: which never imports this one).
RAY_AOVS = ("rays_primary", "rays_shadow", "rays_reflected", "rays_refracted")


def _prop_vec(props: mi.Properties, key: str, default: tuple[float, float, float]) -> tuple[float, ...]:
    if not props.has_property(key):
        return default
    v = props[key]
    return (float(v[0]), float(v[1]), float(v[2]))


class LectureMaterial(mi.BSDF):
    """Carries one lecture material; scatters nothing (the integrator does all the shading)."""

    def __init__(self, props: mi.Properties):
        super().__init__(props)
        self.color = mi.Color3f(*_prop_vec(props, "color", (1.0, 1.0, 1.0)))
        self.values = {k: float(props.get(k, 1.0 if k in ("n", "ior") else 0.0)) for k in _MATERIAL_KEYS}
        self.m_flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
        self.m_components = [self.m_flags]

    def has_attribute(self, name: str, active: Any = True) -> bool:
        return name == "color" or name in self.values

    def eval_attribute_3(self, name: str, si: mi.SurfaceInteraction3f, active: Any = True) -> mi.Color3f:
        if name == "ka_kd_ks":
            return mi.Color3f(self.values["ka"], self.values["kd"], self.values["ks"])
        if name == "n_kr_kt":
            return mi.Color3f(self.values["n"], self.values["kr"], self.values["kt"])
        return mi.Color3f(self.color)

    def eval_attribute_1(self, name: str, si: mi.SurfaceInteraction3f, active: Any = True) -> mi.Float:
        return mi.Float(self.values.get(name, 0.0))

    def sample(self, ctx, si, sample1, sample2, active=True):  # noqa: ANN001 - Mitsuba's signature
        return mi.BSDFSample3f(), mi.Color3f(0.0)

    def eval(self, ctx, si, wo, active=True):  # noqa: ANN001
        return mi.Color3f(0.0)

    def pdf(self, ctx, si, wo, active=True):  # noqa: ANN001
        return mi.Float(0.0)

    def to_string(self) -> str:
        return f"LectureMaterial[color={self.color}, {self.values}]"


def _read(slots: list[Any], idx: Any, jit: bool) -> Any:
    """``slots[idx]`` for a per-lane index (a select chain in JIT variants: plain loop state)."""
    if not jit:
        return slots[int(idx)]
    out = slots[0]
    for k in range(1, len(slots)):
        out = dr.select(idx == k, slots[k], out)
    return out


def _write(slots: list[Any], idx: Any, value: Any, jit: bool) -> list[Any]:
    """A copy of ``slots`` with ``slots[idx] = value`` (per lane)."""
    if not jit:
        new = list(slots)
        new[int(idx)] = value
        return new
    return [dr.select(idx == k, value, old) for k, old in enumerate(slots)]


class WhittedIntegrator(mi.SamplingIntegrator):
    """Whitted ray tracing of the lecture model (see the module docstring)."""

    def __init__(self, props: mi.Properties):
        super().__init__(props)
        self.max_depth = int(props.get("max_depth", 4))
        self.ambient = mi.Color3f(*_prop_vec(props, "ambient", (0.0, 0.0, 0.0)))
        self.background = mi.Color3f(*_prop_vec(props, "background", (0.0, 0.0, 0.0)))
        self.lights = []
        for i in range(int(props.get("light_count", 0))):
            pos = _prop_vec(props, f"light_{i}_position", (0.0, 0.0, 0.0))
            inten = _prop_vec(props, f"light_{i}_intensity", (1.0, 1.0, 1.0))
            att = _prop_vec(props, f"light_{i}_attenuation", (1.0, 0.0, 0.0))
            self.lights.append((pos, inten, att))
        self.ray_att = (_prop_vec(props, "ray_attenuation", (1.0, 0.0, 0.0))
                        if props.has_property("ray_attenuation") else None)
        #: shade with si.sh_frame.n (the scene has smooth shapes); else with si.n, as before issue 26
        self.shading_normals = bool(props.get("shading_normals", False))
        self.jit = dr.is_jit_v(mi.Float)

    # -- helpers ---------------------------------------------------------------------------------------
    def _attr3(self, si: mi.SurfaceInteraction3f, name: str, hit: mi.Bool) -> mi.Color3f:
        """A material triple of the hit shape (0 on a miss; scalar variants have no null-safe calls)."""
        if self.jit:
            return si.bsdf().eval_attribute_3(name, si, hit)
        return si.bsdf().eval_attribute_3(name, si, hit) if hit else mi.Color3f(0.0)

    def _attr1(self, si: mi.SurfaceInteraction3f, name: str, hit: mi.Bool) -> mi.Float:
        if self.jit:
            return si.bsdf().eval_attribute_1(name, si, hit)
        return si.bsdf().eval_attribute_1(name, si, hit) if hit else mi.Float(0.0)

    def _ray_weight(self, w: mi.Float, g: mi.UInt32, hit: mi.Bool, t: mi.Float) -> mi.Float:
        """``w`` × the distance attenuation of a secondary ray (generation ``g`` > 1) whose segment to its hit
        is ``t`` (module docstring); ``w`` itself when the scene has no ``ray_attenuation`` (decided here, in
        Python, so that such a scene traces exactly the kernel it always did)."""
        if self.ray_att is None:
            return w
        c1, c2, c3 = self.ray_att
        w_inf = 0.0 if (c2 > 0.0 or c3 > 0.0) else min(1.0, 1.0 / c1)
        t_hit = dr.select(hit, t, 0.0)  # a miss's t is inf: keep inf·0 (NaN) out of the unselected branch
        w_hit = 1.0 / dr.maximum(c1 + c2 * t_hit + c3 * t_hit * t_hit, 1.0)  # = min(1, 1/denominator)
        return w * dr.select(g > 1, dr.select(hit, w_hit, w_inf), 1.0)

    @staticmethod
    def _delta(p: mi.Point3f, o: mi.Point3f, t: mi.Float) -> mi.Float:
        """The error bound of the hit point ``p = o + t·d`` (see the module docstring)."""
        return OFFSET_REL * (dr.max(dr.abs(p)) + dr.max(dr.abs(o)) + t)

    @staticmethod
    def _spawn(p: mi.Point3f, ng: mi.Normal3f, delta: mi.Float, w: mi.Vector3f) -> mi.Point3f:
        """The origin of a new ray of unit direction ``w`` from ``p``: ``delta`` clear of the surface (unit
        geometric normal ``ng``) on the side ``w`` leaves to. Along ``w`` (the ray's line stays exact) by at
        most ``ALONG_MAX·delta``; what that leaves of the clearance (grazing ``w``) along the normal."""
        c = dr.abs(dr.dot(w, ng))
        t_along = delta * dr.minimum(ALONG_MAX, 1.0 / dr.maximum(c, 1e-30))
        rest = dr.maximum(delta - t_along * c, 0.0)
        return p + w * t_along + ng * dr.select(dr.dot(w, ng) >= 0.0, rest, -rest)

    @dr.syntax
    def _transmission(self, scene: mi.Scene, p: mi.Point3f, ng: mi.Normal3f, delta: mi.Float,
                      light: mi.Point3f, ldir: mi.Vector3f, active: mi.Bool) -> mi.Float:
        """S_i: the product of kt over the surface crossings between ``p`` and the light (straight segment
        along ``ldir``; after each crossing the search restarts just beyond that surface)."""
        trans = mi.Float(1.0)
        o = self._spawn(p, ng, delta, ldir)
        remaining = dr.dot(light - o, ldir) * (1.0 - 1e-6)
        searching = mi.Bool(active)
        while searching:
            si = scene.ray_intersect(mi.Ray3f(mi.Ray3f(o, ldir), remaining), searching)  # (o, d, maxt)
            hit = searching & si.is_valid()
            kt = self._attr1(si, "kt", hit)
            trans = dr.select(hit, trans * kt, trans)
            p_hit = o + ldir * si.t
            o_next = self._spawn(p_hit, mi.Normal3f(si.n), self._delta(p_hit, o, si.t), ldir)
            o = dr.select(hit, o_next, o)
            remaining = dr.select(hit, dr.dot(light - o, ldir) * (1.0 - 1e-6), remaining)
            searching = hit & (trans > 0.0) & (remaining > 0.0)
        return dr.select(active, trans, 0.0)

    def _local(self, scene: mi.Scene, p: mi.Point3f, d: mi.Vector3f, nrm: mi.Normal3f, ng: mi.Normal3f,
               delta: mi.Float, color: mi.Color3f, ka_kd_ks: mi.Color3f, n_kr_kt: mi.Color3f,
               hit: mi.Bool) -> tuple[mi.Color3f, mi.Float]:
        """Ambient + Σ lights of the lecture model at a hit (N already faces the ray; ``ng``, ``delta``: the
        geometric normal and the error bound for spawning the shadow rays), and the number of shadow rays
        traced: one per light with non-zero intensity and N·L > 0 on a surface with kd > 0 or ks > 0 (the
        reference tracer's rule: no shadow ray where nothing would be lit)."""
        ka, kd, ks = ka_kd_ks.x, ka_kd_ks.y, ka_kd_ks.z
        shininess = n_kr_kt.x
        result = self.ambient * ka * color
        shadow_rays = mi.Float(0.0)
        view = -d
        shades = hit & ((kd > 0.0) | (ks > 0.0))
        for pos, inten, att in self.lights:
            if not any(c != 0.0 for c in inten):
                continue
            light = mi.Point3f(*pos)
            lvec = light - p
            dist = dr.norm(lvec)
            ldir = lvec / dist
            n_dot_l = dr.dot(nrm, ldir)
            lit = shades & (n_dot_l > 0.0)
            shadow_rays = shadow_rays + dr.select(lit, 1.0, 0.0)
            s = self._transmission(scene, p, ng, delta, light, ldir, lit)
            c1, c2, c3 = att
            f_att = dr.minimum(1.0, 1.0 / (c1 + c2 * dist + c3 * dist * dist))
            h = dr.normalize(ldir + view)
            n_dot_h = dr.maximum(dr.dot(nrm, h), 0.0)
            spec = ks * dr.power(n_dot_h, shininess) if self.jit else ks * (n_dot_h ** shininess)
            term = (kd * color * n_dot_l + spec) * mi.Color3f(*inten) * (s * f_att)
            result = result + dr.select(lit, term, 0.0)
        return result, shadow_rays

    # -- the ray tree --------------------------------------------------------------------------------
    @dr.syntax
    def sample(self, scene: mi.Scene, sampler: mi.Sampler, ray: mi.RayDifferential3f,
               medium: mi.Medium = None, active: mi.Bool = True) -> tuple[mi.Color3f, mi.Bool, list]:
        # The stack of pending rays (origin, direction, weight, generation) is a fixed set of slots held in
        # the loop state. (dr.alloc_local would be the natural choice, but in Mitsuba kernels its contents
        # were corrupted across scene.ray_intersect calls with drjit 1.5/LLVM 19.)
        size = self.max_depth + 2
        jit = self.jit
        st_o = [mi.Point3f(ray.o)] + [mi.Point3f(0.0) for _ in range(size - 1)]
        st_d = [mi.Vector3f(ray.d)] + [mi.Vector3f(0.0) for _ in range(size - 1)]
        st_w = [mi.Float(1.0)] + [mi.Float(0.0) for _ in range(size - 1)]
        st_g = [mi.UInt32(1)] + [mi.UInt32(0) for _ in range(size - 1)]
        top = dr.select(active, mi.UInt32(1), mi.UInt32(0))
        radiance = mi.Color3f(0.0)
        max_depth = mi.UInt32(self.max_depth)
        # rays by kind, counted by the reference tracer's rules (see RAY_AOVS)
        n_shadow = mi.Float(0.0)
        n_reflected = mi.Float(0.0)
        n_refracted = mi.Float(0.0)

        while top > 0:
            top = top - 1
            o = _read(st_o, top, jit)
            d = _read(st_d, top, jit)
            w = _read(st_w, top, jit)
            g = _read(st_g, top, jit)
            si = scene.ray_intersect(mi.Ray3f(o, d))
            hit = si.is_valid()
            w = self._ray_weight(w, g, hit, si.t)
            p = o + d * si.t  # not si.p: the rectangle rebuilds si.p from its uv (too coarse when huge)
            color = self._attr3(si, "color", hit)
            ka_kd_ks = self._attr3(si, "ka_kd_ks", hit)
            n_kr_kt = self._attr3(si, "n_kr_kt", hit)
            ior = dr.select(hit, self._attr1(si, "ior", hit), 1.0)
            ng = mi.Normal3f(si.n)
            entering = dr.dot(d, ng) < 0.0
            # the shading normal N_s (the interpolated vertex normal on a mesh with vertex normals, si.n on
            # every other shape) flipped to face the ray by its own sign (README "Smooth patches"); a scene
            # without smooth shapes reads si.n only (a rectangle's sh_frame.n differs from it in the last bits)
            ns = mi.Normal3f(si.sh_frame.n) if self.shading_normals else ng
            nrm = dr.select(dr.dot(d, ns) < 0.0, ns, -ns)
            delta = self._delta(p, o, si.t)
            local, shadow_rays = self._local(scene, p, d, nrm, ng, delta, color, ka_kd_ks, n_kr_kt, hit)
            n_shadow = n_shadow + shadow_rays
            radiance = radiance + w * dr.select(hit, local, self.background)

            kr, kt = n_kr_kt.y, n_kr_kt.z
            can_branch = hit & (g < max_depth)
            cos_i = -dr.dot(d, nrm)
            refl = dr.normalize(d + 2.0 * cos_i * nrm)
            # transmitted ray (Snell); on TIR the mirror ray of weight 1 replaces both kr·I_r and kt·I_t
            eta = dr.select(entering, 1.0 / ior, ior)
            k = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
            refr = dr.normalize(eta * d + (eta * cos_i - dr.sqrt(dr.maximum(k, 0.0))) * nrm)
            tir = (k < 0.0) & (kt > 0.0)
            no_tir = (k >= 0.0) | (kt <= 0.0)  # not ~tir: in scalar variants these are Python bools
            trans_dir = dr.select(tir, refl, refr)
            trans_w = dr.select(tir, w, w * kt)
            push_t = can_branch & (kt > 0.0)
            push_r = can_branch & (kr > 0.0) & no_tir
            # Unconditional writes, conditional pushes: the slot at ``top`` is free either way.
            st_o = _write(st_o, top, self._spawn(p, ng, delta, trans_dir), jit)
            st_d = _write(st_d, top, trans_dir, jit)
            st_w = _write(st_w, top, trans_w, jit)
            st_g = _write(st_g, top, g + 1, jit)
            top = dr.select(push_t, top + 1, top)
            st_o = _write(st_o, top, self._spawn(p, ng, delta, refl), jit)
            st_d = _write(st_d, top, refl, jit)
            st_w = _write(st_w, top, w * kr, jit)
            st_g = _write(st_g, top, g + 1, jit)
            top = dr.select(push_r, top + 1, top)
            n_reflected = n_reflected + dr.select(push_r | (push_t & tir), 1.0, 0.0)
            n_refracted = n_refracted + dr.select(push_t & no_tir, 1.0, 0.0)
        primary = dr.select(active, 1.0, 0.0)
        return radiance, mi.Bool(True), [mi.Float(primary), n_shadow, n_reflected, n_refracted]

    def aov_names(self) -> list[str]:
        return list(RAY_AOVS)

    def to_string(self) -> str:
        return f"WhittedIntegrator[max_depth={self.max_depth}, lights={len(self.lights)}]"


_registered = False


def register() -> None:
    """Register ``rtbench_whitted`` and ``rtbench_lecture_material`` (once per process, after set_variant)."""
    global _registered
    if _registered:
        return
    mi.register_bsdf(BSDF_NAME, lambda props: LectureMaterial(props))
    mi.register_integrator(INTEGRATOR_NAME, lambda props: WhittedIntegrator(props))
    _registered = True
