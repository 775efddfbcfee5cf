"""usd.export_groom / groom_layers and usd.read_strands / read_mesh, read back with pxr."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
from pxr import Gf, Kind, Usd, UsdGeom, Vt

from hairgraph import Files, NodeError
from hairgraph.nodes.types import Follicles, Mesh, Strands
from hairgraph.nodes.usd import export_groom, groom_layers, read_mesh, read_strands, validate


def make_strands(n: int = 40, seed: int = 0, colors: bool = True) -> Strands:
    rng = np.random.default_rng(seed)
    counts = rng.integers(2, 30, n).astype(np.int32)
    roots = rng.normal(size=(n, 3)) * 80.0 + np.array([0, 150.0, 0])
    steps = rng.normal(size=(int(counts.sum()), 3)) + np.array([0, -3.0, 0])
    start = np.repeat(np.cumsum(counts) - counts, counts)
    pts = np.cumsum(steps, axis=0)
    pts = pts - pts[start] + np.repeat(roots, counts, axis=0)
    return Strands(pts.astype(np.float32), counts, np.arange(100, 100 + n, dtype=np.int32),
                   rng.integers(1, 4, n).astype(np.int32),
                   colors=rng.random((n, 3)).astype(np.float32) if colors else None)


def make_head() -> Mesh:
    v = np.array([[-80, 0, -80], [80, 0, -80], [80, 0, 80], [-80, 0, 80], [0, 200, 0]], np.float64)
    f = np.array([[0, 4, 1], [1, 4, 2], [2, 4, 3], [3, 4, 0], [0, 1, 2], [0, 2, 3]], np.int32)
    n = v / np.linalg.norm(v, axis=1, keepdims=True)
    return Mesh(v, f, n)


def make_follicles(strands: Strands) -> Follicles:
    n = len(strands)
    roots = strands.points[strands.offsets[:-1]]
    return Follicles(roots.copy(), np.tile(np.float32([0, 1, 0]), (n, 1)), strands.follicle_ids.copy(),
                     strands.layers.copy(), np.zeros(n, np.float32))


def write(files, folder: pathlib.Path) -> pathlib.Path:
    for name, blob in files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(blob)
    return folder


@pytest.mark.parametrize("units", ["m", "cm", "mm"])
def test_export_then_read_gives_same_strands(tmp_path, units):
    strands = make_strands()
    files = export_groom(strands, make_head(), make_follicles(strands), units=units)
    validate(files)  # raises on errors
    back = read_strands(write(files, tmp_path) / "groom.usda")
    np.testing.assert_array_equal(back.counts, strands.counts)
    np.testing.assert_array_equal(back.follicle_ids, strands.follicle_ids)
    np.testing.assert_array_equal(back.layers, strands.layers)
    # float32 in the file, in metres at worst: a few ulps of the mm value
    np.testing.assert_allclose(back.points, strands.points, rtol=0, atol=4e-5 * np.abs(strands.points).max())
    np.testing.assert_allclose(back.colors, strands.colors, atol=1e-7)
    stage = Usd.Stage.Open(str(tmp_path / "groom.usda"))
    assert UsdGeom.GetStageMetersPerUnit(stage) == {"m": 1.0, "cm": 0.01, "mm": 0.001}[units]
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    head = read_mesh(tmp_path / "groom.usda", prim_path="/Groom/Head")
    np.testing.assert_allclose(head.vertices, make_head().vertices, atol=1e-4)
    np.testing.assert_array_equal(head.faces, make_head().faces)


def test_widths_taper_from_root_to_tip_and_extent_covers_them(tmp_path):
    strands = make_strands(colors=False)
    files = export_groom(strands, units="mm", root_width=0.1, tip_width=0.02)
    validate(files)
    stage = Usd.Stage.Open(str(write(files, tmp_path) / "groom.usda"))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Groom/Strands"))
    w = np.asarray(curves.GetWidthsAttr().Get())
    assert curves.GetWidthsInterpolation() == UsdGeom.Tokens.vertex and len(w) == len(strands.points)
    o = strands.offsets
    np.testing.assert_allclose(w[o[:-1]], 0.1, rtol=1e-6)
    np.testing.assert_allclose(w[o[1:] - 1], 0.02, rtol=1e-6)
    within = ~np.isin(np.arange(len(w) - 1), o[1:] - 1)  # pairs of consecutive points on one strand
    assert np.all(np.diff(w)[within] <= 1e-7)
    assert not curves.GetDisplayColorPrimvar().HasValue()  # no colours known: none authored
    extent = np.asarray(curves.GetExtentAttr().Get())
    computed = np.asarray(UsdGeom.Boundable.ComputeExtentFromPlugins(curves, Usd.TimeCode.Default()))
    assert np.all(extent[0] <= computed[0] + 1e-6) and np.all(extent[1] >= computed[1] - 1e-6)
    np.testing.assert_allclose(extent, computed, atol=1e-4)


def test_layers_compose_and_each_opens_alone(tmp_path):
    strands = make_strands()
    files = export_groom(strands, make_head(), make_follicles(strands), make_strands(5, seed=3), name="hero")
    assert set(files.names) == {"hero.usda", "layers/head.usdc", "layers/follicles.usdc",
                                "layers/strands.usdc", "layers/guides.usdc", "layers/looks.usdc"}
    assert files.blobs[files.names.index("hero.usda")].startswith(b"#usda 1.0")
    for name in files.names:
        if name.endswith(".usdc"):
            assert files.blobs[files.names.index(name)].startswith(b"PXR-USDC")
    write(files, tmp_path)
    stage = Usd.Stage.Open(str(tmp_path / "hero.usda"))
    assert stage.GetDefaultPrim().GetPath() == "/Groom"
    assert Usd.ModelAPI(stage.GetDefaultPrim()).GetKind() == Kind.Tokens.component
    prims = {str(p.GetPath()): p.GetTypeName() for p in stage.Traverse()}
    assert prims == {"/Groom": "Xform", "/Groom/Head": "Mesh", "/Groom/Follicles": "Points",
                     "/Groom/Strands": "BasisCurves", "/Groom/Guides": "BasisCurves", "/Groom/Looks": "Scope",
                     "/Groom/Looks/Hair": "Material", "/Groom/Looks/Hair/PreviewSurface": "Shader",
                     "/Groom/Looks/Hair/DisplayColor": "Shader", "/Groom/Looks/Head": "Material",
                     "/Groom/Looks/Head/PreviewSurface": "Shader"}
    assert UsdGeom.Imageable(stage.GetPrimAtPath("/Groom/Guides")).GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    assert len(read_strands(tmp_path / "hero.usda")) == len(strands)  # guides are no hair
    assert len(read_strands(tmp_path / "hero.usda", purposes=("default", "guide"))) == len(strands) + 5
    expected = {"layers/head.usdc": "/Groom/Head", "layers/follicles.usdc": "/Groom/Follicles",
                "layers/strands.usdc": "/Groom/Strands", "layers/guides.usdc": "/Groom/Guides"}
    for rel, prim_path in expected.items():
        alone = Usd.Stage.Open(str(tmp_path / rel))
        assert alone.GetDefaultPrim().GetPath() == "/Groom"
        assert UsdGeom.GetStageUpAxis(alone) == UsdGeom.Tokens.y
        assert UsdGeom.GetStageMetersPerUnit(alone) == 1.0
        assert [str(p.GetPath()) for p in alone.Traverse()] == ["/Groom", prim_path]
    pts = UsdGeom.Points(stage.GetPrimAtPath("/Groom/Follicles"))
    np.testing.assert_array_equal(np.asarray(pts.GetIdsAttr().Get()), strands.follicle_ids)
    layer_pv = UsdGeom.PrimvarsAPI(pts.GetPrim()).GetPrimvar("layer")
    assert layer_pv.GetInterpolation() == UsdGeom.Tokens.vertex
    np.testing.assert_array_equal(np.asarray(layer_pv.Get()), strands.layers)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Groom/Head"))
    assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
    assert len(mesh.GetNormalsAttr().Get()) == 5
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Groom/Strands"))
    pv = UsdGeom.PrimvarsAPI(curves.GetPrim())
    for name in ("follicleId", "layer", "displayColor"):
        assert pv.GetPrimvar(name).GetInterpolation() == UsdGeom.Tokens.uniform
    validate(files)


def test_export_bytes_are_deterministic(tmp_path):
    strands = make_strands()
    a = groom_layers(strands, head=make_head(), follicles=make_follicles(strands))
    b = groom_layers(strands, head=make_head(), follicles=make_follicles(strands))
    assert a.keys() == b.keys() and all(a[k] == b[k] for k in a)
    validate(Files.from_mapping(a))
    for blob in a.values():
        assert b"hairgraph-usd-" not in blob and b"/tmp" not in blob  # no temp paths leak in


@pytest.mark.parametrize("basis", ["catmullRom", "bspline"])
def test_cubic_export_is_resampled_and_pinned(tmp_path, basis):
    strands = make_strands()
    files = export_groom(strands, curve_type="cubic", basis=basis, resample_to=8)
    validate(files)
    stage = Usd.Stage.Open(str(write(files, tmp_path) / "groom.usda"))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Groom/Strands"))
    assert curves.GetTypeAttr().Get() == "cubic" and curves.GetBasisAttr().Get() == basis
    assert curves.GetWrapAttr().Get() == "pinned"
    assert list(curves.GetCurveVertexCountsAttr().Get()) == [8] * len(strands)
    back = read_strands(tmp_path / "groom.usda")
    o, ob = strands.offsets, back.offsets
    np.testing.assert_allclose(back.points[ob[:-1]], strands.points[o[:-1]], atol=1e-3)  # roots kept
    np.testing.assert_allclose(back.points[ob[1:] - 1], strands.points[o[1:] - 1], atol=1e-3)  # tips kept


def test_bad_parameters_fail_the_node():
    strands = make_strands()
    with pytest.raises(NodeError):
        export_groom(strands, resample_to=1)
    one_point = Strands(np.zeros((3, 3), np.float32), np.array([1, 2], np.int32), np.zeros(2, np.int32),
                        np.zeros(2, np.int32))
    with pytest.raises(NodeError):
        export_groom(one_point)


def _zup_stage(path: pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    """A DCC-like groom: Z up, centimetres, curves under a translated and scaled Xform."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    xf = UsdGeom.Xform.Define(stage, "/char")
    xf.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    xf.AddScaleOp().Set(Gf.Vec3f(2, 2, 2))
    pts = np.array([[0, 0, 10], [0, 1, 9], [0, 2, 8], [1, 0, 10], [1, 0, 8]], np.float32)
    counts = np.array([3, 2], np.int32)
    curves = UsdGeom.BasisCurves.Define(stage, "/char/hair")
    curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    curves.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
    curves.CreateTypeAttr("linear")
    curves.CreateWidthsAttr(Vt.FloatArray([0.01]))
    curves.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    mesh = UsdGeom.Mesh.Define(stage, "/char/scalp")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)))
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    stage.SetDefaultPrim(xf.GetPrim())
    stage.GetRootLayer().Save()
    world = pts * 2 + np.array([1, 2, 3])
    return counts, np.c_[world[:, 0], world[:, 2], -world[:, 1]] * 10.0  # cm -> mm, Z up -> Y up


