"""graphs/photos_only.json (issue 16): reconstruct.json on a capture of photographs alone, the
head, shell, scalp and parting found in the photographs."""

import json
import pathlib

import numpy as np
import pytest

import hairgraph

GRAPHS = pathlib.Path(__file__).resolve().parents[2] / "graphs"


def test_photos_only_is_reconstruct_after_the_capture_is_completed():
    """Every node after capture.complete (named load, as reconstruct.json's capture.load) is
    reconstruct.json's, verbatim; the inputs and outputs are reconstruct.json's."""
    rec = json.loads((GRAPHS / "reconstruct.json").read_text())
    photos = json.loads((GRAPHS / "photos_only.json").read_text())
    assert photos["inputs"] == rec["inputs"]
    assert {k: v for k, v in photos["outputs"].items() if k in rec["outputs"]} == rec["outputs"]
    nodes = photos["nodes"]
    for nid, node in rec["nodes"].items():
        if nid != "load":
            assert nodes[nid] == node, nid
    assert nodes["read"] == {**nodes["read"], "type": "capture.read", "params": {"path": "$inputs.capture"}}
    assert nodes["load"]["type"] == "capture.complete"
    assert nodes["load"]["inputs"] == {"capture": "read", "head": "fitted_head", "shell": "hull",
                                       "scalp": "found_scalp", "parting": "found_parting.parting"}
    finders = {nid: nodes[nid]["type"] for nid in ("hull", "fitted_head", "found_scalp", "found_parting")}
    assert finders == {"hull": "shell.visual_hull", "fitted_head": "mesh.fit_template",
                       "found_scalp": "scalp.from_photos", "found_parting": "follicles.find_parting"}
    # the template is its own node (built beside the first nodes, cached for every capture)
    assert nodes["template"]["type"] == "synthetic.head"
    assert nodes["fitted_head"]["inputs"]["template_head"] == "template.head"
    # the finders read the capture as given, never the completed one
    for nid in finders:
        assert "load" not in {v.split(".")[0] for v in nodes[nid]["inputs"].values()}, nid
    hairgraph.load_graph(GRAPHS / "photos_only.json").validate()


@pytest.fixture(scope="module")
def small_capture(tmp_path_factory):
    """A small synthetic capture with head masks, written whole and as its views alone."""
    from hairgraph.nodes.capture import capture_files, photographs_only
    from hairgraph.nodes.synthetic import capture, groom, head

    root = tmp_path_factory.mktemp("photos-only")
    h = head(triangles=12000)
    g = groom(h.head, count=1500, points=60, length=220.0, seed=3)
    # 1,500 strands drawn 3 mm wide (each stands for many hairs), so that the hair masks are solid
    shot = capture(h.head, g.strands, g.parting, width=648, height=486, hair_width=3.0, head_masks=True, folder="")
    for sub, files in (("whole", shot.files), ("photos", capture_files(photographs_only(shot.capture)))):
        for name, data in files.items():
            path = root / sub / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    return {"root": root, "head": h.mesh, "strands": g.strands, "shell": shot.capture.shell}


@pytest.mark.slow
def test_a_capture_of_views_alone_runs_end_to_end(small_capture, tmp_path):
    """The views (photographs, hair and head masks, cameras, landmarks) are enough: a groom
    comes out, its strands out of the head it fitted and near the true hair."""
    from pxr import Usd, UsdGeom

    from hairgraph.nodes.capture import load_capture
    from hairgraph.nodes.eval import strand_metrics
    from hairgraph.nodes.voxels import inside_mesh

    folder = small_capture["root"] / "photos"
    bare = json.loads((folder / "capture.json").read_text())
    assert not {"head_mesh", "hair_shell", "hair_traces", "scalp_boundary", "parting"} & set(bare)
    assert load_capture(folder).head is None
    graph = json.loads((GRAPHS / "photos_only.json").read_text())
    graph["outputs"].update(head="fitted_head")
    out = tmp_path / "out"
    result = hairgraph.execute(graph, inputs={"capture": str(folder), "strands": 1500, "render_strands": 3000},
                               out_dir=out, cache=tmp_path / "cache", jobs=2)
    result.raise_for_error()
    stage = Usd.Stage.Open(str(out / "groom.usda"))
    assert len(UsdGeom.BasisCurves(stage.GetPrimAtPath("/Groom/Strands")).GetCurveVertexCountsAttr().Get()) == 3000
    strands, head = result.outputs["strands"], result.outputs["head"]
    assert len(strands) > 1000
    assert int(inside_mesh(head, strands.points).sum()) == 0  # out of the head it reconstructed
    m = strand_metrics(strands, small_capture["strands"], head=small_capture["head"], shell=small_capture["shell"])
    loose = next(t for t in m["thresholds"] if t["distance_mm"] == 4 and t["angle_deg"] == 90)
    assert loose["unsigned"]["precision"] > 0.5  # a reconstruction of this hair, not noise
    assert 0.0 <= result.outputs["parting_confidence"] <= 1.0
    assert (out / "report" / "index.html").is_file()
