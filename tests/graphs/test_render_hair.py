"""graphs/reconstruct.json's render hair through the engine: its ``render_hair`` and ``export``
nodes, taken verbatim from the graph file, on a small synthetic groom standing in for the
cleared reconstruction (the guides); the USD read back with pxr. ``render_strands`` 0 passes
the guides through: they are ``/Groom/Strands`` and there is no ``/Groom/Guides``."""

import json
import pathlib

import numpy as np
import pytest

import hairgraph

GRAPHS = pathlib.Path(__file__).resolve().parents[2] / "graphs"
GUIDES = 300


@pytest.fixture(autouse=True, scope="module")
def node_library():
    hairgraph.load_plugins()


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One cache for the module: the head and the groom are made once."""
    return tmp_path_factory.mktemp("render-hair-cache")


def render_graph(render_strands: int) -> dict:
    """reconstruct.json's render_hair, render_colour and export nodes, upstream nodes replaced
    by a synthetic head and groom: ``clear`` and ``colour`` (the guides, before and after their
    colour) are the groom, ``load.head`` the head mesh, ``layers`` the groom's roots as
    follicles (none here), ``region`` the hair volume (none here)."""
    rec = json.loads((GRAPHS / "reconstruct.json").read_text())
    rename = {"clear": "groom.strands", "colour": "groom.strands", "load.head": "head.mesh", "scalp": "scalp",
              "render_roots": "render_roots"}
    render = dict(rec["nodes"]["render_hair"])
    render["inputs"] = {k: rename[v] for k, v in render["inputs"].items() if v in rename}  # no grid here
    colour = dict(rec["nodes"]["render_colour"])
    colour["inputs"] = {k: rename.get(v, v) for k, v in colour["inputs"].items()}
    export = dict(rec["nodes"]["export"])
    export["inputs"] = {k: rename.get(v, v) for k, v in export["inputs"].items() if v != "layers"}
    return {
        "format": "hairgraph/1",
        "description": "test: reconstruct.json's render hair on a small synthetic groom",
        "inputs": {"render_strands": dict(rec["inputs"]["render_strands"], default=render_strands),
                   "inset": rec["inputs"]["inset"]},
        "nodes": {
            "head": {"type": "synthetic.head", "params": {"resolution": 4.0, "triangles": 4000}},
            "groom": {"type": "synthetic.groom", "inputs": {"head": "head.head"},
                      "params": {"count": GUIDES, "length": 60.0, "points": 30, "waviness": 0.0}},
            "scalp": {"type": "scalp.region", "inputs": {"head": "head.mesh", "boundary": "head.scalp_boundary"}},
            "render_roots": rec["nodes"]["render_roots"],
            "render_hair": render,
            "render_colour": colour,
            "export": export,
        },
        "outputs": {"groom": "export", "guides": "groom.strands", "render_hair": "render_colour.strands",
                    "head": "head.mesh"},
    }


def read_curves(stage, path):
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath(path)
    if not prim.IsValid():
        return None
    return UsdGeom.BasisCurves(prim)


def test_render_hair_and_guides_on_the_stage(tmp_path, cache):
    from pxr import Usd, UsdGeom

    from hairgraph.nodes.voxels import inside_mesh

    result = hairgraph.execute(render_graph(2000), out_dir=tmp_path / "out", cache=cache)
    result.raise_for_error()
    stage = Usd.Stage.Open(str(tmp_path / "out" / "groom.usda"))
    strands, guides = read_curves(stage, "/Groom/Strands"), read_curves(stage, "/Groom/Guides")
    assert strands is not None and guides is not None
    counts = np.asarray(strands.GetCurveVertexCountsAttr().Get())
    assert len(counts) == 2000 and len(guides.GetCurveVertexCountsAttr().Get()) == GUIDES
    assert guides.GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    assert strands.GetPurposeAttr().Get() in (None, UsdGeom.Tokens.default_)
    pv = UsdGeom.PrimvarsAPI(strands.GetPrim())
    ids, weights = pv.GetPrimvar("guideIds"), pv.GetPrimvar("guideWeights")
    k = ids.GetElementSize()
    assert k == 4 and weights.GetElementSize() == k
    assert ids.GetInterpolation() == weights.GetInterpolation() == UsdGeom.Tokens.uniform
    ids, weights = np.asarray(ids.Get()).reshape(-1, k), np.asarray(weights.Get()).reshape(-1, k)
    assert ids.shape == (2000, k) and ids.max() < GUIDES and ids[:, 0].min() >= 0
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-5)
    assert np.all(weights[ids < 0] == 0)
    fid = np.asarray(pv.GetPrimvar("follicleId").Get())
    assert len(np.unique(fid)) == 2000
    gfid = np.asarray(UsdGeom.PrimvarsAPI(guides.GetPrim()).GetPrimvar("follicleId").Get())
    np.testing.assert_array_equal(gfid, result.outputs["guides"].follicle_ids)
    # both bound to the scalp; nothing inside the head (exact test)
    for curves in (strands, guides):
        assert UsdGeom.PrimvarsAPI(curves.GetPrim()).GetPrimvar("surface_uv_coordinate").IsDefined()
    hair = result.outputs["render_hair"]
    assert int(inside_mesh(result.outputs["head"], hair.points).sum()) == 0
    report = hairgraph.execute({"format": "hairgraph/1", "nodes": {"v": {"type": "usd.validate", "params": {
        "path": str(tmp_path / "out" / "groom.usda")}}}, "outputs": {"r": "v"}}, cache=cache)
    report.raise_for_error()


def test_render_strands_zero_exports_the_guides_as_strands(tmp_path, cache):
    from pxr import Usd

    result = hairgraph.execute(render_graph(0), out_dir=tmp_path / "out", cache=cache)
    result.raise_for_error()
    assert result.outputs["render_hair"] is result.outputs["guides"] or np.array_equal(
        result.outputs["render_hair"].points, result.outputs["guides"].points)
    assert not (tmp_path / "out" / "layers" / "guides.usdc").exists()
    stage = Usd.Stage.Open(str(tmp_path / "out" / "groom.usda"))
    assert read_curves(stage, "/Groom/Guides") is None
    strands = read_curves(stage, "/Groom/Strands")
    assert len(strands.GetCurveVertexCountsAttr().Get()) == GUIDES
    assert not strands.GetPrim().HasAttribute("primvars:guideIds")
