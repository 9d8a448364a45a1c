"""Mesh accessory checks with pymeshlab (counts, manifoldness, boundaries, components, zero
area, size in metres, normals), OBJ/PLY/USD loading and the USD payload writer."""

from __future__ import annotations

import numpy as np
import pytest

from assetkit.clothing.meshes import check_accessory_folder, check_mesh, face_areas, load_mesh
from assetkit.clothing.payload import write_payload
from assetkit.errors import BadMesh, UnreadableFile
from assetkit.usd import validate_usd
from tests.clothing_fixtures import box, make_accessory, obj_text, write_usd_mesh


def checks(tmp_path, **kw):
    mesh, findings = check_accessory_folder(make_accessory(tmp_path, **kw), "headwear/cap")
    return mesh, {(f.severity, f.check): f.message for f in findings}


def test_good_box(tmp_path):
    mesh, f = checks(tmp_path)
    assert mesh is not None and (len(mesh.points), len(mesh.faces)) == (8, 12) and mesh.had_normals
    assert f == {("info", "mesh.counts"): "8 vertices, 12 faces"}
    np.testing.assert_allclose(mesh.extent, [[-0.1, -0.05, -0.1], [0.1, 0.05, 0.1]], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)


def test_missing_normals_is_a_warning_and_normals_are_computed(tmp_path):
    mesh, f = checks(tmp_path, mesh=obj_text(*box(), normals=False))
    assert "no normals" in f[("warning", "mesh.normals")]
    # computed normals of a box corner point away from the centre
    assert (np.sum(mesh.normals * mesh.points, axis=1) > 0).all()


@pytest.mark.parametrize(
    "scale, hint",
    [(100.0, "centimetres"), (1000.0, "millimetres"), (0.05, "no head accessory"), (4.0, "no head accessory")],
)
def test_implausible_size(tmp_path, scale, hint):
    pts, faces = box()
    _, f = checks(tmp_path, mesh=obj_text(pts * scale, faces))
    assert hint in f[("error", "mesh.size")]


def test_open_shell_reports_boundary_and_hole(tmp_path):
    pts, faces = box()
    _, f = checks(tmp_path, mesh=obj_text(pts, faces[:-2]))  # one side removed
    assert f[("info", "mesh.boundary")] == "4 boundary edges, 1 holes (an open shell)"


def test_two_components(tmp_path):
    a, fa = box((0.05, 0.05, 0.05), (-0.05, 0, 0))
    b, fb = box((0.05, 0.05, 0.05), (0.05, 0, 0))
    _, f = checks(tmp_path, mesh=obj_text(np.vstack([a, b]), np.vstack([fa, fb + 8])))
    assert f[("info", "mesh.components")] == "2 connected components"


def test_non_manifold_edge(tmp_path):
    # three triangles sharing the edge 0-1: a fin
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.05, 0.1, 0], [0.05, -0.1, 0], [0.05, 0, 0.1]], dtype=float)
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    _, f = checks(tmp_path, mesh=obj_text(pts, faces))
    # pymeshlab counts the fin's edge once per incident face beyond a manifold pair
    assert f[("warning", "mesh.manifold")].endswith("non-manifold edges")


def test_non_manifold_vertex(tmp_path):
    # two closed tetrahedra touching at one vertex (a bow tie): only that vertex is non-manifold
    tet = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    a = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.05]], dtype=float)
    b = -a[1:]
    pts = np.vstack([a, b])
    faces = np.vstack([tet, np.where(tet == 0, 0, tet + 3)])
    _, f = checks(tmp_path, mesh=obj_text(pts, faces))
    assert f[("warning", "mesh.manifold")] == "1 non-manifold vertices"


def test_zero_area_face(tmp_path):
    pts, faces = box()
    pts = np.vstack([pts, [[0.3, 0, 0], [0.35, 0, 0], [0.4, 0, 0]]])  # collinear
    _, f = checks(tmp_path, mesh=obj_text(pts, np.vstack([faces, [[8, 9, 10]]])))
    assert f[("warning", "mesh.zero_area")] == "1 zero-area faces"


def test_face_areas_reference():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], dtype=float)
    np.testing.assert_allclose(face_areas(pts, np.array([[0, 1, 2], [0, 1, 3]])), [0.5, 0.0])