def test_read_zup_centimetre_file_from_elsewhere(tmp_path):
    counts, expected = _zup_stage(tmp_path / "dcc.usda")
    back = read_strands(tmp_path / "dcc.usda")
    np.testing.assert_array_equal(back.counts, counts)
    np.testing.assert_allclose(back.points, expected, atol=1e-4)
    np.testing.assert_allclose(back.widths, 0.01 * 2 * 10, rtol=1e-6)  # constant width, scaled
    assert np.all(back.follicle_ids == -1)
    mesh = read_mesh(tmp_path / "dcc.usda")
    assert mesh.faces.shape == (2, 3)  # the quad, fan-triangulated
    # the scalp quad faces +Z in the file (up); in hairgraph's Y-up world it faces +Y
    np.testing.assert_allclose(mesh.face_normals(), [[0, 1, 0], [0, 1, 0]], atol=1e-12)
    # round trip: our export of what we read reads back the same
    files = export_groom(back, mesh, units="cm")
    validate(files)
    again = read_strands(write(files, tmp_path / "out") / "groom.usda")
    np.testing.assert_allclose(again.points, back.points, atol=1e-4)


def test_read_errors_name_the_file(tmp_path):
    with pytest.raises(NodeError, match="no such file"):
        read_strands(tmp_path / "missing.usda")
    (tmp_path / "bad.usda").write_text("#usda 1.0\ndef Xform ( oops")
    with pytest.raises(NodeError, match="bad.usda"):
        read_strands(tmp_path / "bad.usda")
    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    UsdGeom.Xform.Define(stage, "/a")
    stage.GetRootLayer().Save()
    with pytest.raises(NodeError, match="no BasisCurves"):
        read_strands(tmp_path / "empty.usda")
    with pytest.raises(NodeError, match="no Mesh"):
        read_mesh(tmp_path / "empty.usda")


