"""scalp.region: the follicle region from a loop on (or a few mm off) the head."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.mesh import load_mesh, mesh_from_arrays
from hairgraph.nodes.scalp import closest_points, enclosed_faces, region
from hairgraph.nodes.types import Polyline3D

from meshes import icosphere


def areas(mesh):
    t = mesh.vertices[mesh.faces]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def latitude_loop(radius, lat_deg, offset, n=180, tilt_deg=0.0, seed=0):
    """A loop at a latitude, ``offset`` mm off the sphere, jittered by 1 mm."""
    rng = np.random.default_rng(seed)
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    lat = np.radians(lat_deg + tilt_deg * np.cos(phi))
    d = np.stack([np.cos(lat) * np.sin(phi), np.sin(lat), np.cos(lat) * np.cos(phi)], 1)
    return d * (radius + offset) + rng.uniform(-1, 1, (n, 3))


@pytest.fixture(scope="module")
def ball():
    return icosphere(100.0, 5)  # edges of about 4 mm


@pytest.mark.parametrize("offset", [4.0, -3.0, 0.0])
def test_latitude_loop_off_the_sphere_gives_the_cap(ball, offset):
    lat = 20.0
    scalp = region(ball, Polyline3D(latitude_loop(100.0, lat, offset), closed=True))
    assert scalp.mesh is ball and scalp.faces.dtype == bool and len(scalp.faces) == len(ball.faces)
    y = ball.vertices[ball.faces].mean(axis=1)[:, 1]
    y_cut = 100.0 * np.sin(np.radians(lat))
    # every face clear of the loop (jitter 1 mm, edges 4 mm) is on its side
    assert scalp.faces[y > y_cut + 6].all()
    assert not scalp.faces[y < y_cut - 6].any()
    cap = 2 * np.pi * 100.0 ** 2 * (1 - np.sin(np.radians(lat)))
    assert areas(ball)[scalp.faces].sum() == pytest.approx(cap, rel=0.03)


def test_tilted_loop_and_region_holds_the_top(ball):
    # hairline high at the front (+Z), low at the back
    loop = latitude_loop(100.0, 10.0, 3.0, tilt_deg=25.0)
    mask = enclosed_faces(ball, loop)
    c = ball.vertices[ball.faces].mean(axis=1)
    assert mask[np.argmax(c[:, 1])]
    front = (c[:, 2] > 90) & (np.abs(c[:, 0]) < 10)
    back = (c[:, 2] < -90) & (np.abs(c[:, 0]) < 10)
    # front: the hairline is at 35 deg latitude; back: at -15 deg
    assert not mask[front & (c[:, 1] < 100 * np.sin(np.radians(30)))].any()
    assert mask[back & (c[:, 1] > 100 * np.sin(np.radians(-10)))].all()


def test_loops_that_do_not_separate_are_errors(ball):
    # there and back along a meridian: cuts a slit, encloses nothing
    t = np.linspace(0.2, 0.8, 40)
    arc = np.stack([np.zeros_like(t), np.cos(t), np.sin(t)], 1) * 100
    with pytest.raises(NodeError, match="does not separate"):
        enclosed_faces(ball, np.concatenate([arc, arc[::-1]]))
    with pytest.raises(NodeError, match="from the head surface"):
        enclosed_faces(ball, latitude_loop(300.0, 20.0, 0.0))
    with pytest.raises(NodeError, match="at least 3 points"):
        enclosed_faces(ball, np.zeros((2, 3)))


def test_closest_points_on_a_sphere(ball):
    pts = np.random.default_rng(5).normal(size=(2000, 3))
    pts *= (60 + 80 * np.random.default_rng(6).random((2000, 1))) / np.linalg.norm(pts, axis=1, keepdims=True)
    cp, face, dist = closest_points(ball, pts)
    assert np.allclose(np.linalg.norm(cp, axis=1), 100, atol=0.4)  # on the icosphere
    assert np.allclose(dist, np.abs(np.linalg.norm(pts, axis=1) - 100), atol=0.4)
    # the returned point lies on the returned face (inside its plane)
    n = ball.face_normals()[face]
    assert np.allclose(np.sum((cp - ball.vertices[ball.faces[face, 0]]) * n, axis=1), 0, atol=1e-9)


def test_closest_points_on_threads_gives_the_serial_bits(ball):
    pts = np.random.default_rng(7).normal(scale=120.0, size=(5000, 3))
    serial = closest_points(ball, pts, chunk=700, workers=1)
    threaded = closest_points(ball, pts, chunk=700, workers=3)  # 8 chunks, the last one short
    for a, b in zip(serial, threaded):
        np.testing.assert_array_equal(a, b)
    assert np.allclose(serial[2], np.abs(np.linalg.norm(pts, axis=1) - 100), atol=0.4)


@pytest.fixture(scope="module")
def real_head(cgal_head_off):
    m = load_mesh(cgal_head_off)
    rot = np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float)  # face -X -> +Z, units to mm
    return mesh_from_arrays(12.0 * m.vertices @ rot.T, m.faces)


def test_real_head_region_from_a_hairline_loop(real_head):
    head = real_head
    v = head.vertices
    lo, hi = head.bounds()
    center = (lo + hi) / 2
    # a hairline: the plane through a point 55% up the head, tilted up toward the face
    normal = np.array([0.0, 1.0, -0.35])
    normal /= np.linalg.norm(normal)
    origin = np.array([center[0], lo[1] + 0.6 * (hi[1] - lo[1]), center[2]])
    side = (v - origin) @ normal
    # the mesh's crossing of that plane, point by point around the vertical axis
    f = head.faces
    e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    crossing = np.sign(side[e[:, 0]]) != np.sign(side[e[:, 1]])
    e = e[crossing]
    u = side[e[:, 0]] / (side[e[:, 0]] - side[e[:, 1]])
    pts = v[e[:, 0]] + u[:, None] * (v[e[:, 1]] - v[e[:, 0]])
    ang = np.arctan2(pts[:, 0] - center[0], pts[:, 2] - center[2])
    loop = pts[np.argsort(ang)]
    # 3 mm off the surface, outward from the axis
    radial = loop - [center[0], loop[:, 1].mean(), center[2]]
    radial[:, 1] = 0
    loop = loop + 3.0 * radial / np.linalg.norm(radial, axis=1, keepdims=True)
    scalp = region(head, Polyline3D(loop, closed=True))
    c = v[f].mean(axis=1)
    s = (c - origin) @ normal
    edge = np.median(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1))
    assert scalp.faces[s > 2 * edge].all()
    assert not scalp.faces[s < -2 * edge].any()
    a = areas(head)
    expected = a[s > 0].sum()
    assert a[scalp.faces].sum() == pytest.approx(expected, rel=0.08)
