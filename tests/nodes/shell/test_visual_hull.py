"""shell.visual_hull: carving equal in NumPy and OpenCL, a watertight outward mesh, a bounded
error against a synthetic capture's true shell, clear errors for bad views."""

import dataclasses
import json
import logging

import numpy as np
import pytest

from hairgraph import NodeError, execute
from hairgraph.nodes import _opencl
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.capture import write_capture
from hairgraph.nodes.mesh import clean_mesh
from hairgraph.nodes.shell import visual_hull, visual_hull_mesh
from hairgraph.nodes.shell._visual_hull import (carve_numpy, carve_opencl, classify_blocks, hull_bounds, hull_grid,
                                                is_watertight, mesh_silhouette)
from hairgraph.nodes.types import Capture, Image, View

from meshes import uv_sphere

W, H = 160, 120
RADIUS = 80.0
CENTER = np.array([0.0, 1600.0, 0.0])
# (direction to the camera, image up): the paper's five views
FIVE = {"front": ((0, 0, 1), (0, 1, 0)), "left": ((1, 0, 0), (0, 1, 0)), "right": ((-1, 0, 0), (0, 1, 0)),
        "back": ((0, 0, -1), (0, 1, 0)), "top": ((0, 1, 0), (0, 0, 1))}


def five_cameras(*, distortion=True):
    cams = {}
    for name, (d, up) in FIVE.items():
        dist = [-0.08, 0.02, 0.001, -0.0005, 0.003] if (distortion and name == "front") else []
        cams[name] = look_at(CENTER + 2500.0 * np.array(d, float), CENTER, up, focal_px=1500.0, width=W, height=H,
                             dist=dist)
    return cams


def views_capture(cams, masks, *, head=None, head_masks=None) -> Capture:
    views = tuple(View(n, Image(np.zeros((H, W, 3), np.float32)), c, m,
                       head_mask=None if head_masks is None else head_masks[i])
                  for i, ((n, c), m) in enumerate(zip(cams.items(), masks)))
    return Capture(views, head, None, None, np.zeros((0, 3)), "", np.zeros((0, 2)))


@pytest.fixture(scope="module")
def sphere():
    return clean_mesh(uv_sphere(RADIUS, rings=32, segments=64, center=tuple(CENTER)))


@pytest.fixture(scope="module")
def sphere_views(sphere):
    cams = five_cameras()
    return cams, [mesh_silhouette(sphere, c) for c in cams.values()]


# --------------------------------------------------------------------------- carving


def hard_case(sphere_views):
    """Masks full of decision boundaries (the sphere's silhouettes with random holes) and
    a grid reaching outside the frames and behind a close, distorted, wide-angle camera."""
    cams, sil = sphere_views
    rng = np.random.default_rng(5)
    masks = [s & (rng.random(s.shape) > 0.1) for s in sil]
    # a wide-angle camera 130 mm in front of the centre, inside the grid, looking at the sphere
    close = look_at(CENTER + [0.0, 0.0, 130.0], CENTER, (0, 1, 0), focal_px=60.0, width=W, height=H,
                    dist=[0.1, -0.02, 0.0, 0.0])
    cams = {**cams, "close": close}
    masks.append(rng.random((H, W)) > 0.05)
    origin, shape = CENTER - 150.0, (61, 57, 63)  # 5 mm voxels, well past every frame
    return masks, cams, close, origin, shape


def test_block_test_keeps_the_voxels_of_the_voxel_test(sphere_views):
    masks, cams, close, origin, shape = hard_case(sphere_views)
    flat = carve_numpy(masks, list(cams.values()), origin, 5.0, shape, block=0, chunk_voxels=10000)
    for block in (2, 4, 5):
        np.testing.assert_array_equal(carve_numpy(masks, list(cams.values()), origin, 5.0, shape, block=block), flat)
    # without the holes most blocks are settled whole
    cams5, sil = sphere_views
    origin5, shape5 = hull_grid(*hull_bounds(list(cams5.values()), sil), 2.0)
    full, empty = classify_blocks(sil, list(cams5.values()), origin5, 2.0, shape5)
    assert full.sum() > 0.25 * full.size and empty.sum() > 0.25 * full.size
    np.testing.assert_array_equal(carve_numpy(sil, list(cams5.values()), origin5, 2.0, shape5),
                                  carve_numpy(sil, list(cams5.values()), origin5, 2.0, shape5, block=0))


