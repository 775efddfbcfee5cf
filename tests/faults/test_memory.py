"""Defect 4 of issue 18: inputs inside their ranges that would exhaust memory fail at once,
naming the input and the estimate, against a budget (--memory-limit, HAIRGRAPH_MEMORY_LIMIT,
default a fraction of the memory available); the refusal itself stays far below the budget."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import hairgraph
from hairgraph import HairgraphError, NodeError

from faults_helpers import run_cli, run_python
from fault_captures import write_tiny_capture
from hostile_images import png_bomb

SEED = os.path.join(os.path.dirname(__file__), "..", "..", "graphs", "seed.json")


@pytest.fixture
def budget():
    def set_(size):
        hairgraph.set_memory_limit(size)
    yield set_
    hairgraph.set_memory_limit(None)


def test_the_default_budget_is_a_fraction_of_the_memory_there_is(monkeypatch):
    from hairgraph import _memory

    monkeypatch.delenv(_memory.MEMORY_LIMIT_ENV, raising=False)
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert 0 < hairgraph.memory_limit() <= total * _memory.DEFAULT_FRACTION + 1
    monkeypatch.setenv(_memory.MEMORY_LIMIT_ENV, "3G")
    assert hairgraph.memory_limit() == 3 << 30
    with pytest.raises(NodeError, match="needs about 4.0 GiB, more than the memory budget of 3.0 GiB"):
        hairgraph.check_memory(4 << 30, what="a thing", input="x")
    hairgraph.check_memory(float(2 << 30), what="a thing")
    with pytest.raises(NodeError):
        hairgraph.check_memory(float("nan"), what="a thing")


def test_an_address_space_rlimit_lowers_the_default_budget():
    p = run_python("import resource, hairgraph\n"
                   "resource.setrlimit(resource.RLIMIT_AS, (4 << 30, resource.RLIM_INFINITY))\n"
                   "print(hairgraph.memory_limit())", env={"HAIRGRAPH_MEMORY_LIMIT": ""})
    assert p.returncode == 0, p.stderr
    assert int(p.stdout) == int((4 << 30) * 0.75)


def test_a_small_png_declaring_a_huge_image_is_refused_from_its_header(tmp_path, budget):
    from hairgraph.nodes._imageio import read_pixels

    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(png_bomb(12000, 12000))  # 140 kB of file, 576 MB as float32
    assert bomb.stat().st_size < 200_000
    budget("256M")
    with pytest.raises(HairgraphError, match=r"bomb.png: decoding the 12000 x 12000 x 1 image needs about "
                                             r"[0-9.]+ MiB, more than the memory budget of 256.0 MiB"):
        read_pixels(bomb)


def test_a_photograph_larger_than_its_camera_is_refused_before_decoding(tmp_path):
    """The capture's camera says 48 x 36: a 20000 x 20000 photograph is refused from its header
    (the child's peak memory stays far below the 1.6 GB that decoding it would take)."""
    cap = write_tiny_capture(tmp_path / "cap")
    (cap / "front.png").write_bytes(png_bomb(20000, 20000))
    from campaign import PEAK_CODE

    code = (PEAK_CODE + "from hairgraph import NodeError\n"
            "from hairgraph.nodes.capture import load_capture\n"
            f"try:\n    load_capture({str(cap)!r})\nexcept NodeError as e:\n    print(e)\n"
            "print(_peak() // 1024)\n")
    p = run_python(code)
    assert p.returncode == 0, p.stderr
    message, peak_kib = p.stdout.strip().splitlines()
    assert "camera is for a width of 48 px but the image front.png has 20000 px" in message
    assert int(peak_kib) < 600 * 1024


def test_a_fine_voxel_edge_is_refused_naming_edge(budget):
    from meshes import uv_sphere
    from hairgraph.nodes.voxels import hair_region

    head, shell = uv_sphere(80.0, rings=8, segments=16), uv_sphere(110.0, rings=8, segments=16)
    budget("1G")
    with pytest.raises(NodeError, match=r"a voxel grid of 44\d x 44\d x 44\d .* needs about [0-9.]+ GiB, more than "
                                        r"the memory budget of 1.0 GiB") as e:
        hair_region(head, shell, edge=0.5)
    assert e.value.input == "edge"
    assert hair_region(head, shell, edge=8.0).labels.size > 0  # a coarse grid is fine


def test_a_huge_follicle_count_or_tiny_spacing_is_refused(budget):
    from meshes import uv_sphere
    from hairgraph.nodes.follicles import hcp
    from hairgraph.nodes.types import SurfaceRegion

    head = uv_sphere(80.0, rings=8, segments=16)
    region = SurfaceRegion(head, np.ones(len(head.faces), bool))
    budget("1G")
    with pytest.raises(NodeError, match="hexagonal packing at a spacing of .* needs about") as e:
        hcp(region, count=1_000_000_000)
    assert e.value.input == "count"
    with pytest.raises(NodeError, match="hexagonal packing") as e:
        hcp(region, spacing=0.05)
    assert e.value.input == "spacing"


def test_the_cli_memory_limit_refuses_the_seed_graphs_fine_edge(tmp_path):
    cap = write_tiny_capture(tmp_path / "cap")
    p = run_cli("execute", SEED, "--input", f"capture={cap}", "--input", "edge=0.25", "--memory-limit", "1G",
                "--no-cache", "--out", str(tmp_path / "out"), "--until", "region", "--plain")
    assert p.returncode == 1, p.stderr
    assert "node 'region', input 'edge': a voxel grid of" in p.stderr and "memory budget of 1.0 GiB" in p.stderr
    assert "Traceback" not in p.stderr and "MemoryError" not in p.stderr


@pytest.mark.slow
def test_the_issue_png_bomb_under_a_capped_address_space(tmp_path):
    """The issue's 0.9 MB PNG of 30000 x 30000 under RLIMIT_AS = 2 GiB: refused, no MemoryError."""
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(png_bomb(30000, 30000))
    code = ("import resource\n"
            "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, resource.RLIM_INFINITY))\n"
            "from hairgraph import HairgraphError\n"
            "from hairgraph.nodes._imageio import read_pixels\n"
            f"try:\n    read_pixels({str(bomb)!r})\nexcept HairgraphError as e:\n    print('refused', e)\n")
    p = run_python(code, env={"HAIRGRAPH_MEMORY_LIMIT": ""})
    assert p.returncode == 0, p.stderr
    assert "refused" in p.stdout and "30000 x 30000" in p.stdout


def test_a_mesh_file_is_checked_against_the_budget_from_its_validated_counts(tmp_path, budget):
    from meshes import uv_sphere
    from hairgraph.nodes.mesh import load_mesh, write_mesh

    p = write_mesh(uv_sphere(50.0, rings=30, segments=60), tmp_path / "head.ply")
    budget("256K")
    with pytest.raises(NodeError, match=r"reading head.ply \(\d+ vertices, \d+ triangles\) needs about") as e:
        load_mesh(p)
    assert e.value.input == "path"
    budget(None)
    assert len(load_mesh(p).faces) > 0
