"""Meshes in the scene format (harness/scene/mesh.py, mesh_store.py, the scene model's mesh object): reading,
transform, validation errors naming file and field, the zero-area drop, the digest, round trips, transport."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.diagnose import variant_scenes
from harness.emulation import apply_emulation
from harness.scene import Mesh, SceneError, load_scene, mesh_store, parse_scene, scene_from_dict
from harness.scene import mesh as hm
from harness.scene.mesh import MeshError, build_geometry, digest_of, transform_matrix
from harness.suite import CellJob, cell_meshes
from tests import meshgen

ROOT = Path(__file__).resolve().parents[2]

HEAD = """[scene]
name = "m"
max_depth = 2
[camera]
eye = [0, 0.5, 5]
look_at = [0, 0, 0]
fov = 40
width = 16
height = 12
[[light]]
position = [3, 3, 3]
[material.m]
color = [1, 0.5, 0.2]
[material.g]
color = [1, 1, 1]
kt = 0.8
ior = 1.5
[[object]]
type = "mesh"
material = "m"
"""


def write_scene(tmp: Path, body: str, name: str = "s") -> Path:
    p = tmp / f"{name}.toml"
    p.write_text(HEAD + body, encoding="utf-8")
    return p


def errors(tmp: Path, body: str) -> list[str]:
    with pytest.raises(SceneError) as exc:
        load_scene(write_scene(tmp, body))
    return [str(e) for e in exc.value.errors]


@pytest.fixture
def ico(tmp_path: Path) -> Path:
    v, t = meshgen.icosphere(1, displace=0.05, seed=3)
    meshgen.write_ply(tmp_path / "ico.ply", v, t, binary=True)
    return tmp_path / "ico.ply"


# -- reading and the digest -------------------------------------------------------------------------------


def test_ascii_binary_ply_and_obj_hash_alike(tmp_path: Path) -> None:
    v, t = meshgen.icosphere(2, displace=0.05, seed=1)
    meshgen.write_ply(tmp_path / "a.ply", v, t, binary=False)
    meshgen.write_ply(tmp_path / "b.ply", v, t, binary=True)
    meshgen.write_obj(tmp_path / "c.obj", v, t)
    scenes = [load_scene(write_scene(tmp_path, f'file = "{f}"\n', f"s{i}")) for i, f in
              enumerate(["a.ply", "b.ply", "c.obj"])]
    assert len({s.content_hash() for s in scenes}) == 1
    geo = scenes[0].objects[0].geometry
    assert geo.triangle_count == 320 and geo.vertex_count == 162
    # the vertices are the float32 values of the generator's, exactly
    assert np.array_equal(geo.vertices, v.astype(np.float32).astype(np.float64))
    assert np.array_equal(geo.triangles, t)
    # a one-ulp change of one vertex changes the hash
    v2 = v.astype(np.float32)
    v2[5, 1] = np.nextafter(v2[5, 1], np.float32(2))
    meshgen.write_ply(tmp_path / "d.ply", v2, t)
    assert load_scene(write_scene(tmp_path, 'file = "d.ply"\n', "s3")).content_hash() != scenes[0].content_hash()


def test_content_hash_ignores_the_file_name_but_not_the_material(tmp_path: Path, ico: Path) -> None:
    (tmp_path / "copy.ply").write_bytes(ico.read_bytes())
    a = load_scene(write_scene(tmp_path, 'file = "ico.ply"\n', "a"))
    b = load_scene(write_scene(tmp_path, 'file = "copy.ply"\n', "a"))
    assert a.content_hash() == b.content_hash()
    d = a.to_dict()
    d["object"][0]["material"] = "g"
    assert scene_from_dict(d, "d").content_hash() != a.content_hash()


def test_transform_translate_scale_rotate_and_matrix(tmp_path: Path, ico: Path) -> None:
    base = load_scene(write_scene(tmp_path, 'file = "ico.ply"\n', "a")).objects[0].geometry.vertices
    s = load_scene(write_scene(tmp_path, 'file = "ico.ply"\nscale = [2, 1, 1]\nrotate = [0, 90, 0]\n'
                                         'translate = [1, 2, 3]\n', "b"))
    w = s.objects[0].geometry.vertices
    # S then Ry(90°) (right-handed: x → −z) then T
    expect = np.stack([base[:, 2] + 1, base[:, 1] + 2, -2 * base[:, 0] + 3], axis=1)
    assert np.allclose(w, expect, atol=1e-12)
    m = load_scene(write_scene(tmp_path, 'file = "ico.ply"\nmatrix = [[0, 0, 1, 1], [0, 1, 0, 2], '
                                         '[-2, 0, 0, 3], [0, 0, 0, 1]]\n', "c"))
    assert np.allclose(m.objects[0].geometry.vertices, expect, atol=1e-12)


def test_mirror_transform_keeps_normals_outward(tmp_path: Path) -> None:
    v, t = meshgen.icosphere(1)
    meshgen.write_ply(tmp_path / "ico.ply", v, t)
    for body in ('scale = [-1, 1, 1]\n', 'scale = [1, 1, 1]\n'):
        g = load_scene(write_scene(tmp_path, 'file = "ico.ply"\n' + body)).objects[0].geometry
        centroids = g.vertices[g.triangles].mean(axis=1)
        assert ((g.normals() * centroids).sum(axis=1) > 0).all(), body


def test_zero_area_triangles_are_dropped_and_counted(tmp_path: Path) -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [1, 1, 0]], float)
    t = np.array([[0, 1, 2], [0, 1, 3], [1, 1, 4], [1, 4, 2]])  # 2 degenerate: collinear, repeated index
    meshgen.write_ply(tmp_path / "d.ply", v, t)
    body = 'file = "d.ply"\ntriangle_materials = ["m", "g", "g", "g"]\n'
    mesh = load_scene(write_scene(tmp_path, body)).objects[0]
    assert mesh.geometry.dropped == 2 and mesh.geometry.triangles.tolist() == [[0, 1, 2], [1, 4, 2]]
    assert mesh.triangle_materials == ("m", "g")
    meshgen.write_ply(tmp_path / "z.ply", v, t[[1, 2]])
    assert any("object[0].file" in e and "all 2 triangles have zero area" in e
               for e in errors(tmp_path, 'file = "z.ply"\n'))


# -- errors name the file and the field ---------------------------------------------------------------------


def test_missing_unreadable_and_wrong_type_files(tmp_path: Path) -> None:
    (tmp_path / "bad.ply").write_text("garbage\n")
    (tmp_path / "x.stl").write_text("solid x\n")
    for body, needle in [('file = "nope.ply"\n', "file not found"), ('file = "bad.ply"\n', "cannot read"),
                         ('file = "x.stl"\n', "expected a .ply or .obj"), ('', "missing; expected the mesh file")]:
        errs = errors(tmp_path, body)
        assert len(errs) == 1 and "s.toml: object[0].file" in errs[0] and needle in errs[0], errs
        if body:
            assert str(tmp_path) in errs[0]  # the mesh file's own path


def test_non_finite_vertices_and_indices_out_of_range(tmp_path: Path) -> None:
    head = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n")
    (tmp_path / "nan.ply").write_text(head + "0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n")
    (tmp_path / "oor.ply").write_text(head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")
    (tmp_path / "neg.ply").write_text(head + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n")
    (tmp_path / "oor.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    (tmp_path / "empty.obj").write_text("v 0 0 0\n")
    for f, needle in [("nan.ply", "non-finite"), ("oor.ply", "out of range"), ("neg.ply", "out of range"),
                      ("oor.obj", "out of range"), ("empty.obj", "empty mesh")]:
        errs = errors(tmp_path, f'file = "{f}"\n')
        assert len(errs) == 1 and "object[0].file" in errs[0] and needle in errs[0] and f in errs[0], (f, errs)


def test_bad_transform_smooth_and_triangle_materials(tmp_path: Path, ico: Path) -> None:
    cases = [
        ('matrix = [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n', "object[0].matrix", "singular"),
        ('matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]\n', "object[0].matrix", "affine"),
        ('matrix = [[1, 0, 0, 0]]\n', "object[0].matrix", "4 rows of 4"),
        ('matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\ntranslate = [1, 0, 0]\n',
         "object[0].matrix", "not both"),
        ('scale = 0\n', "object[0].scale", "singular"),
        ('scale = "big"\n', "object[0].scale", "a number or [sx, sy, sz]"),
        ('rotate = [0, true, 0]\n', "object[0].rotate", "[rx, ry, rz]"),
        ('translate = [0, 0, 2e9]\n', "object[0].file", "|x| ≤ 1e+09"),
        ('smooth = true\n', "object[0].smooth", "no vertex normals"),
        ('triangle_materials = ["m"]\n', "object[0].triangle_materials", "array of 80"),
        ('triangle_materials = ' + str(["q"] * 80).replace("'", '"') + '\n', "object[0].triangle_materials",
         "unknown materials 'q'"),
        ('colour = 1\n', "object[0].colour", "unknown key"),
    ]
    for body, field, needle in cases:
        errs = errors(tmp_path, 'file = "ico.ply"\n' + body)
        assert any(field in e and needle in e for e in errs), (body, errs)


def test_relative_file_needs_a_scene_location(ico: Path) -> None:
    with pytest.raises(SceneError, match=r"object\[0\]\.file: ico\.ply: a relative mesh path needs"):
        parse_scene(HEAD + 'file = "ico.ply"\n', "<text>")
    s = parse_scene(HEAD + f'file = "{ico}"\n', "<text>")  # absolute: fine
    assert s.referenced_files() == [ico.resolve()]


# -- round trips, diagnosis and emulation -------------------------------------------------------------------


def test_to_dict_is_the_tracer_interface(tmp_path: Path, ico: Path) -> None:
    s = load_scene(write_scene(tmp_path, 'file = "ico.ply"\ntranslate = [0, 1, 0]\n'))
    o = s.to_dict()["object"][0]
    assert o["type"] == "mesh" and o["material"] == "m" and o["file"] == "ico.ply"
    assert o["vertices"].dtype == np.float64 and o["vertices"].shape == (42, 3)
    assert o["triangles"].dtype == np.int32 and o["triangles"].shape == (80, 3)
    assert o["geometry"] == digest_of(o["vertices"], o["triangles"])
    assert s.referenced_files() == [ico.resolve()] and s.triangle_count == 80


def test_to_toml_and_to_dict_round_trips(tmp_path: Path, ico: Path) -> None:
    s = load_scene(write_scene(tmp_path, 'file = "ico.ply"\nrotate = [10, 20, 30]\n'))
    text = s.to_toml()
    assert 'geometry = "sha256:' in text and "vertices" not in text
    back = parse_scene(text, "<toml>")
    assert back.objects == s.objects and back.content_hash() == s.content_hash()
    again = scene_from_dict(s.to_dict(), "<dict>")
    assert again.objects == s.objects and again.content_hash() == s.content_hash()
    # edited arrays get a new digest (to_toml registers them) and round-trip too
    d = s.to_dict()
    d["object"][0] = {**d["object"][0], "vertices": d["object"][0]["vertices"] * 2.0}
    edited = scene_from_dict(d, "<edited>")
    assert edited.content_hash() != s.content_hash()
    assert parse_scene(edited.to_toml(), "<t>").content_hash() == edited.content_hash()


def test_to_toml_needs_the_mesh_in_the_store() -> None:
    text = HEAD + 'geometry = "sha256:' + "0" * 64 + '"\n'
    with pytest.raises(SceneError, match=r"object\[0\]\.geometry: mesh sha256:0+… is not in this process's mesh"):
        parse_scene(text, "<t>")


def test_diagnosis_variants_and_emulation_keep_the_mesh(tmp_path: Path, ico: Path) -> None:
    s = load_scene(write_scene(tmp_path, 'file = "ico.ply"\n'))
    variants = variant_scenes(s)
    assert "diffuse" in variants
    for v in variants.values():
        assert v.objects[0].geometry == s.objects[0].geometry
    em = scene_from_dict(apply_emulation(s.to_dict(), [{"material": "m", "set": {"kd": 0.2}}]), "<em>")
    assert em.materials["m"].kd == 0.2 and em.objects[0].geometry == s.objects[0].geometry


# -- transport ----------------------------------------------------------------------------------------------


def test_store_blob_round_trip_and_corruption(tmp_path: Path, ico: Path) -> None:
    geo = load_scene(write_scene(tmp_path, 'file = "ico.ply"\n')).objects[0].geometry
    blob = mesh_store.pack(geo)
    assert mesh_store.unpack(geo.digest, blob) == geo
    bad = bytearray(blob)
    bad[-5] ^= 1
    with pytest.raises(mesh_store.MeshStoreError, match="another digest"):
        mesh_store.unpack(geo.digest, bytes(bad))
    with pytest.raises(mesh_store.MeshStoreError, match="bytes, expected"):
        mesh_store.unpack(geo.digest, blob[:-4])


_WORKER = r"""
import pickle, sys
from harness.scene import mesh_store
from harness.scene import SceneError, parse_scene
job = pickle.loads(sys.stdin.buffer.read())
try:
    parse_scene(job.scene_toml, job.scene_label)
    print("parsed without meshes")