@pytest.mark.skipif(not _opencl.available(), reason="no OpenCL device")
def test_numpy_and_opencl_keep_the_same_voxels(sphere_views):
    """Bit-equal occupancy, every voxel tested or the block test first, in both backends."""
    masks, cams, close, origin, shape = hard_case(sphere_views)
    a = carve_numpy(masks, list(cams.values()), origin, 5.0, shape, block=0, chunk_voxels=10000)
    b = carve_opencl(masks, list(cams.values()), origin, 5.0, shape, block=0)
    assert a.dtype == b.dtype == bool and a.shape == b.shape == shape
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(carve_opencl(masks, list(cams.values()), origin, 5.0, shape), a)
    np.testing.assert_array_equal(carve_numpy(masks, list(cams.values()), origin, 5.0, shape), a)
    assert 100 < a.sum() < a.size // 4
    # the grid does hold voxels behind the close camera and outside the frames: carved
    centres = origin + np.indices(shape).reshape(3, -1).T * 5.0
    behind = close.to_camera(centres)[:, 2] <= 0
    assert behind.any() and not a.reshape(-1)[behind].any()


def test_carving_keeps_what_every_silhouette_covers(sphere, sphere_views):
    cams, sil = sphere_views
    lo, hi = hull_bounds(list(cams.values()), sil, names=list(cams))
    # the bounds hug the sphere: its silhouettes' rectangles grown by 2 px (1.7 mm each here)
    np.testing.assert_allclose(lo, CENTER - RADIUS, atol=6.0)
    np.testing.assert_allclose(hi, CENTER + RADIUS, atol=6.0)
    origin, shape = hull_grid(lo, hi, 2.0)
    occ = carve_numpy(sil, list(cams.values()), origin, 2.0, shape)
    centres = origin + np.indices(shape).reshape(3, -1).T * 2.0
    r = np.linalg.norm(centres - CENTER, axis=1)
    kept = occ.reshape(-1)
    assert kept[r < RADIUS - 2.0].all()  # inside the sphere: in every silhouette
    # past the corner of the three cylinders (cones from 2500 mm: 3% wider at the far side): carved
    assert not kept[r > 1.03 * np.sqrt(1.5) * RADIUS + 2.0].any()


# --------------------------------------------------------------------------- mesh


def test_sphere_hull_is_watertight_outward_and_between_sphere_and_tricylinder(sphere_views):
    cams, sil = sphere_views
    mesh = visual_hull(views_capture(cams, sil), voxel_size=2.0)
    assert is_watertight(mesh.faces)
    tri = mesh.vertices[mesh.faces] - CENTER
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    assert volume > 0  # wound outward
    # five views 90 degrees apart see a sphere as three orthogonal cylinders (Steinmetz
    # solid, 8 (2 - sqrt 2) r^3 = 4.69 r^3, vs 4.19 r^3 for the sphere), from 2500 mm
    assert 4.0 * RADIUS ** 3 < volume < 4.9 * RADIUS ** 3
    r = np.linalg.norm(mesh.vertices - CENTER, axis=1)
    assert r.min() > RADIUS - 2.0 and r.max() < 1.03 * np.sqrt(1.5) * RADIUS + 2.0
    n = mesh.normals[np.argmax(mesh.vertices[:, 1])]
    assert n[1] > 0.9  # outward normals: up at the top


def test_grow_dilates_the_silhouettes_by_millimetres_at_the_subject(sphere_views):
    cams, sil = sphere_views
    mesh = visual_hull(views_capture(cams, sil), voxel_size=2.0, grow=5.0)
    r = np.linalg.norm(mesh.vertices - CENTER, axis=1)
    # a sphere 5 mm larger (to a pixel, 1.7 mm here, and the voxel)
    assert r.min() > RADIUS + 5.0 - 3.0 and r.max() < 1.03 * np.sqrt(1.5) * (RADIUS + 5.0) + 3.0


