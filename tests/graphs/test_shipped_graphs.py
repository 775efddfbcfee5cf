"""The graph files that ship: they validate, the demo runs graphs/reconstruct.json's pipeline
unchanged, reconstruct.json is the seed pipeline with its declared changes, and the demo runs
end to end (at reduced size) to a USD groom, previews and a report."""

import json
import pathlib

import pytest

import hairgraph

GRAPHS = pathlib.Path(__file__).resolve().parents[2] / "graphs"


@pytest.fixture(autouse=True, scope="module")
def node_library():
    hairgraph.load_plugins()


@pytest.mark.parametrize("path", sorted(GRAPHS.glob("*.json")), ids=lambda p: p.name)
def test_shipped_graph_validates(path):
    graph = hairgraph.load_graph(path)
    graph.validate()
    doc = json.loads(path.read_text())
    assert doc["format"] == "hairgraph/1" and doc["$schema"] == "../schemas/graph.schema.json"


def test_demo_runs_the_reconstruct_pipeline_unchanged():
    rec = json.loads((GRAPHS / "reconstruct.json").read_text())
    demo = json.loads((GRAPHS / "demo.json").read_text())
    assert rec["nodes"]["load"]["type"] == "capture.load" and demo["nodes"]["load"]["type"] == "capture.unpack"
    for nid, node in rec["nodes"].items():
        if nid in ("load", "report"):  # the demo's report is the ground-truth one, with the photo section in it
            continue
        assert nid in demo["nodes"], f"demo lacks the reconstruct node {nid!r}"
        mine = demo["nodes"][nid]
        assert mine["type"] == node["type"], nid
        assert mine.get("inputs", {}) == node.get("inputs", {}), nid
        params = {k: ("$inputs.follicles" if v == "$inputs.strands" else v) for k, v in node.get("params", {}).items()}
        assert mine.get("params", {}) == params, nid
    # the same defaults for every pipeline input (the demo's "follicles" is reconstruct's "strands")
    for name, spec in rec["inputs"].items():
        if name not in ("capture", "strands"):
            assert demo["inputs"][name] == spec, name
    assert demo["inputs"]["follicles"]["default"] == demo["inputs"]["strands"]["default"]
    assert demo["nodes"]["report"]["params"] == rec["nodes"]["report"]["params"] == {"folder": "report"}
    assert demo["nodes"]["eval"]["inputs"]["photos"] == rec["nodes"]["report"]["inputs"]["files"] == "photos.report"


def test_reconstruct_is_the_seed_pipeline_with_its_declared_changes():
    seed = json.loads((GRAPHS / "seed.json").read_text())
    rec = json.loads((GRAPHS / "reconstruct.json").read_text())
    assert list(rec["inputs"])[0] == "capture"
    assert set(seed["inputs"]) <= set(rec["inputs"])  # every seed input works on reconstruct too
    # the same outputs; the strands come from clear_head, the last geometric step (after
    # resampling, so that no exported point lies inside the head), coloured from the
    # photographs; the render hair beside them
    assert rec["outputs"] == {**seed["outputs"], "strands": "colour", "render_hair": "render_colour.strands",
                              "photo_metrics": "photos.metrics", "report": "report"}
    assert seed["outputs"]["strands"] == "resample"
    changed = {"grow", "resample", "export"}  # growth rules; resample reads the waved strands, export the cleared
    for nid, node in seed["nodes"].items():
        if nid not in changed:
            assert rec["nodes"][nid] == node, nid
    assert rec["nodes"]["wave"]["type"] == "strands.wave"
    assert rec["nodes"]["wave"]["inputs"]["strands"] == "smooth"
    assert "amplitude" not in rec["nodes"]["wave"].get("params", {})  # measured in the photographs
    assert rec["nodes"]["clear"]["type"] == "strands.clear_head"
    assert rec["nodes"]["resample"]["inputs"] == {"strands": "wave"}
    assert rec["nodes"]["clear"]["inputs"]["strands"] == "resample"
    assert rec["nodes"]["colour"] == {**rec["nodes"]["colour"], "type": "strands.colour_from_photos",
                                      "inputs": {"capture": "load.capture", "strands": "clear", "head": "load.head"}}
    assert rec["nodes"]["export"]["inputs"]["strands"] == "render_colour.strands"
    grow = rec["nodes"]["grow"]["params"]
    assert rec["inputs"]["on_exit"]["default"] != "stop" and grow["inset"] == "$inputs.inset"


