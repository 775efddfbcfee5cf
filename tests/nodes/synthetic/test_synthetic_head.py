"""synthetic.head: a closed, outward, head-sized mesh with scalp, landmarks and parting."""

import numpy as np
import pytest

from hairgraph.nodes.synthetic._field import GridField


@pytest.fixture
def model(synthetic_head):
    return synthetic_head


def test_mesh_is_closed_and_outward(model):
    faces = model.mesh.faces.astype(np.int64)
    # every directed edge appears exactly once and its reverse once: closed, consistently wound
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    keys = directed[:, 0] * len(model.mesh.vertices) + directed[:, 1]
    rev = directed[:, 1] * len(model.mesh.vertices) + directed[:, 0]
    assert len(np.unique(keys)) == len(keys)
    assert np.array_equal(np.sort(keys), np.sort(rev))
    v = model.mesh.vertices[faces]
    signed_volume = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0
    assert signed_volume > 2e6  # mm^3: a head and neck, not a sliver
    # vertex normals point away from the inside: along the distance field's gradient
    grid = GridField(model.sdf, model.sdf_origin, model.sdf_edge)
    _, grad = grid.normal(model.mesh.vertices)
    assert np.mean(np.einsum("ij,ij->i", grad, model.mesh.normals) > 0.5) > 0.98


def test_size_and_axes(model):
    lo, hi = model.mesh.bounds()
    width = hi[0] - lo[0]
    assert 140 < width < 190  # ears included
    lm = model.landmarks
    height = model.mesh.vertices[:, 1].max() - lm["chin"][1]
    assert 200 < height < 250  # chin to vertex
    depth = model.mesh.vertices[:, 2].max() - model.mesh.vertices[:, 2].min()
    assert 180 < depth < 240
    assert 8000 < len(model.mesh.faces) <= 12000
    # face toward +Z, subject's left at +X, Y up
    assert lm["nose_tip"][2] == pytest.approx(model.mesh.vertices[:, 2].max(), abs=3.0)
    assert lm["left_eye_outer"][0] > lm["left_eye_inner"][0] > 0 > lm["right_eye_inner"][0]
    assert lm["left_ear"][0] > 70 and lm["right_ear"][0] < -70
    assert lm["left_eye_outer"][1] > lm["nose_tip"][1] > lm["left_mouth_corner"][1] > lm["chin"][1]


def test_landmarks_lie_on_the_surface(model):
    grid = GridField(model.sdf, model.sdf_origin, model.sdf_edge)
    pts = np.array(list(model.landmarks.values()))
    assert np.abs(grid.sample(pts, gradient=False)).max() < 0.5
    from scipy.spatial import cKDTree

    assert cKDTree(model.mesh.vertices).query(pts)[0].max() < 4.0


def test_scalp_boundary_and_parting(model):
    b = model.scalp_boundary
    assert len(b) > 100
    steps = np.linalg.norm(np.diff(np.vstack([b, b[:1]]), axis=0), axis=1)
    assert steps.max() < 10.0  # a closed loop without jumps
    # the hairline is high at the forehead, low at the nape
    front = b[np.argmax(b[:, 2])]
    back = b[np.argmin(b[:, 2])]
    assert front[1] > 60 and back[1] < -20
    # the region holds the top of the head and not the face
    centroids = model.mesh.vertices[model.mesh.faces].mean(axis=1)
    assert model.scalp_faces[np.argmax(centroids[:, 1])]
    assert not model.scalp_faces[np.argmax(centroids[:, 2])]  # nose
    # the parting lies on the scalp, along the midline, front to back
    p = model.parting
    assert np.abs(p[:, 0]).max() < 1e-6
    assert p[0, 2] > 40 > -20 > p[-1, 2]
    grid = GridField(model.sdf, model.sdf_origin, model.sdf_edge)
    assert np.abs(grid.sample(p, gradient=False)).max() < 0.5


def test_side_parting_is_off_centre(model):
    from hairgraph.nodes.synthetic._head import parting_on_head

    side = parting_on_head(model, "side")
    assert side[:, 0].min() > 10.0
    grid = GridField(model.sdf, model.sdf_origin, model.sdf_edge)
    assert np.abs(grid.sample(side, gradient=False)).max() < 0.5