def test_is_watertight_catches_holes_and_flips():
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    assert is_watertight(f)
    assert not is_watertight(f[:3])
    assert not is_watertight(np.vstack([f[:3], f[3:, ::-1]]))


# --------------------------------------------------------------------------- synthetic truth


@pytest.fixture(scope="module")
def synthetic_scene():
    """A coarse synthetic head, a small groom, its true shell and five cameras (by
    ``five_cameras``' framing at 320 x 240)."""
    from hairgraph.nodes.synthetic import groom, head
    from hairgraph.nodes.synthetic._capture import five_cameras as synthetic_cameras
    from hairgraph.nodes.synthetic._shell import hair_shell

    h = head(resolution=5.0, triangles=3000).head
    g = groom(h, count=600, points=30, length=150.0, waviness=3.0, seed=3)
    truth = hair_shell(g.strands, h.mesh, edge=3.0, triangles=8000)
    chin = min(v[1] for v in h.landmarks.values())
    frame = np.vstack([np.asarray(g.strands.points, np.float64), h.mesh.vertices[h.mesh.vertices[:, 1] > chin - 10]])
    cams = synthetic_cameras(frame, width=320, height=240)
    return h, truth, chin, cams


def _errors(hull, truth, chin, voxel):
    from hairgraph.nodes.scalp import closest_points
    from hairgraph.nodes.shell._reference import sample_surface
    from hairgraph.nodes.voxels import inside_mesh

    a = sample_surface(hull, 20000, seed=0)
    a = a[a[:, 1] > chin]
    b = sample_surface(truth, 20000, seed=1)
    b = b[b[:, 1] > chin]
    to_truth, to_hull = closest_points(truth, a)[2], closest_points(hull, b)[2]
    outside = float((~inside_mesh(hull, b) & (to_hull > voxel)).mean())
    return to_truth.mean(), np.percentile(to_truth, 95), to_hull.mean(), np.percentile(to_hull, 95), outside


#: measured on this scene at 5 views, 2 mm voxels (benchmarks/bench_visual_hull.py: 1 mm,
#: 2592 x 1944, 8 and 12 views): hull -> truth 8.0 / 27.4 mm (mean / p95), truth -> hull
#: 7.1 / 22.3, no truth point outside the hull; with the left camera 5 mm off, 2.7% of the
#: truth is outside by more than a voxel, 10 mm off about 9% (the means hardly move: the
#: overestimate between views dominates them, so containment is the sharp test)
BOUND_MEAN, BOUND_P95, BOUND_OUTSIDE = 10.0, 32.0, 0.005


def test_error_against_the_true_shell_is_bounded_and_a_wrong_camera_breaks_it(synthetic_scene):
    """Masks = the true shell's silhouettes: the hull must contain the truth (a visual
    hull only ever overestimates) and overestimate by no more than five views allow; a
    camera 10 mm off cuts into the truth."""
    h, truth, chin, cams = synthetic_scene
    # the head: united with the masks by use_head (the masks themselves are the shell's)
    masks = [mesh_silhouette(truth, c) for c in cams.values()]
    cap = views_capture(cams, masks, head=h.mesh)
    hull = visual_hull(cap, voxel_size=2.0)
    assert is_watertight(hull.faces)
    m1, p1, m2, p2, outside = _errors(hull, truth, chin, 2.0)
    assert m1 < BOUND_MEAN and m2 < BOUND_MEAN and p1 < BOUND_P95 and p2 < BOUND_P95
    assert outside < BOUND_OUTSIDE
    left = cams["left"]
    wrong = {**cams, "left": dataclasses.replace(left, t=left.t + [10.0, 0.0, 0.0])}
    hull_wrong = visual_hull(views_capture(wrong, masks, head=h.mesh), voxel_size=2.0)
    assert _errors(hull_wrong, truth, chin, 2.0)[4] > 8 * BOUND_OUTSIDE