def test_reconstruct_writes_the_photo_report_by_default():
    """Issue 14: every reconstruction is scored against its own photographs (eval.photos, no
    ground truth) and its report written under report/."""
    rec = json.loads((GRAPHS / "reconstruct.json").read_text())
    photos = rec["nodes"]["photos"]
    assert photos["type"] == "eval.photos"
    assert photos["inputs"] == {"capture": "load.capture", "strands": "colour", "head": "load.head"}
    assert rec["nodes"]["report"] == {**rec["nodes"]["report"], "type": "files.under",
                                      "inputs": {"files": "photos.report"}, "params": {"folder": "report"}}
    assert rec["outputs"]["report"] == "report" and rec["outputs"]["photo_metrics"] == "photos.metrics"


def test_reconstruct_render_hair_from_the_guides():
    """The cleared reconstruction is the guides; strands.interpolate makes the render hair on
    the scalp region inside the hair volume (render_strands, 0 = none); the export writes the
    render hair as /Groom/Strands and the guides, with each strand's guides and weights."""
    rec = json.loads((GRAPHS / "reconstruct.json").read_text())
    seed = json.loads((GRAPHS / "seed.json").read_text())
    order = list(rec["nodes"])
    assert order.index("clear") < order.index("colour") < order.index("render_colour") < order.index("export")
    assert order.index("clear") < order.index("render_hair") < order.index("render_colour")
    node = rec["nodes"]["render_hair"]
    assert node["type"] == "strands.interpolate"
    # shaped from the cleared guides while colour_from_photos colours them (independent work),
    # then coloured from the coloured guides with the same weights
    assert node["inputs"] == {"guides": "clear", "head": "load.head", "follicles": "render_roots", "grid": "region"}
    # its roots packed on the scalp region by a node of their own (beside the flow and growth)
    assert rec["nodes"]["render_roots"] == {**rec["nodes"]["render_roots"], "type": "follicles.hcp",
                                            "inputs": {"region": "scalp"},
                                            "params": {"count": "$inputs.render_strands"}}
    assert rec["nodes"]["render_colour"] == {**rec["nodes"]["render_colour"], "type": "strands.colour_from_guides",
                                             "inputs": {"strands": "render_hair.strands", "guides": "colour",
                                                        "guide_ids": "render_hair.guide_ids",
                                                        "guide_weights": "render_hair.guide_weights"}}
    assert node["params"]["count"] == "$inputs.render_strands"
    # the render hair keeps to the guides' volume: the same inset from the shell as the growth
    assert node["params"]["inset"] == rec["nodes"]["grow"]["params"]["inset"] == "$inputs.inset"
    assert rec["inputs"]["render_strands"]["type"] == "integer"
    assert rec["inputs"]["render_strands"]["default"] == 100_000
    assert rec["nodes"]["export"]["inputs"] == {
        "strands": "render_colour.strands", "guides": "render_colour.guides", "guide_ids": "render_hair.guide_ids",
        "guide_weights": "render_hair.guide_weights", "head": "load.head", "follicles": "layers"}
    # the guides stay the "strands" output (comparable with seed.json's), the render hair beside
    assert rec["outputs"]["strands"] == "colour" and rec["outputs"]["render_hair"] == "render_colour.strands"
    # the seed pipeline has no render hair
    assert "render_strands" not in seed["inputs"]
    assert all(n["type"] != "strands.interpolate" for n in seed["nodes"].values())
    graph = hairgraph.load_graph(GRAPHS / "reconstruct.json")
    graph.validate()


def test_demo_evaluates_guides_and_render_hair():
    """demo.json's metrics are the guides' (comparable with seed.json's and past numbers);
    render_metrics the render hair's against the same truth."""
    demo = json.loads((GRAPHS / "demo.json").read_text())
    nodes = demo["nodes"]
    assert nodes["eval"]["inputs"]["pred"] == "clear"
    assert demo["outputs"]["metrics"] == "eval.metrics"
    ev = nodes[demo["outputs"]["render_metrics"].split(".")[0]]
    assert ev["type"] == "eval.strands" and ev["inputs"]["pred"] == "render_colour.strands"
    assert ev["inputs"]["truth"] == nodes["eval"]["inputs"]["truth"]


