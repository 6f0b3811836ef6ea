"""Mitsuba lecture mode's planted bugs (``rtbench selftest``): the scene converter, the adapter and the Whitted
integrator broken the way a port would.

Collected by :mod:`harness.mutations.catalogue` (hook ``mutants`` of this engine's spec); the rules for writing
them are in that module's doc and docs/TEAM.md.
"""

from __future__ import annotations

from harness.mutations.mutant import Mutant, Patch

_MI_DICT = "harness/engines/mitsuba/converter.py"
_MI_INT = "harness/engines/mitsuba/whitted.py"
_MI_ADAPTER = "harness/engines/mitsuba/adapter.py"

MUTANTS: tuple[Mutant, ...] = (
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
    # -- a concave polygon (issue 26): a fan from vertex 0 covers the gaps between concave-gear's teeth (a fan is
    # right only for a polygon star-shaped from that vertex, as every convex one is)
    Mutant("mitsuba-concave-polygon-fan", "a concave polygon fan-triangulated from vertex 0 for Mitsuba (not "
           "ear-clipped)", "mitsuba", "concave-gear",
           (Patch(_MI_DICT, "faces += [(base + a, base + b_, base + c) for a, b_, c in triangulate(poly)]",
                  "faces += [(base, base + i, base + i + 1) for i in range(1, len(poly.vertices) - 1)]"),)),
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
    Mutant("mitsuba-mesh-winding-reversed", "a mesh's triangles written clockwise (si.n points inward: entering "
           "and leaving swap)", "mitsuba", "glass-mesh",
           (Patch(_MI_DICT, 'lines += [f"3 {a} {b_} {c}" for a, b_, c in tri.tolist()]',
                  'lines += [f"3 {a} {c} {b_}" for a, b_, c in tri.tolist()]'),)),
    # Vertex normals written raw would be an *equivalent* mutant here: Mitsuba's PLY loader normalises each vertex
    # normal itself (a loaded (0, 0, 3) reads back as (0, 0, 1)), as POV-Ray's parser does; the raw-normal bug is
    # planted where the normals reach a program raw, the command engine's JSON (tests/harness/engines/command/
    # test_proofs.py, the numpy fixture interpolating them unnormalised).
    Mutant("mitsuba-shading-normal-ignored", "smooth patches shaded with the geometric normal si.n (flat)",
           "mitsuba", "smooth-patches",
           (Patch(_MI_INT, "ns = mi.Normal3f(si.sh_frame.n) if self.shading_normals else ng", "ns = ng"),)),
    # -- open cones (issue 26): the PLY Mitsuba renders is built apart from the emulation's mesh (from the scene's
    # own cone), so a converter that tessellates the wrong cone fails against its own proof
    Mutant("mitsuba-cone-radii-swapped", "a cone's base and apex radii swapped in the tessellated PLY", "mitsuba",
           "open-cones",
           (Patch(_MI_DICT, "verts, tris = cone_mesh(o)\n",
                  "verts, tris = cone_mesh(replace(o, base_radius=o.apex_radius, apex_radius=o.base_radius))\n"),),
           clean_statuses=("expected-deviation",)),
)
