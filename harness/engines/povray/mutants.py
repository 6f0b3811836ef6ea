"""POV-Ray's planted bugs (``rtbench selftest``): the SDL converter's mappings broken the way a port would.

Collected by :mod:`harness.mutations.catalogue` (hook ``mutants`` of this engine's spec); the rules for writing
them are in that module's doc and docs/TEAM.md.
"""

from __future__ import annotations

from harness.mutations.mutant import Mutant, Patch

_POV = "harness/engines/povray/converter.py"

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
    # -- meshes (mesh2): winding reaches no POV-Ray image (its interior stack ignores it), indices and axes do
    Mutant("povray-mesh-z-not-mirrored", "a mesh's vertices not mirrored into POV-Ray's left-handed world",
           "povray", "mirror-mesh",
           (Patch(_POV, "v = g.vertices * np.array([ws, ws, -ws])", "v = g.vertices * np.array([ws, ws, ws])"),)),
    Mutant("povray-mesh-indices-off-by-one", "face indices off by one (OBJ's 1-based indices kept)", "povray",
           "glass-mesh",
           (Patch(_POV, "faces = g.triangles.tolist()", "faces = ((g.triangles + 1) % g.vertex_count).tolist()"),)),
    # -- smooth patches (smooth_triangle): POV-Ray normalises vertex normals itself, so raw normals reach no
    # image (an equivalent mutant, not planted); the mirror into its left-handed world does
    Mutant("povray-vertex-normals-z-not-mirrored", "smooth patches' vertex normals not mirrored into POV-Ray's "
           "left-handed world (points are)", "povray", "smooth-patches",
           (Patch(_POV, "nrm = [pov_point(n) for n in unit_normals(poly)]", "nrm = list(unit_normals(poly))"),)),
    # -- open cylinders and cones (issue 26)
    Mutant("povray-cone-radii-swapped", "a cone's base and apex radii swapped", "povray", "open-cones",
           (Patch(_POV, "return f\"cone {{ {b}, {num(obj.base_radius * ws)}, {a}, {num(obj.apex_radius * ws)} open",
                  "return f\"cone {{ {b}, {num(obj.apex_radius * ws)}, {a}, {num(obj.base_radius * ws)} open"),)),
    Mutant("povray-cylinder-end-caps", "end caps added to an open cylinder (POV-Ray's cylinder without open)",
           "povray", "open-cylinders",
           (Patch(_POV, "return f\"cylinder {{ {b}, {a}, {num(obj.base_radius * ws)} open {mods} }}\"",
                  "return f\"cylinder {{ {b}, {a}, {num(obj.base_radius * ws)} {mods} }}\""),)),
)