except SceneError as exc:
    print("needs meshes:", "not in this process's mesh store" in str(exc))
print("installed", mesh_store.install(job.meshes), mesh_store.install(job.meshes))
s = parse_scene(job.scene_toml, job.scene_label)
print("digest", s.objects[0].geometry.digest)
"""


def test_a_cell_carries_its_meshes_to_a_fresh_process(tmp_path: Path, ico: Path) -> None:
    """No shared filesystem: a fresh interpreter parses the cell's TOML from the bytes the job carries."""
    s = load_scene(write_scene(tmp_path, 'file = "ico.ply"\n'))
    ico.unlink()  # the worker must not need the file
    job = CellJob(key="k", scene_toml=s.to_toml(), scene_label="s", renderer="r", settings={},
                  meshes=cell_meshes(s))
    assert list(job.meshes) == [s.objects[0].geometry.digest]
    out = subprocess.run([sys.executable, "-c", _WORKER], input=pickle.dumps(job), capture_output=True,
                         cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}, timeout=120)
    assert out.returncode == 0, out.stderr.decode()
    lines = out.stdout.decode().splitlines()
    assert lines == ["needs meshes: True", "installed 1 0", f"digest {s.objects[0].geometry.digest}"]


def test_a_scene_without_meshes_carries_nothing() -> None:
    s = load_scene(ROOT / "scenes" / "glass-sphere.toml")
    assert cell_meshes(s) == {} and s.referenced_files() == [] and not any(isinstance(o, Mesh) for o in s.objects)