@pytest.mark.parametrize(
    "name, content, expect",
    [
        ("mesh.obj", "# nothing here\n", "No vertex found"),
        ("mesh.ply", b"garbage", "Header not found"),
        ("mesh.obj", "v 0 0 0\nv 1 0 0\n", "mesh is empty"),
    ],
)
def test_meshes_that_do_not_load_or_are_empty(tmp_path, name, content, expect):
    mesh, f = checks(tmp_path, mesh=content, mesh_name=name)
    assert mesh is None and expect in f[("error", "mesh.load")]


def test_no_mesh_or_two_meshes(tmp_path):
    folder = make_accessory(tmp_path / "a")
    (folder / "mesh.obj").unlink()
    _, f = check_accessory_folder(folder)
    assert [x.check for x in f] == ["mesh.present"] and "no mesh file" in f[0].message
    folder = make_accessory(tmp_path / "b")
    (folder / "mesh.ply").write_text("ply\n")
    _, f = check_accessory_folder(folder)
    assert "2 mesh files (mesh.obj, mesh.ply)" in f[0].message


def test_load_errors_raise():
    with pytest.raises(UnreadableFile):
        load_mesh("/nonexistent/mesh.obj")


def test_usd_mesh_quads_are_fan_triangulated(tmp_path):
    pts, _ = box()
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    path = write_usd_mesh(tmp_path / "mesh.usda", pts, [4] * 6, [i for q in quads for i in q])
    mesh = load_mesh(path)
    assert len(mesh.faces) == 12 and not mesh.had_normals
    assert {tuple(t) for t in mesh.faces[:2]} == {(0, 1, 3), (0, 3, 2)}
    findings = {f.check for f in check_mesh(mesh)}
    assert "mesh.boundary" not in findings and "mesh.manifold" not in findings  # closed, manifold


def test_usd_mesh_with_bad_indices(tmp_path):
    path = write_usd_mesh(tmp_path / "mesh.usda", np.zeros((3, 3)), [3], [0, 1, 7])
    with pytest.raises(BadMesh, match="past the vertex list"):
        load_mesh(path)
    path = write_usd_mesh(tmp_path / "m2.usda", np.zeros((3, 3)), [4], [0, 1, 2])
    with pytest.raises(BadMesh, match="disagree"):
        load_mesh(path)


def test_usd_file_without_mesh(tmp_path):
    from pxr import Usd

    stage = Usd.Stage.CreateNew(str(tmp_path / "mesh.usda"))
    stage.DefinePrim("/X", "Xform")
    stage.GetRootLayer().Save()
    with pytest.raises(BadMesh, match="no Mesh prim"):
        load_mesh(tmp_path / "mesh.usda")


def test_payload_validates_and_round_trips(tmp_path):
    mesh = load_mesh(make_accessory(tmp_path) / "mesh.obj")
    write_payload(mesh, tmp_path / "payload.usdc")
    findings = validate_usd(tmp_path / "payload.usdc")
    assert findings == [], findings
    back = load_mesh(tmp_path / "payload.usdc")
    np.testing.assert_allclose(back.points, mesh.points, atol=1e-7)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    np.testing.assert_allclose(back.uv, mesh.uv, atol=1e-7)  # indexed face-varying st, flattened back
    assert back.had_normals
    first = (tmp_path / "payload.usdc").read_bytes()
    write_payload(mesh, tmp_path / "payload.usdc")
    assert (tmp_path / "payload.usdc").read_bytes() == first  # byte-stable


def test_uvs_are_read_per_corner(tmp_path):
    pts, faces = box()
    mesh = load_mesh(make_accessory(tmp_path) / "mesh.obj")
    assert mesh.uv is not None and mesh.uv.shape == (12, 3, 2)
    # planar x, y projection of the 0.2 x 0.1 box: u = (x + 0.1) / 0.2, v = (y + 0.05) / 0.1
    p = mesh.points[mesh.faces]
    np.testing.assert_allclose(mesh.uv[..., 0], (p[..., 0] + 0.1) / 0.2, atol=1e-5)
    np.testing.assert_allclose(mesh.uv[..., 1], (p[..., 1] + 0.05) / 0.1, atol=1e-5)
    assert load_mesh(make_accessory(tmp_path / "n", mesh=obj_text(pts, faces, uv=False)) / "mesh.obj").uv is None


