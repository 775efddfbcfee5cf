"""flow.lift_to_shell: strokes drawn from a known flow on a spherical shell, seen by the
paper's five cameras, are lifted back to 3D (median angular error < 5 degrees)."""

import dataclasses

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.flow import lift_to_shell, propagate_inward, stroke_directions, surface_voxels
from hairgraph.nodes.types import VOXEL_SURFACE, Strokes2D


def _angles(a, b):
    return np.degrees(np.arccos(np.clip((a * b).sum(axis=-1), -1, 1)))


def _trace(spheres, seed_points, steps=12, h=0.8):
    """Flow lines on the shell sphere from each seed, root to tip (K, steps, 3)."""
    p = seed_points.copy()
    out = [p]
    for _ in range(steps - 1):
        p = p + h * spheres.flow(p)
        p = p / np.linalg.norm(p, axis=1, keepdims=True) * spheres.r_shell
        out.append(p)
    return np.stack(out, axis=1)


def _strokes(spheres, per_view=400, pixel_chains=False, seed=3):
    rng = np.random.default_rng(seed)
    pts, counts, view_index, weights = [], [], [], []
    for vi, (name, cam) in enumerate(spheres.cameras.items()):
        s = rng.standard_normal((per_view * 3, 3))
        s /= np.linalg.norm(s, axis=1, keepdims=True)
        facing = (s * (cam.center / np.linalg.norm(cam.center))).sum(axis=1) > 0.3
        s = s[facing][:per_view] * spheres.r_shell
        lines = _trace(spheres, s)
        for line in lines:
            uv = cam.project(line)
            if pixel_chains:  # what a thinned edge image gives: integer pixels, one per step
                dense = np.concatenate([np.linspace(a, b, 8, endpoint=False) for a, b in zip(uv[:-1], uv[1:])])
                uv = np.rint(dense)
                uv = uv[np.r_[True, np.any(np.diff(uv, axis=0) != 0, axis=1)]]
            pts.append(uv)
            counts.append(len(uv))
            view_index.append(vi)
            weights.append(1.0)
    return Strokes2D(views=tuple(spheres.cameras), points=np.concatenate(pts).astype(np.float32),
                     counts=np.array(counts, np.int32), view_index=np.array(view_index, np.int32),
                     weights=np.array(weights, np.float32), oriented=True)


@pytest.fixture(scope="module")
def lifted(spheres):
    return lift_to_shell(_strokes(spheres), spheres.capture, spheres.shell)


def test_samples_lie_on_the_shell(lifted, spheres):
    r = np.linalg.norm(lifted.positions, axis=1)
    assert np.abs(r - spheres.r_shell).max() < 0.1
    np.testing.assert_allclose(np.linalg.norm(lifted.directions, axis=1), 1.0, atol=1e-5)
    n = lifted.positions / r[:, None]
    off_plane = np.abs((lifted.directions * n).sum(axis=1))  # in the tangent plane (of the facets)
    assert np.median(off_plane) < 0.005 and off_plane.max() < 0.05


def test_lifted_directions_match_the_known_flow(lifted, spheres):
    err = _angles(lifted.directions, spheres.flow(lifted.positions.astype(np.float64)))
    assert len(err) > 5 * 300 * 8
    assert np.median(err) < 5.0


def test_pixel_chain_strokes_median_error(spheres):
    samples = lift_to_shell(_strokes(spheres, per_view=150, pixel_chains=True), spheres.capture, spheres.shell)
    err = _angles(samples.directions, spheres.flow(samples.positions.astype(np.float64)))
    assert np.median(err) < 5.0


