"""Reading and writing meshes: formats, units, up axes, USD stages, bad files."""

import numpy as np
import pytest

from hairgraph import NodeError, node_spec
from hairgraph.nodes.mesh import load, load_mesh, mesh_bytes, mesh_from_arrays, vertex_normals, write_mesh

TETRA_V = np.array([[0.0, 0, 0], [10.0, 0, 0], [0, 10.0, 0], [0, 0, 10.0]]) + 0.1234567890123
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # outward


def test_mesh_from_arrays_weights_normals_by_area():
    # a big face in the xy plane and a small one in the xz plane share vertex 0
    v = [[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, -1], [1, 0, 0]]
    f = [[0, 1, 2], [0, 3, 4]]
    m = mesh_from_arrays(v, f)
    big = np.array([0, 0, 1.0]) * 100.0  # twice the area (50) times the unit normal
    small = np.cross(np.array([0, 0, -1.0]), np.array([1.0, 0, 0]))  # area 0.5 -> length 1
    expected = (big + small) / np.linalg.norm(big + small)
    np.testing.assert_allclose(m.normals[0], expected)
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int32
    np.testing.assert_allclose(np.linalg.norm(vertex_normals(v, f), axis=1), 1.0)


@pytest.mark.parametrize("vertices, faces, field", [
    (np.zeros((4, 2)), [[0, 1, 2]], "vertices"),
    ([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], [[0, 1, 2]], "vertices"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]], "faces"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2, 0]], "faces"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 1.5]], "faces"),
])
def test_mesh_from_arrays_rejects_bad_arrays(vertices, faces, field):
    with pytest.raises(NodeError) as e:
        mesh_from_arrays(vertices, faces)
    assert e.value.input == field


@pytest.mark.parametrize("ext", [".obj", ".ply", ".off", ".stl"])
def test_write_then_load_round_trips(tmp_path, ext):
    m = mesh_from_arrays(TETRA_V, TETRA_F)
    path = write_mesh(m, tmp_path / f"tetra{ext}")
    assert path.read_bytes() == mesh_bytes(m, ext)  # deterministic bytes
    back = load_mesh(path, clean=False)
    assert back.faces.shape == (4, 3)
    if ext == ".stl":  # float32 corners by definition, merged again in order of appearance
        np.testing.assert_allclose(back.vertices[back.faces], TETRA_V[TETRA_F], rtol=1e-6)
        assert len(back.vertices) == 4
    else:
        np.testing.assert_array_equal(back.vertices, TETRA_V)
        np.testing.assert_array_equal(back.faces, TETRA_F)
        np.testing.assert_allclose(back.normals, m.normals, atol=1e-12)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_obj_polygons_units_and_z_up(tmp_path):
    p = tmp_path / "quad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    m = load_mesh(p, clean=False, units="cm", up_axis="Z")
    assert m.faces.shape == (2, 3)
    # (x, y, z) -> (x, z, -y), then cm -> mm
    np.testing.assert_allclose(m.vertices, [[0, 0, 0], [10, 0, 0], [10, 0, -10], [0, 0, -10]])
    np.testing.assert_allclose(m.normals, np.tile([0, 1.0, 0], (4, 1)))  # Z-up normal is now Y


def test_node_mesh_load_declares_parameters(tmp_path):
    p = tmp_path / "t.off"
    p.write_bytes(mesh_bytes(mesh_from_arrays(TETRA_V, TETRA_F), ".off"))
    spec = node_spec("mesh.load")
    assert set(spec.params) == {"path", "clean", "units", "up_axis"}
    assert spec.params["units"].json_schema()["enum"] == ["mm", "cm", "m"]
    m = load(path=str(p), units="m")
    np.testing.assert_allclose(m.vertices.max(axis=0) - m.vertices.min(axis=0), [10000.0] * 3)