@pytest.mark.parametrize("units, curve_type", [("m", "linear"), ("cm", "cubic"), ("mm", "linear")])
def test_every_extent_is_exactly_what_usdgeom_computes(tmp_path, units, curve_type):
    strands = make_strands()
    files = export_groom(strands, make_head(), make_follicles(strands), make_strands(5, seed=3), units=units,
                         curve_type=curve_type, resample_to=6 if curve_type == "cubic" else 0)
    validate(files, fail_on="warning")  # the extent-exact check among them
    stage = Usd.Stage.Open(str(write(files, tmp_path) / "groom.usda"))
    boundables = [p for p in stage.Traverse() if p.IsA(UsdGeom.Boundable)]
    assert {str(p.GetPath()) for p in boundables} >= {"/Groom/Head", "/Groom/Follicles", "/Groom/Strands",
                                                      "/Groom/Guides"}
    for prim in boundables:
        b = UsdGeom.Boundable(prim)
        authored = np.asarray(b.GetExtentAttr().Get(), np.float32)
        computed = np.asarray(UsdGeom.Boundable.ComputeExtentFromPlugins(b, Usd.TimeCode.Default()), np.float32)
        assert authored.dtype == np.float32 and authored.shape == (2, 3)
        np.testing.assert_array_equal(authored.view(np.uint32), computed.view(np.uint32), err_msg=str(prim.GetPath()))