# -- the pieces on their own --------------------------------------------------------------------------------


def test_build_geometry_errors_name_the_field() -> None:
    v = np.zeros((3, 3))
    with pytest.raises(MeshError) as exc:
        build_geometry(v, np.zeros((0, 3), int))
    assert exc.value.field == "triangles" and "empty mesh" in exc.value.message
    with pytest.raises(MeshError) as exc:
        build_geometry(np.zeros((3, 2)), [[0, 1, 2]])
    assert exc.value.field == "vertices"
    with pytest.raises(MeshError) as exc:
        build_geometry(v, [[0.5, 1, 2]])
    assert exc.value.field == "triangles"
    assert transform_matrix({}) is None


def test_generators() -> None:
    for level in range(4):
        v, t = meshgen.icosphere(level)
        assert len(t) == 20 * 4 ** level and np.allclose(np.linalg.norm(v, axis=1), 1.0)
        g, keep = build_geometry(v, t)
        assert keep.all()
        assert ((g.normals() * g.vertices[g.triangles].mean(axis=1)).sum(axis=1) > 0).all()  # outward
    v, t = meshgen.height_field(6, 4)
    g, _ = build_geometry(v, t)
    assert len(t) == 48 and (g.normals()[:, 1] > 0).all()
    v, t = meshgen.thin_slab(6, thickness=1e-3)
    g, keep = build_geometry(v, t)
    assert keep.all() and len(t) == 12 * 36 and np.ptp(v[:, 1]) == pytest.approx(1e-3)
    edges = {tuple(e) for tri in t.tolist() for e in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0]))}
    assert len(edges) == 3 * len(t) and all((b, a) in edges for a, b in edges)  # closed, consistently wound