def _usd_quad(path, *, up="Z", mpu=0.01, left_handed=False, translate=(1.0, 0.0, 0.0)):
    from pxr import Gf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up)
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    xf = UsdGeom.Xform.Define(stage, "/World")
    xf.AddTranslateOp().Set(Gf.Vec3d(*translate))
    mesh = UsdGeom.Mesh.Define(stage, "/World/Quad")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    if left_handed:
        mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    stage.GetRootLayer().Save()
    return path


def test_usd_honours_up_axis_meters_per_unit_and_transforms(tmp_path):
    m = load_mesh(_usd_quad(tmp_path / "quad.usda"), clean=False)
    # translated by 1 unit in x, cm -> mm, Z up -> Y up
    np.testing.assert_allclose(m.vertices, [[10, 0, 0], [20, 0, 0], [20, 0, -10], [10, 0, -10]])
    np.testing.assert_allclose(m.face_normals(), [[0, 1, 0], [0, 1, 0]])
    # the node takes the stage's declaration, not its units / up_axis parameters
    n = load(path=tmp_path / "quad.usda", clean=False, units="m", up_axis="Y")
    np.testing.assert_array_equal(n.vertices, m.vertices)


def test_usd_left_handed_orientation_flips_winding(tmp_path):
    m = load_mesh(_usd_quad(tmp_path / "quad.usdc", up="Y", mpu=0.001, left_handed=True), clean=False)
    np.testing.assert_allclose(m.face_normals(), [[0, 0, -1], [0, 0, -1]])
    np.testing.assert_allclose(m.vertices[1], [2, 0, 0])


def test_usd_without_mesh_is_an_error(tmp_path):
    from pxr import Usd, UsdGeom

    p = tmp_path / "empty.usda"
    stage = Usd.Stage.CreateNew(str(p))
    UsdGeom.Xform.Define(stage, "/World")
    stage.GetRootLayer().Save()
    with pytest.raises(NodeError, match="empty.usda.*no UsdGeom.Mesh"):
        load_mesh(p)


@pytest.mark.parametrize("name, content, message", [
    ("missing.obj", None, "not found"),
    ("mesh.xyz", b"1 2 3\n", "unknown mesh format"),
    ("broken.obj", b"garbage\x00\x01", "not a readable mesh"),
    ("broken.usda", b"#usda 1.0\n(((", "not a readable USD stage"),
    ("points.obj", b"v 0 0 0\nv 1 0 0\n", "no faces"),
])
def test_bad_mesh_files_name_the_file(tmp_path, name, content, message):
    p = tmp_path / name
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(NodeError, match=message) as e:
        load_mesh(p)
    assert name in str(e.value) and e.value.input == "path"


def test_usd_skips_guides_proxies_and_invisible_meshes_and_reads_time_samples(tmp_path):
    from pxr import Usd, UsdGeom

    p = tmp_path / "scene.usda"
    stage = Usd.Stage.CreateNew(str(p))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 0.001)
    for name, purpose, visible in [("Render", None, True), ("Guide", "guide", True), ("Proxy", "proxy", True),
                                   ("Hidden", None, False)]:
        m = UsdGeom.Mesh.Define(stage, f"/{name}")
        m.CreateFaceVertexCountsAttr([3])
        m.CreateFaceVertexIndicesAttr([0, 1, 2])
        pts = m.CreatePointsAttr()
        if name == "Render":  # animated: the first sample counts
            pts.Set([(0, 0, 0), (1, 0, 0), (0, 1, 0)], 10.0)
            pts.Set([(0, 0, 0), (5, 0, 0), (0, 5, 0)], 20.0)
        else:
            pts.Set([(0, 0, 0), (9, 0, 0), (0, 9, 0)])
        if purpose:
            m.CreatePurposeAttr(purpose)
        if not visible:
            m.MakeInvisible()
    stage.GetRootLayer().Save()
    m = load_mesh(p, clean=False)
    np.testing.assert_allclose(m.vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
