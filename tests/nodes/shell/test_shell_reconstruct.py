"""shell.from_traces / reconstruct_shell: rebuild a known cap from traces 1 cm apart."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.mesh import mesh_from_arrays
from hairgraph.nodes.shell import from_traces, reconstruct_shell
from hairgraph.nodes.shell._reference import ellipsoid_cap, surface_distances
from hairgraph.nodes.types import Capture

from meshes import icosphere


@pytest.fixture(scope="module")
def cap():
    return ellipsoid_cap(spacing=10.0, step=1.0, resolution=1.0)


@pytest.fixture(scope="module")
def noisy_cap():
    return ellipsoid_cap(spacing=10.0, step=1.0, noise=0.5, seed=1, resolution=1.0)


def errors(shell, truth):
    a, b = surface_distances(shell, truth, count=8000)
    return a.mean(), np.percentile(a, 95), b.mean(), np.percentile(b, 95)


def assert_outward(shell):
    # the cap's centre is (0, 10, 5); every face normal points away from it
    tri = shell.vertices[shell.faces]
    n = shell.face_normals()
    radial = tri.mean(axis=1) - np.array([0.0, 10.0, 5.0])
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.mean(np.sum(n * radial, axis=1) > 0.5) > 0.995
    assert np.all(np.sum(n * radial, axis=1) > -0.5)


@pytest.fixture(scope="module")
def sectioned_cap():
    return ellipsoid_cap(spacing=10.0, step=1.0, layout="sections", resolution=1.0)


@pytest.mark.parametrize("layout", ["meridians", "sections"])
@pytest.mark.parametrize("method", ["poisson", "sections"])
def test_rebuilds_the_cap_within_targets(cap, sectioned_cap, layout, method):
    truth, traces = cap if layout == "meridians" else sectioned_cap
    shell = reconstruct_shell(traces, method=method, depth=6)
    mean_rt, p95_rt, mean_tr, p95_tr = errors(shell, truth)
    # targets: mean < 1 mm, 95th percentile < 3 mm, both ways (both methods do far better)
    assert mean_rt < 0.2 and mean_tr < 0.2
    assert p95_rt < 0.5 and p95_tr < 0.5
    assert_outward(shell)


def test_poisson_is_the_better_default_on_noisy_traces(noisy_cap):
    truth, traces = noisy_cap
    poisson = errors(reconstruct_shell(traces, method="poisson", depth=6), truth)
    sections = errors(reconstruct_shell(traces, method="sections"), truth)
    assert poisson[0] < 1.0 and poisson[1] < 3.0 and poisson[2] < 1.0 and poisson[3] < 3.0
    # splines through noisy section points wiggle; Poisson smooths
    assert poisson[0] < sections[0] and poisson[2] < sections[2]


def capture_with(head, shell=None, traces=None):
    return Capture(views=(), head=head, shell=shell, traces=traces, scalp_boundary=np.zeros((0, 3)),
                   parting_view="top", parting_stroke=np.zeros((0, 2)))


def small_head():
    return icosphere(70.0, 3, (0.0, 0.0, 5.0))


def test_node_rebuilds_from_the_capture_traces(cap):
    truth, traces = cap
    shell = from_traces(capture_with(small_head(), traces=tuple(traces)), method="sections")
    mean_rt, p95_rt, mean_tr, p95_tr = errors(shell, truth)
    assert max(mean_rt, mean_tr) < 1.0 and max(p95_rt, p95_tr) < 3.0
    assert_outward(shell)


def test_node_returns_the_capture_shell_when_there_is_one(cap):
    truth, _ = cap
    # the crown of the cap as separate, inward-wound triangles: cleaning welds them back
    # and turns them outward
    soup = truth.vertices[truth.faces[:5000, ::-1]].reshape(-1, 3)
    given = mesh_from_arrays(soup, np.arange(len(soup)).reshape(-1, 3))
    shell = from_traces(capture_with(small_head(), shell=given))
    assert len(shell.faces) == 5000
    assert len(shell.vertices) == len(np.unique(truth.faces[:5000]))
    assert_outward(shell)


def test_bad_traces_are_clear_errors():
    head = small_head()
    with pytest.raises(NodeError, match="neither"):
        from_traces(capture_with(head, traces=()))
    with pytest.raises(NodeError, match="at least 3 traces"):
        reconstruct_shell([np.zeros((5, 3)), np.ones((4, 3))])
    with pytest.raises(NodeError, match=r"trace 1 must be"):
        reconstruct_shell([np.zeros((5, 3)), np.zeros((5, 2)), np.zeros((5, 3))])
    with pytest.raises(NodeError, match="method"):
        reconstruct_shell([np.random.default_rng(0).normal(size=(5, 3)) for _ in range(3)], method="alpha")


@pytest.mark.parametrize("method", ["poisson", "sections"])
def test_reconstruction_is_deterministic(method):
    _, traces = ellipsoid_cap(spacing=20.0, step=2.0, noise=0.3, seed=2, resolution=3.0)
    a = reconstruct_shell(traces, method=method, depth=6)
    b = reconstruct_shell([t.copy() for t in traces], method=method, depth=6)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
