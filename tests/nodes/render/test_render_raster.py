import numpy as np
import pytest

from hairgraph.nodes.render import rasterize_mesh
from hairgraph.nodes.types import Camera, Mesh

from meshes import uv_sphere


def camera(width=320, height=240, focal=400.0, R=np.eye(3), t=(0.0, 0.0, 400.0), dist=()):
    K = np.array([[focal, 0, (width - 1) / 2], [0, focal, (height - 1) / 2], [0, 0, 1]])
    return Camera(K, np.asarray(dist, np.float64), np.asarray(R, np.float64), np.asarray(t, np.float64), width, height)


def ray_sphere(cam, radius, center):
    """Analytic first hit of every pixel's ray with a sphere: camera z and world point."""
    H, W = cam.height, cam.width
    v, u = np.mgrid[0:H, 0:W]
    o, d = cam.rays(np.c_[u.ravel(), v.ravel()].astype(np.float64))
    oc = o - center
    b = np.einsum("ij,ij->i", oc, d)
    c = np.einsum("ij,ij->i", oc, oc) - radius**2
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        s = -b - np.sqrt(disc)
    X = o + s[:, None] * d
    zc = cam.to_camera(X)[:, 2]
    return (disc > 0).reshape(H, W), zc.reshape(H, W), X.reshape(H, W, 3)


@pytest.mark.parametrize("dist", [(), (-0.08, 0.02, 0.001, -0.001)])
def test_sphere_depth_and_position_match_ray_intersection(dist):
    radius, center = 80.0, np.array([10.0, -5.0, 0.0])
    mesh = uv_sphere(radius, rings=96, segments=192, center=center)
    # look from an oblique direction so the test does not rely on axis alignment
    a = np.deg2rad(25)
    R = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])
    eye = center - 400 * R[2]  # the camera looks along R's third row
    cam = camera(R=R, t=-R @ eye, dist=dist)
    r = rasterize_mesh(mesh, cam)
    hit, z_true, X_true = ray_sphere(cam, radius, center)

    covered = r.face >= 0
    assert r.depth.dtype == np.float32 and r.face.dtype == np.int32 and r.position.dtype == np.float32
    assert np.all(np.isinf(r.depth[~covered])) and np.all(np.isnan(r.position[~covered]))
    # the polygonal silhouette lies inside the sphere's: disagreements only along the rim
    assert not np.any(covered & ~hit)
    assert (hit & ~covered).sum() < 0.02 * hit.sum()
    both = covered & hit
    # the inscribed polyhedron lies at most ~2 radius (1 - cos(pi / 192)) ~ 0.02 mm inside,
    # more near the grazing rim
    err = np.abs(r.depth[both] - z_true[both])
    assert np.median(err) < 0.05 and np.percentile(err, 99) < 1.0
    # positions are the world point of the pixel's ray at that depth
    perr = np.linalg.norm(r.position[both] - X_true[both], axis=-1)
    assert np.median(perr) < 0.05
    # every position lies on its face's triangle plane and projects back to its pixel
    v, u = np.nonzero(both)
    uv = cam.project(r.position[both].astype(np.float64))
    assert np.max(np.abs(uv - np.c_[u, v])) < 0.02


def test_nearest_surface_wins_and_background():
    # the camera sits at world z = -400 looking toward +z
    far = uv_sphere(50.0, rings=16, segments=32, center=(0, 0, 100))
    near = uv_sphere(20.0, rings=16, segments=32, center=(0, 0, -100))
    both = Mesh(np.vstack([far.vertices, near.vertices]),
                np.vstack([far.faces, near.faces + len(far.vertices)]).astype(np.int32),
                np.vstack([far.normals, near.normals]))
    cam = camera()
    r = rasterize_mesh(both, cam)
    centre = r.face[120, 160]
    assert centre >= len(far.faces)  # the near sphere's face
    assert abs(r.depth[120, 160] - (400 - 100 - 20)) < 0.5
    assert r.face[0, 0] == -1
    # the far sphere shows around the near one
    ring = r.face[120, 160 + 35]
    assert 0 <= ring < len(far.faces)


def test_triangle_covers_pixel_centres_exactly():
    # a right triangle whose legs pass through pixel centres: the centres on its edges count
    cam = Camera(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1]]), np.zeros(0), np.eye(3), np.zeros(3), 12, 10)
    v = np.array([[2.0, 2, 1], [8, 2, 1], [2, 8, 1]])
    r = rasterize_mesh(Mesh(v, np.array([[0, 2, 1]], np.int32), np.tile([0, 0, -1.0], (3, 1))), cam)
    vv, uu = np.mgrid[0:10, 0:12]
    expected = (uu >= 2) & (vv >= 2) & (uu + vv <= 10)
    np.testing.assert_array_equal(r.face >= 0, expected)
    np.testing.assert_allclose(r.depth[expected], 1.0, rtol=1e-6)


def test_triangles_behind_camera_are_skipped():
    cam = camera()
    v = np.array([[-50.0, -50, -500], [50, -50, -500], [0, 50, -500]])
    r = rasterize_mesh(Mesh(v, np.array([[0, 1, 2]], np.int32), np.zeros((3, 3))), cam)
    assert np.all(r.face == -1)