@pytest.mark.slow
def test_icosphere_reaches_a_million_triangles_fast() -> None:
    import time

    t0 = time.perf_counter()
    v, t = meshgen.icosphere(8)
    assert len(t) == 1_310_720 and t.max() == len(v) - 1
    assert time.perf_counter() - t0 < 20.0  # ~1.6 s on the 2-core build machine under load


def test_canonical_mesh_files_are_the_generators_output() -> None:
    for name, data in meshgen.canonical_bytes().items():
        assert (ROOT / "scenes" / "meshes" / f"{name}.ply").read_bytes() == data, name
    for name in ("glass-mesh", "mirror-mesh"):
        s = load_scene(ROOT / "scenes" / f"{name}.toml")
        assert 0 < s.triangle_count <= 20_000


def test_validate_reports_dropped_triangles(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import argparse

    from harness.commands import validate
    from harness.geometry_info import describe, geometry_summary

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], float)
    meshgen.write_ply(tmp_path / "d.ply", v, np.array([[0, 1, 2], [0, 1, 3]]))
    p = write_scene(tmp_path, 'file = "d.ply"\n')
    assert validate.run(argparse.Namespace(paths=[p], quiet=False)) == 0
    out = capsys.readouterr().out
    assert "ok m (" in out and "1 mesh triangles" in out
    assert "object[0] (d.ply): 1 zero-area triangle dropped, 1 kept" in out
    g = geometry_summary(load_scene(p))
    assert g["meshes"][0]["dropped"] == 1 and "(1 zero-area dropped)" in describe(g, None)
    assert describe(g, {"bvh": False, "bvh_nodes": 0}).endswith("reference: no BVH (linear scan)")
    accel = {"bvh": True, "bvh_nodes": 9, "accel": {"path": "bvh", "primitives": 1234, "triangles": 1,
                                                    "threshold": 8, "nodes": 9}}
    assert describe(g, accel).endswith("reference: BVH over 1\u202f234 primitives, 9 nodes")
    accel["accel"]["leaf_lanes"] = 8
    assert describe(g, accel).endswith("9 nodes, leaves tested 8 triangles at a time")
    accel["accel"] = {"path": "brute-force", "primitives": 3, "threshold": 8}
    assert describe(g, accel).endswith("reference: brute force over 3 primitives (a BVH above 8)")


