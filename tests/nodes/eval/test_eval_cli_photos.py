"""``hairgraph eval GROOM [GT] --capture DIR``: photo consistency from the shell, alone or with the
strand accuracy."""

from __future__ import annotations

import argparse
import json

import pytest

from hairgraph.nodes.eval._cli import register_command
from hairgraph.nodes.usd import export_groom


def _parse(argv):
    parser = argparse.ArgumentParser(prog="hairgraph")
    register_command(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["eval", *argv])


@pytest.fixture(scope="module")
def folders(photo_case, tmp_path_factory):
    """(capture folder, groom.usda of the true groom)."""
    _, truth, files = photo_case
    root = tmp_path_factory.mktemp("cli_photos")
    for name, blob in files.items():
        (root / "capture" / name).parent.mkdir(parents=True, exist_ok=True)
        (root / "capture" / name).write_bytes(blob)
    for name, blob in export_groom(truth).items():
        (root / "groom" / name).parent.mkdir(parents=True, exist_ok=True)
        (root / "groom" / name).write_bytes(blob)
    return root / "capture", root / "groom" / "groom.usda"


def test_capture_alone_scores_without_ground_truth(folders, tmp_path, capsys):
    capture, groom = folders
    args = _parse([str(groom), "--capture", str(capture), "--json", str(tmp_path / "p.json"),
                   "--report", str(tmp_path / "report"), "--max-width", "480"])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    assert "photo consistency" in printed and "IoU" in printed and "front" in printed
    m = json.loads((tmp_path / "p.json").read_text())
    assert m["format"] == "hairgraph.eval.photos/1"
    assert m["overall"]["silhouette"]["iou"] >= 0.97 and m["settings"]["max_width"] == 480
    assert m["views"][0]["size"] == [480, 360] and m["views"][0]["scale"] == 1.0
    assert m["groom"]["file"] == str(groom) and m["capture"] == str(capture)
    page = (tmp_path / "report" / "index.html").read_text()
    assert "Photo consistency" in page and "Strand accuracy" not in page
    assert (tmp_path / "report" / "photos" / "front_silhouette.png").read_bytes().startswith(b"\x89PNG")
    assert json.loads((tmp_path / "report" / "photos.json").read_text()) == m


def test_ground_truth_and_capture_give_both_sections(folders, tmp_path, capsys):
    capture, groom = folders
    args = _parse([str(groom), str(groom), "--capture", str(capture), "--json", str(tmp_path / "m.json"),
                   "--report", str(tmp_path / "report"), "--max-width", "240", "--no-renders"])  # scaled to half
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    assert "2 mm  20 deg" in printed and "photo consistency" in printed
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["format"] == "hairgraph.eval/2" and m["thresholds"][0]["signed"]["f1"] == 1.0
    assert m["photos"]["format"] == "hairgraph.eval.photos/1" and m["photos"]["views"][0]["size"] == [240, 180]
    # the capture's head and shell shape the region metrics when none are given
    assert m["inside_head"] is not None and m["outside_shell"] is not None
    page = (tmp_path / "report" / "index.html").read_text()
    assert "Strand accuracy" in page and "Photo consistency" in page
    assert (tmp_path / "report" / "photos" / "top_orientation.png").is_file()


@pytest.mark.parametrize("argv, message", [
    (["GROOM"], "nothing to compare the groom with"),
    (["GROOM", "--capture", "NOWHERE"], "no such capture folder"),
])
def test_bad_use_exits_2_with_a_message(folders, tmp_path, capsys, argv, message):
    _, groom = folders
    argv = [str(groom) if a == "GROOM" else str(tmp_path / "nowhere") if a == "NOWHERE" else a for a in argv]
    args = _parse(argv)
    assert args.func(args) == 2
    assert message in capsys.readouterr().err


def test_max_width_must_be_a_size(folders):
    capture, groom = folders
    with pytest.raises(SystemExit):
        _parse([str(groom), "--capture", str(capture), "--max-width", "10"])


def test_a_capture_without_a_head_takes_the_grooms_head(photo_case, tmp_path, capsys):
    """Photographs alone (no head mesh in the capture): the groom's /Groom/Head occludes its
    hair, as the capture's head would; without one, hair behind the head shows through the face
    and the IoU falls (a note says so)."""
    from hairgraph.nodes.capture import capture_files, photographs_only

    cap, truth, _ = photo_case
    for name, blob in capture_files(photographs_only(cap)).items():
        (tmp_path / "photos" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "photos" / name).write_bytes(blob)
    scores = {}
    for kind, head in (("with", cap.head), ("without", None)):
        for name, blob in export_groom(truth, head).items():
            (tmp_path / kind / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / kind / name).write_bytes(blob)
        args = _parse([str(tmp_path / kind / "groom.usda"), "--capture", str(tmp_path / "photos"),
                       "--json", str(tmp_path / f"{kind}.json"), "--max-width", "480"])
        assert args.func(args) == 0
        scores[kind] = (json.loads((tmp_path / f"{kind}.json").read_text()), capsys.readouterr().err)
    with_head, note = scores["with"]
    assert "the groom's /Groom/Head" in note
    assert with_head["overall"]["silhouette"]["iou"] >= 0.97  # as with the capture's own head
    without, note = scores["without"]
    assert "neither the capture nor the groom has a head mesh" in note
    front = {v["name"]: v for v in without["views"]}["front"]
    assert front["silhouette"]["iou"] < with_head["overall"]["silhouette"]["iou"] - 0.05