def test_render_hair_carries_its_guides_and_weights(tmp_path):
    """guide_ids / guide_weights (strands.interpolate's) on /Groom/Strands: uniform primvars of
    elementSize k, indices of /Groom/Guides' curves; validated; none without them."""
    strands, guides = make_strands(40), make_strands(6, seed=3)
    rng = np.random.default_rng(0)
    ids = rng.integers(0, len(guides), size=(len(strands), 3)).astype(np.int32)
    ids[::7, 2] = -1
    weights = rng.random((len(strands), 3)).astype(np.float32)
    weights[ids < 0] = 0.0
    weights /= weights.sum(axis=1, keepdims=True)
    files = export_groom(strands, guides=guides, guide_ids=ids, guide_weights=weights)
    validate(files)
    stage = Usd.Stage.Open(str(write(files, tmp_path) / "groom.usda"))
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Groom/Strands"))
    for name, expected in (("guideIds", ids), ("guideWeights", weights)):
        p = pv.GetPrimvar(name)
        assert p.GetInterpolation() == UsdGeom.Tokens.uniform and p.GetElementSize() == 3
        np.testing.assert_array_equal(np.asarray(p.Get()).reshape(-1, 3), expected)
    assert not UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Groom/Guides")).HasPrimvar("guideIds")
    plain = Usd.Stage.Open(str(write(export_groom(strands, guides=guides), tmp_path / "plain") / "groom.usda"))
    assert not UsdGeom.PrimvarsAPI(plain.GetPrimAtPath("/Groom/Strands")).HasPrimvar("guideIds")
    with pytest.raises(NodeError) as e:
        export_groom(strands, guides=guides, guide_ids=ids[:-1])
    assert e.value.input == "guide_ids"
    with pytest.raises(NodeError) as e:
        export_groom(strands, guides=guides, guide_weights=weights)
    assert e.value.input == "guide_weights"
    with pytest.raises(NodeError) as e:
        export_groom(strands, guides=guides, guide_ids=ids + len(guides))
    assert e.value.input == "guide_ids"
