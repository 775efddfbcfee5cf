"""capture.complete (issue 16): the parts a capture lacks, from nodes that find them; the
capture's own parts win."""

import dataclasses
import importlib.util
import pathlib

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.capture import complete
from hairgraph.nodes.capture._complete import region_boundary
from hairgraph.nodes.follicles import parting as lift_parting
from hairgraph.nodes.scalp import region as scalp_region
from hairgraph.nodes.types import Polyline3D

_spec = importlib.util.spec_from_file_location("capture_io_data", pathlib.Path(__file__).with_name("test_capture_io.py"))
_data = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_data)


@pytest.fixture(scope="module")
def full():
    return _data.make_capture()


def bare(capture):
    return dataclasses.replace(capture, head=None, shell=None, traces=None, scalp_boundary=np.zeros((0, 3)),
                               parting_view="", parting_stroke=np.zeros((0, 2)))


def over_the_top(head_centre=(0.0, 1600.0, 0.0), radius=80.5, half_angle=0.6, n=40):
    a = np.linspace(-half_angle, half_angle, n)
    c = np.asarray(head_centre)
    return Polyline3D(c + np.c_[np.zeros(n), radius * np.cos(a), radius * np.sin(a)], closed=False)


def _distance_to_polyline(p, line):
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("pk,sk->ps", p, ab) - np.einsum("sk,sk->s", a, ab), 0, None) / np.einsum("sk,sk->s", ab, ab)
    t = np.clip(t, 0, 1)
    q = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None] - q, axis=2).min(axis=1)


def test_a_bare_capture_completed_from_found_parts(full):
    from hairgraph.nodes.scalp import closest_points

    region = scalp_region(full.head, Polyline3D(full.scalp_boundary, closed=True))
    line = Polyline3D(closest_points(full.head, over_the_top().points)[0], closed=False)  # on the mesh
    out = complete(bare(full), head=full.head, shell=full.shell, scalp=region, parting=line)
    cap = out.capture
    assert out.head is full.head and cap.head is full.head and cap.shell is full.shell
    # the region's outer boundary as the capture's loop gives the region back
    again = scalp_region(out.head, out.scalp_boundary)
    np.testing.assert_array_equal(again.faces, region.faces)
    # the parting as a stroke in the view looking down on it, lifted back onto the head
    assert cap.parting_view == "top" and len(cap.parting_stroke) == len(line.points)
    lifted = lift_parting(cap, full.head).points
    d = _distance_to_polyline(lifted, line.points)
    assert len(lifted) > 10 and d.mean() < 0.5, d.mean()


def test_the_captures_own_parts_win(full):
    other = _data.sphere(70.0, center=(0.0, 1600.0, 0.0))
    region = scalp_region(other, Polyline3D(full.scalp_boundary, closed=True))
    out = complete(full, head=other, shell=other, scalp=region, parting=over_the_top(radius=70.5))
    assert out.capture is full and out.head is full.head
    np.testing.assert_array_equal(out.scalp_boundary.points, full.scalp_boundary)


def test_a_missing_part_without_an_input_names_the_input(full):
    region = scalp_region(full.head, Polyline3D(full.scalp_boundary, closed=True))
    for kwargs, missing in (({"shell": full.shell, "scalp": region, "parting": over_the_top()}, "head"),
                            ({"head": full.head, "scalp": region, "parting": over_the_top()}, "shell"),
                            ({"head": full.head, "shell": full.shell, "parting": over_the_top()}, "scalp"),
                            ({"head": full.head, "shell": full.shell, "scalp": region}, "parting")):
        with pytest.raises(NodeError) as e:
            complete(bare(full), **kwargs)
        assert e.value.input == missing
    # a parting no view sees, and a region without a boundary
    behind = Polyline3D(np.array([[0.0, 1600.0, 5000.0], [0.0, 1610.0, 5000.0]]), closed=False)
    with pytest.raises(NodeError) as e:
        complete(bare(full), head=full.head, shell=full.shell, scalp=region, parting=behind)
    assert e.value.input == "parting" and "no view" in str(e.value)
    whole = dataclasses.replace(region, faces=np.ones(len(full.head.faces), bool))
    with pytest.raises(NodeError) as e:
        complete(bare(full), head=full.head, shell=full.shell, scalp=whole, parting=over_the_top())
    assert e.value.input == "scalp"


def test_region_boundary_is_the_outer_loop(full):
    """A region with a hole (a bald crown): the outer loop, not the hole's."""
    head = full.head
    region = scalp_region(head, Polyline3D(full.scalp_boundary, closed=True))
    centroid = head.vertices[head.faces].mean(axis=1)
    top = centroid[:, 1] > centroid[:, 1].max() - 3.0
    holed = dataclasses.replace(region, faces=region.faces & ~top)
    loop = region_boundary(holed)
    ring = np.linalg.norm(loop[:, [0, 2]], axis=1)
    assert ring.min() > 0.8 * np.linalg.norm(full.scalp_boundary[:, [0, 2]], axis=1).min()


def test_views_only_keeps_the_views_bit_for_bit(full):
    from hairgraph.nodes.capture import photographs_only

    bare_cap = photographs_only(full)
    assert bare_cap.head is None and bare_cap.shell is None and bare_cap.traces is None
    assert bare_cap.scalp_boundary.shape == (0, 3) and bare_cap.parting_view == ""
    assert bare_cap.views is full.views and bare_cap.landmarks == full.landmarks
    assert photographs_only(full, landmarks=False).landmarks == {}