def test_head_masks_are_united_with_hair_masks(synthetic_scene):
    """A hair mask alone carves the face (and the hair behind it) away; the head mask, or
    the head mesh's projection, puts it back; both give the same hull."""
    h, truth, chin, cams = synthetic_scene
    hair = [mesh_silhouette(truth, c) & ~mesh_silhouette(h.mesh, c) for c in cams.values()]
    heads = [mesh_silhouette(h.mesh, c) for c in cams.values()]
    with_masks, grid_masks = visual_hull_mesh(views_capture(cams, hair, head_masks=heads), voxel_size=3.0)
    with_mesh, grid_mesh = visual_hull_mesh(views_capture(cams, hair, head=h.mesh), voxel_size=3.0)
    np.testing.assert_array_equal(grid_masks.occupancy, grid_mesh.occupancy)
    log = logging.getLogger("test.visual_hull")
    hair_only, grid_hair = visual_hull_mesh(views_capture(cams, hair), voxel_size=3.0, log=log)
    assert grid_hair.occupancy.sum() < 0.8 * grid_mesh.occupancy.sum()


# --------------------------------------------------------------------------- bad views


def test_bad_views_are_named(sphere_views, caplog):
    cams, sil = sphere_views
    with pytest.raises(NodeError, match="at least 2 views"):
        visual_hull(views_capture(dict(list(cams.items())[:1]), sil[:1]), voxel_size=4.0)
    masks = list(sil)
    masks[2] = None
    with pytest.raises(NodeError, match="input 'capture': view 'right' has no mask"):
        visual_hull(views_capture(cams, masks), voxel_size=4.0)
    masks[2] = np.zeros_like(sil[2])
    with pytest.raises(NodeError, match="view 'right': its silhouette .* is empty"):
        visual_hull(views_capture(cams, masks), voxel_size=4.0)
    # a camera turned away: it sees its silhouette somewhere the others do not
    away = {**cams, "back": look_at(CENTER + [0, 0, -2500.0], CENTER + [0, 0, -5000.0], (0, 1, 0), focal_px=1500.0,
                                    width=W, height=H)}
    with pytest.raises(NodeError, match="view 'back' does not see what the others see"):
        visual_hull(views_capture(away, sil), voxel_size=4.0)
    # a mask that disagrees with the others: two blobs at the corners of the sphere's
    # bounding square (the bounds still meet, the silhouettes do not): named
    masks = list(sil)
    rows, cols = np.flatnonzero(sil[3].any(axis=1)), np.flatnonzero(sil[3].any(axis=0))
    masks[3] = np.zeros_like(sil[3])
    masks[3][rows[0]:rows[0] + 3, cols[0]:cols[0] + 3] = True
    masks[3][rows[-1] - 2:rows[-1] + 1, cols[-1] - 2:cols[-1] + 1] = True
    with pytest.raises(NodeError, match="the visual hull is empty.*without view 'back' the others keep"):
        visual_hull(views_capture(cams, masks), voxel_size=4.0)
    # a mask covering its whole frame carves nothing: a warning, not an error
    masks = list(sil)
    masks[4] = np.ones_like(sil[4])
    with caplog.at_level(logging.WARNING):
        mesh = visual_hull(views_capture(cams, masks), voxel_size=4.0)
    assert "view top: the silhouette covers 100% of the frame" in caplog.text
    assert "hair mask only" in caplog.text  # no head mask, no head mesh
    assert is_watertight(mesh.faces)


def test_capture_of_views_alone_runs_through_the_graph(tmp_path, sphere_views):
    """capture.read -> shell.visual_hull on a folder of photographs, masks and cameras."""
    cams, sil = sphere_views
    folder = write_capture(views_capture(cams, sil), tmp_path / "cap")
    assert set(json.loads((folder / "capture.json").read_text())) == {"format", "units", "up_axis", "views"}
    doc = {"format": "hairgraph/1", "inputs": {"path": {"type": "folder"}},
           "nodes": {"read": {"type": "capture.read", "params": {"path": "$inputs.path"}},
                     "hull": {"type": "shell.visual_hull", "inputs": {"capture": "read"},
                              "params": {"voxel_size": 4.0}}},
           "outputs": {"shell": "hull"}}
    shell = execute(doc, {"path": str(folder)}, cache=None).outputs["shell"]
    assert is_watertight(shell.faces)
    r = np.linalg.norm(shell.vertices - CENTER, axis=1)
    assert r.min() > RADIUS - 4.0 and r.max() < 1.03 * np.sqrt(1.5) * RADIUS + 4.0