def test_demo_shows_the_photographs_colour():
    """The demo's groom has a colour pattern worth recovering; the previews and the photo
    scores read the strands coloured from the photographs (the contact sheet's reconstruction
    column in the photographs' colour), the truth previews the truth's own colours."""
    demo = json.loads((GRAPHS / "demo.json").read_text())
    nodes = demo["nodes"]
    assert nodes["groom"]["params"]["colour_pattern"] == "streaks"
    assert nodes["previews"]["inputs"]["strands"] == "colour" and nodes["photos"]["inputs"]["strands"] == "colour"
    assert nodes["truth_previews"]["inputs"]["strands"] == "groom.strands"
    assert nodes["colour"]["type"] == "strands.colour_from_photos"


def test_gabor_variant_differs_from_seed_only_in_the_2d_observations():
    seed = json.loads((GRAPHS / "seed.json").read_text())["nodes"]
    gabor = json.loads((GRAPHS / "gabor.json").read_text())["nodes"]
    assert gabor["orientation"]["type"] == "image.gabor_orientation"
    assert gabor["oriented"]["type"] == "image.orientation_samples"
    assert gabor["samples"]["inputs"]["strokes"] == "oriented.samples"
    for nid, node in seed.items():
        if nid in ("strokes", "oriented", "samples"):
            continue
        assert gabor[nid] == node, nid


@pytest.mark.slow
def test_demo_end_to_end_at_reduced_size(tmp_path):
    from pxr import Usd, UsdGeom

    out = tmp_path / "out"
    inputs = {"strands": 1500, "follicles": 1500, "width": 648, "height": 486, "render_strands": 6000}
    result = hairgraph.execute(GRAPHS / "demo.json", inputs=inputs, out_dir=out, cache=tmp_path / "cache", jobs=2)
    result.raise_for_error()
    stage = Usd.Stage.Open(str(out / "groom.usda"))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Groom/Strands"))
    counts = curves.GetCurveVertexCountsAttr().Get()
    assert len(counts) == 6000  # the render hair
    guides = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Groom/Guides"))
    assert guides.GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    n_guides = len(guides.GetCurveVertexCountsAttr().Get())
    assert n_guides > 1000
    assert UsdGeom.PrimvarsAPI(curves.GetPrim()).GetPrimvar("guideIds").GetElementSize() == 4
    assert result.outputs["render_metrics"]["pred"]["strands"] == 6000
    assert result.outputs["metrics"]["pred"]["strands"] == n_guides
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    assert (out / "contact_sheet.png").stat().st_size > 10_000
    assert (out / "report" / "index.html").is_file()
    assert (out / "capture" / "capture.json").is_file()
    metrics = result.outputs["metrics"]
    loose = next(t for t in metrics["thresholds"] if t["distance_mm"] == 4 and t["angle_deg"] == 90)
    # a reconstruction, not noise: most predicted points lie near true hair
    assert loose["unsigned"]["precision"] > 0.5
    # a second run is served from the cache and writes the same files
    again = hairgraph.execute(
        GRAPHS / "demo.json",
        inputs=inputs,
        out_dir=tmp_path / "out2", cache=tmp_path / "cache", jobs=2)
    again.raise_for_error()
    assert all(n["cache_hit"] for n in again.report["nodes"].values() if "cache_hit" in n)
    assert (tmp_path / "out2" / "groom.usda").read_bytes() == (out / "groom.usda").read_bytes()
    # render_strands 0: no render hair, the guides are /Groom/Strands (only the nodes after clear run)
    none = hairgraph.execute(GRAPHS / "demo.json", inputs={**inputs, "render_strands": 0},
                             out_dir=tmp_path / "out3", cache=tmp_path / "cache", jobs=2)
    none.raise_for_error()
    stage = Usd.Stage.Open(str(tmp_path / "out3" / "groom.usda"))
    assert not stage.GetPrimAtPath("/Groom/Guides").IsValid()
    strands = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Groom/Strands"))
    assert len(strands.GetCurveVertexCountsAttr().Get()) == n_guides
    assert none.report["nodes"]["grow"]["cache_hit"]