def test_export_meshes_for_programs_that_read_files(tmp_path: Path) -> None:
    """On a worker the meshes exist only as geometry: exported as world-space PLY (double, exact) beside a
    file-form scene, which rtbench reads back to the same geometry when the vertices are float32 values."""
    import json

    from harness.scene.mesh_export import export_meshes, file_form_dict, file_form_toml

    v, t = meshgen.icosphere(1, displace=0.05)
    meshgen.write_ply(tmp_path / "ico.ply", v, t)
    s = load_scene(write_scene(tmp_path, 'file = "ico.ply"\nscale = 2\ntriangle_materials = '
                               + str(["m", "g"] * 40).replace("'", '"') + "\n"))
    worker = parse_scene(s.to_toml(), "<cell>")  # what a worker holds: no file
    assert worker.referenced_files() == []
    out = tmp_path / "work"
    files = export_meshes(worker, out)
    assert list(files) == [0] and (out / files[0]).is_file()
    d = file_form_dict(worker, files)
    json.dumps(d)  # no arrays left
    assert d["object"][0] == {"type": "mesh", "file": files[0], "material": "m",
                              "triangle_materials": ["m", "g"] * 40}
    (out / "scene.toml").write_text(file_form_toml(worker, files))
    back = load_scene(out / "scene.toml")  # scale 2 kept the vertices float32 values: exact round trip
    assert back.objects[0].geometry == s.objects[0].geometry
    assert back.content_hash() == s.content_hash()


def test_missing_trimesh_is_a_field_error(tmp_path: Path, ico: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "trimesh", None)  # import trimesh → ImportError
    errs = errors(tmp_path, 'file = "ico.ply"\n')
    assert len(errs) == 1 and "object[0].file" in errs[0] and "needs trimesh" in errs[0]


# -- smooth meshes (issue 26): the file's own vertex normals ------------------------------------------------