def test_weights_are_the_viewing_angle(lifted, spheres):
    assert lifted.weights.min() >= 0.15 and lifted.weights.max() <= 1.0
    # a sample's weight is |cos| between its view ray and the normal: the largest facing a camera
    front = spheres.cameras["front"].center
    p = lifted.positions.astype(np.float64)
    ray = p - front
    cos = np.abs((ray / np.linalg.norm(ray, axis=1, keepdims=True) * p / np.linalg.norm(p, axis=1, keepdims=True)).sum(axis=1))
    front_view = np.isclose(lifted.weights, cos, atol=0.01)  # true for the front view's samples
    assert front_view[: len(p) // 6].mean() > 0.97  # views are concatenated in order, front first
    assert 0.15 < front_view.mean() < 0.5


def test_views_combined_then_eq6_on_the_surface(lifted, spheres):
    """The chain lift -> eq 6 -> inward reproduces the flow on the surface voxels."""
    grid = spheres.grid
    field = surface_voxels(lifted, grid, radius=10.0)
    idx = np.argwhere((grid.labels & VOXEL_SURFACE) != 0)
    c = grid.centers(idx)
    err = _angles(field.vectors[tuple(idx.T)], spheres.flow(c))
    assert np.median(err) < 5.0
    full = propagate_inward(field)
    assert full.defined[(grid.labels & 1) != 0].all()


def test_stroke_directions_one_per_segment():
    s = Strokes2D(("a",), np.array([[0, 0], [1, 0], [2, 0], [3, 1], [10, 10], [10, 12]], np.float32),
                  np.array([4, 2], np.int32), np.zeros(2, np.int32), np.ones(2, np.float32), oriented=True)
    mid, d, stroke = stroke_directions(s, window=1)
    assert stroke.tolist() == [0, 0, 0, 1]
    np.testing.assert_allclose(mid[-1], [10, 11])
    np.testing.assert_allclose(d[0], [2, 0])  # points 0..2
    np.testing.assert_allclose(d[1], [3, 1])  # points 0..3
    np.testing.assert_allclose(d[3], [0, 2])


def test_unoriented_strokes_are_refused(spheres):
    s = dataclasses.replace(_strokes(spheres, per_view=5), oriented=False)
    with pytest.raises(NodeError):
        lift_to_shell(s, spheres.capture, spheres.shell)


def test_strokes_off_the_shell_are_refused(spheres):
    s = _strokes(spheres, per_view=5)
    s = dataclasses.replace(s, points=np.full_like(s.points, 2.0))  # top-left corner: background
    with pytest.raises(NodeError):
        lift_to_shell(s, spheres.capture, spheres.shell)


def _ray_sphere(origin, ray, radius):
    """First hit of rays with the sphere of ``radius`` at the origin (N, 3)."""
    b = (origin * ray).sum(axis=1)
    c = (origin * origin).sum(axis=1) - radius ** 2
    return origin + (-b - np.sqrt(b * b - c))[:, None] * ray


@pytest.mark.parametrize("view", ["front", "left"])
def test_depth_puts_the_sample_above_the_hair_the_ray_sees(spheres, view):
    """Hair 4 mm below the shell: with depth=4 the lifted point is the shell point straight
    above where the ray meets the hair; with depth=0 it is displaced sideways (oblique views)."""
    from hairgraph.nodes.flow import lift_view, surface_normals
    from hairgraph.nodes.render import rasterize_mesh

    cam = spheres.cameras[view]
    raster = rasterize_mesh(spheres.shell, cam)
    normal = surface_normals(spheres.shell, raster.face, raster.position)
    rng = np.random.default_rng(5)
    uv = rng.uniform(140, 340, (400, 2))
    dirs = np.tile([[0.0, 1.0]], (len(uv), 1))
    depth = 4.0
    errors = {}
    for d in (0.0, depth):
        p, v, cos, kept = lift_view(cam, raster.position, normal, uv, dirs, depth=d)
        origin, ray = cam.rays(uv[kept])
        hair = _ray_sphere(origin, ray, spheres.r_shell - depth)
        above = hair / np.linalg.norm(hair, axis=1, keepdims=True) * spheres.r_shell
        errors[d] = np.linalg.norm(p - above, axis=1)
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-6)
    oblique = np.percentile(errors[0.0], 90)
    assert oblique > 1.5  # without depth: several mm off where the view is oblique
    assert np.percentile(errors[depth], 90) < 0.25 * oblique
    assert np.median(errors[depth]) < 0.3


def test_depth_zero_is_the_paper(spheres):
    strokes = _strokes(spheres, per_view=50)
    a = lift_to_shell(strokes, spheres.capture, spheres.shell)
    b = lift_to_shell(strokes, spheres.capture, spheres.shell, depth=0.0)
    np.testing.assert_array_equal(a.positions, b.positions)
    c = lift_to_shell(strokes, spheres.capture, spheres.shell, depth=3.0)
    assert len(c.directions) == len(a.directions)
    assert _angles(a.directions, c.directions).max() < 2.0  # the same tangent-plane directions
    off = np.abs(np.linalg.norm(c.positions, axis=1) - spheres.r_shell)
    # the local tangent plane stands in for the shell: near it, if not on a curved one
    assert np.median(off) < 0.25 and np.percentile(off, 90) < 1.5