def test_usd_face_varying_and_vertex_uvs(tmp_path):
    from pxr import Sdf, Usd, UsdGeom

    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], dtype=float)
    for interp, vals in (
        ("vertex", [(0, 0), (1, 0), (1, 1), (0, 1)]),
        ("faceVarying", [(0, 0), (1, 0), (1, 1), (0, 1)]),
    ):
        path = write_usd_mesh(tmp_path / f"{interp}.usda", pts, [4], [0, 1, 2, 3])
        stage = Usd.Stage.Open(str(path))
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/M"))
        UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, interp).Set(vals)
        stage.GetRootLayer().Save()
        m = load_mesh(path)
        # fan triangles (0,1,2), (0,2,3): the corners' UVs follow
        np.testing.assert_allclose(m.uv, [[(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1), (0, 1)]])


def test_textured_payload_binds_a_material(tmp_path):
    from pxr import Usd, UsdShade

    mesh = load_mesh(make_accessory(tmp_path) / "mesh.obj")
    (tmp_path / "files").mkdir()
    (tmp_path / "files" / "albedo.png").write_bytes((tmp_path / "headwear/cap/albedo.png").read_bytes())
    write_payload(mesh, tmp_path / "payload.usdc", {"albedo": "./files/albedo.png"}, "Headwear_cap")
    assert validate_usd(tmp_path / "payload.usdc") == []
    stage = Usd.Stage.Open(str(tmp_path / "payload.usdc"))
    geom = stage.GetPrimAtPath("/Accessory/Headwear_cap")  # the asset's name, for importers (Blender)
    mat, _ = UsdShade.MaterialBindingAPI(geom).ComputeBoundMaterial()
    assert mat.GetPath() == "/Accessory/Headwear_cap_Material"
    tex = UsdShade.Shader(stage.GetPrimAtPath("/Accessory/Headwear_cap_Material/AlbedoTexture"))
    assert tex.GetInput("file").Get().path == "./files/albedo.png"
    assert tex.GetInput("sourceColorSpace").Get() == "sRGB"


def test_textures_without_uvs_are_a_warning(tmp_path):
    from assetkit.clothing.meshes import check_uv

    pts, faces = box()
    mesh = load_mesh(make_accessory(tmp_path, mesh=obj_text(pts, faces, uv=False)) / "mesh.obj")
    f = check_uv(mesh, {"albedo": "albedo.png"})
    assert [(x.severity, x.check) for x in f] == [("warning", "mesh.uv")] and "albedo.png cannot be bound" in f[
        0
    ].message
    assert check_uv(mesh, {}) == []


def _box_obj(extra_v: str = "", face_offset: int = 0) -> str:
    v = ["v 0 0 0", "v 0.1 0 0", "v 0.1 0.1 0", "v 0 0.1 0", "v 0 0 0.1", "v 0.1 0 0.1", "v 0.1 0.1 0.1", "v 0 0.1 0.1"]
    f = [
        (1, 2, 3),
        (1, 3, 4),
        (5, 7, 6),
        (5, 8, 7),
        (1, 5, 6),
        (1, 6, 2),
        (2, 6, 7),
        (2, 7, 3),
        (3, 7, 8),
        (3, 8, 4),
        (4, 8, 5),
        (4, 5, 1),
    ]
    faces = [f"f {a} {b} {c + face_offset if i == 0 else c}" for i, (a, b, c) in enumerate(f)]
    return "\n".join(v + ([extra_v] if extra_v else []) + faces) + "\n"


def test_obj_with_nan_vertex_is_rejected(tmp_path):
    from assetkit.clothing.meshes import load_mesh
    from assetkit.errors import BadMesh

    path = tmp_path / "mesh.obj"
    path.write_text(_box_obj("v nan 0 0"))
    with pytest.raises(BadMesh, match="NaN, Inf or missing"):
        load_mesh(path)


def test_obj_with_out_of_range_face_index_is_rejected(tmp_path):
    from assetkit.clothing.meshes import load_mesh
    from assetkit.errors import BadMesh

    path = tmp_path / "mesh.obj"
    path.write_text(_box_obj(face_offset=96))  # face 1 points at vertex 99 of 8
    with pytest.raises(BadMesh, match="references vertex 99, but only 8 vertices"):
        load_mesh(path)
    path.write_text(_box_obj())
    assert len(load_mesh(path).faces) == 12


def test_obj_comments_degenerate_faces_and_negative_indices_are_accepted(tmp_path):
    from assetkit.clothing.meshes import load_mesh

    text = _box_obj().replace("v 0 0 0\n", "v 0 0 0 # information about the origin\n", 1)
    text += "f 1 1 2\nf -1 -2 -3\n"  # a degenerate face (dropped by the loader) and relative indices
    path = tmp_path / "mesh.obj"
    path.write_text(text)
    assert len(load_mesh(path).faces) == 13