def _smooth_files(tmp: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v, t = meshgen.icosphere(1, displace=0.05, seed=3)
    n = v / np.linalg.norm(v, axis=1, keepdims=True) * (0.5 + 0.6 * (np.arange(len(v)) % 5))[:, None]
    meshgen.write_ply(tmp / "sb.ply", v, t, binary=True, normals=n)
    meshgen.write_ply(tmp / "sa.ply", v, t, binary=False, normals=n)
    meshgen.write_obj(tmp / "so.obj", v, t, normals=n)
    meshgen.write_ply(tmp / "ico.ply", v, t, binary=True)
    return v, t, n


def test_smooth_mesh_reads_the_files_own_raw_normals(tmp_path: Path) -> None:
    v, t, n = _smooth_files(tmp_path)
    scenes = {f: load_scene(write_scene(tmp_path, f'file = "{f}"\nsmooth = true\n', f.replace(".", "_")))
              for f in ("sb.ply", "sa.ply", "so.obj")}
    geos = {f: s.objects[0].geometry for f, s in scenes.items()}  # type: ignore[union-attr]
    for g in geos.values():
        assert g.smooth and np.array_equal(g.vertex_normals, n.astype(np.float32).astype(np.float64))  # raw
    assert len({g.digest for g in geos.values()}) == 1 and len({s.content_hash() for s in scenes.values()}) == 1
    flat = load_scene(write_scene(tmp_path, 'file = "sb.ply"\n', "flat")).objects[0].geometry  # type: ignore
    assert not flat.smooth and flat.digest != geos["sb.ply"].digest
    assert flat.digest == hm.digest_of(flat.vertices, flat.triangles)  # a flat mesh's digest as it always was
    s = scenes["sb.ply"]
    d = s.to_dict()["object"][0]
    assert d["normals"] is geos["sb.ply"].vertex_normals
    again = parse_scene(s.to_toml(), "<text>")  # by digest: the store holds the normals too
    assert again.content_hash() == s.content_hash() and again.objects[0].geometry.smooth  # type: ignore
    back = mesh_store.unpack(geos["sb.ply"].digest, mesh_store.pack(geos["sb.ply"]))
    assert np.array_equal(back.vertex_normals, geos["sb.ply"].vertex_normals)
    assert s.uses_smooth_shading


def test_smooth_normals_transform_by_the_inverse_transpose(tmp_path: Path) -> None:
    v, t, n = _smooth_files(tmp_path)
    s = load_scene(write_scene(tmp_path, 'file = "sb.ply"\nsmooth = true\nscale = [2.0, 0.5, -1.0]\n'
                                         'rotate = [10, 20, 30]\n'))
    g = s.objects[0].geometry  # type: ignore[union-attr]
    m = hm.transform_matrix({"scale": [2.0, 0.5, -1.0], "rotate": [10, 20, 30]})
    assert m is not None
    want = n.astype(np.float32).astype(np.float64) @ np.linalg.inv(m[:3, :3])
    assert np.allclose(g.vertex_normals, want, rtol=1e-15, atol=1e-15)
    # a normal stays perpendicular to the transformed surface: tangent edges around a vertex of the sphere
    # map by M, the normal by M^-T, so their dot products stay (in exact arithmetic) what they were
    e = (v[t[0, 1]] - v[t[0, 0]]).astype(np.float32).astype(np.float64)
    before = float(e @ n[t[0, 0]].astype(np.float32).astype(np.float64))
    after = float((m[:3, :3] @ e) @ g.vertex_normals[t[0, 0]])
    assert abs(after - before) < 1e-12


def test_smooth_mesh_errors_name_the_field(tmp_path: Path) -> None:
    _smooth_files(tmp_path)
    errs = errors(tmp_path, 'file = "ico.ply"\nsmooth = true\n')
    assert len(errs) == 1 and "object[0].smooth" in errs[0] and "no vertex normals" in errs[0]
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3\n")
    errs = errors(tmp_path, 'file = "bad.obj"\nsmooth = true\n')
    assert len(errs) == 1 and "names no normal" in errs[0], errs
    with pytest.raises(hm.MeshError, match="zero or non-finite vertex normals"):
        hm.build_geometry([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], normals=[[0, 0, 1], [0, 0, 0], [0, 0, 1]])
