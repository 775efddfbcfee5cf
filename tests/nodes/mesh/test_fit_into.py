"""fit_into_mesh (issue 16; the ``mesh.fit_into`` node's core): a mesh moved inside every view's
silhouette. A sphere shrinks onto a smaller sphere's silhouettes, a mesh already inside stays
put, topology and orientation are kept without folds, the result is deterministic, the visual
hull is trimmed into its silhouettes, bad inputs are clear errors."""

import logging

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.camera import look_at
from hairgraph.nodes.mesh import fit_into, fit_into_mesh, mesh_from_arrays
from hairgraph.nodes.mesh._fit_into import flipped_faces, outside_moves, signed_volume, silhouette_lookup
from hairgraph.nodes.shell._visual_hull import grow_silhouettes, is_watertight, mesh_silhouette
from hairgraph.nodes.types import Capture, Image, View

from meshes import icosphere

W, H = 160, 120
CENTER = np.array([0.0, 1600.0, 0.0])
DIST, FOCAL = 2500.0, 1500.0
PIXEL_MM = DIST / FOCAL  # a pixel's size at the centre, 1.67 mm
FIVE = {"front": ((0, 0, 1), (0, 1, 0)), "left": ((1, 0, 0), (0, 1, 0)), "right": ((-1, 0, 0), (0, 1, 0)),
        "back": ((0, 0, -1), (0, 1, 0)), "top": ((0, 1, 0), (0, 0, 1))}


def five_cameras():
    return {name: look_at(CENTER + DIST * np.array(d, float), CENTER, up, focal_px=FOCAL, width=W, height=H,
                          dist=[-0.08, 0.02, 0.001, -0.0005, 0.003] if name == "front" else [])
            for name, (d, up) in FIVE.items()}


def fit(mesh, cams, sil, **kw):
    return fit_into_mesh(mesh, sil, list(cams.values()), names=list(cams), **kw)


@pytest.fixture(scope="module")
def scene():
    """Five views of a sphere of 80 mm (its silhouettes) and a sphere of 95 mm around it."""
    cams = five_cameras()
    small = icosphere(80.0, 5, center=tuple(CENTER))
    sil = [mesh_silhouette(small, c) for c in cams.values()]
    return cams, sil, icosphere(95.0, 4, center=tuple(CENTER))


def outside_count(mesh, cams, sil) -> int:
    out = np.zeros(len(mesh.vertices), bool)
    for c, s in zip(cams.values(), sil):
        out |= outside_moves(mesh.vertices, c, s, silhouette_lookup(s))[2]
    return int(out.sum())


def test_a_larger_sphere_shrinks_onto_the_silhouettes(scene):
    cams, sil, big = scene
    assert outside_count(big, cams, sil) > 0.9 * len(big.vertices)
    out, report = fit(big, cams, sil)
    assert outside_count(out, cams, sil) == 0
    assert (report.outside_before, report.outside_after, report.vertices) == (2551, 0, 2562)
    assert 10.0 < report.mean_move < 15.0 and not report.stalled
    r = np.linalg.norm(out.vertices - CENTER, axis=1)
    d = (out.vertices - CENTER) / r[:, None]
    # on each view's rim (the small sphere's contour generators) the fit meets the sphere within a pixel
    rim = np.any(np.abs(d) < 0.05, axis=1)
    assert rim.sum() > 200
    assert np.abs(r[rim] - 80.0).max() < PIXEL_MM
    assert np.abs(r[rim] - 80.0).mean() < 0.3 * PIXEL_MM
    # it does not shrink past the silhouettes: each view's silhouette of the fit is the small sphere's
    for c, s in zip(cams.values(), sil):
        m = mesh_silhouette(out, c)
        assert (m & s).sum() / (m | s).sum() > 0.97
    # where no view sees past the sphere (the diagonals) the visual hull stays outside it
    assert r.max() > 90.0 and r.min() > 80.0 - PIXEL_MM


def test_topology_kept_watertight_outward_no_fold(scene):
    cams, sil, big = scene
    out, report = fit(big, cams, sil)
    np.testing.assert_array_equal(out.faces, big.faces)
    assert is_watertight(out.faces)
    assert signed_volume(out.vertices, out.faces) > 0
    assert not flipped_faces(big.vertices, out.vertices, out.faces).any() and report.folded_faces == 0
    assert np.all(np.einsum("ij,ij->i", out.normals, out.vertices - CENTER) > 0)


def test_deterministic(scene):
    cams, sil, big = scene
    a, b = fit(big, cams, sil, iterations=5)[0], fit(big, cams, sil, iterations=5)[0]
    np.testing.assert_array_equal(a.vertices, b.vertices)


def test_a_mesh_inside_every_silhouette_does_not_move(scene):
    cams, sil, _ = scene
    inner = icosphere(70.0, 4, center=tuple(CENTER))
    out, report = fit(inner, cams, sil)
    np.testing.assert_array_equal(out.vertices, inner.vertices)
    assert (report.outside_before, report.outside_after, report.iterations) == (0, 0, 0)


def test_grown_silhouettes_loosen_and_smoothing_zero_moves_outside_vertices_only(scene):
    cams, sil, big = scene
    grown = grow_silhouettes(sil, list(cams.values()), CENTER, 5.0)
    r_t = np.linalg.norm(fit(big, cams, sil)[0].vertices - CENTER, axis=1)
    r_g = np.linalg.norm(fit(big, cams, grown)[0].vertices - CENTER, axis=1)
    assert 3.0 < np.median(r_g - r_t) < 6.0
    # one view's mask cut short at the top: only the vertices that stick out of it move
    cut = [s.copy() for s in sil]
    cut[0][: H // 2 - 30] = False
    inner = icosphere(78.0, 4, center=tuple(CENTER))
    before = outside_moves(inner.vertices, cams["front"], cut[0], silhouette_lookup(cut[0]))[2]
    assert before.sum() > 20
    out, _ = fit(inner, cams, cut, smoothing=0)
    moved = np.linalg.norm(out.vertices - inner.vertices, axis=1) > 0
    assert moved.any() and not (moved & ~before).any()
    assert outside_count(out, cams, cut) == 0


def test_the_visual_hull_fitted_into_its_silhouettes(scene):
    from hairgraph.nodes.shell import visual_hull

    cams, sil, _ = scene
    views = tuple(View(n, Image(np.zeros((H, W, 3), np.float32)), c, s) for (n, c), s in zip(cams.items(), sil))
    hull = visual_hull(Capture(views, None, None, None, np.zeros((0, 3)), "", np.zeros((0, 2))), voxel_size=2.0)
    before = outside_count(hull, cams, sil)
    assert before > 0.1 * len(hull.vertices)  # blur, marching cubes and Taubin bulge past the silhouettes
    out, _ = fit(hull, cams, sil)
    assert outside_count(out, cams, sil) <= 0.002 * len(hull.vertices)
    assert is_watertight(out.faces) and signed_volume(out.vertices, out.faces) > 0
    assert not flipped_faces(hull.vertices, out.vertices, out.faces).any()
    # a trim towards the sphere, not past it
    r0 = np.linalg.norm(hull.vertices - CENTER, axis=1)
    r1 = np.linalg.norm(out.vertices - CENTER, axis=1)
    assert r1.min() > 80.0 - 0.75 * PIXEL_MM
    near = r0 < 82.0  # the hull's part near the sphere (on the views' rims)
    assert np.abs(r1[near] - 80.0).mean() < 0.8 * np.abs(r0[near] - 80.0).mean()


def test_errors(scene):
    cams, sil, big = scene
    empty = mesh_from_arrays(np.zeros((0, 3)), np.zeros((0, 3), np.int32))
    with pytest.raises(NodeError, match="no faces") as e:
        fit(empty, cams, sil)
    assert e.value.input == "mesh"
    away = dict(cams)
    away["left"] = look_at(CENTER + [DIST, 0.0, 0.0], CENTER + [2 * DIST, 0.0, 0.0], (0, 1, 0), focal_px=FOCAL,
                           width=W, height=H)
    with pytest.raises(NodeError, match="view 'left' sees none of the mesh") as e:
        fit(big, away, sil)
    assert e.value.input == "capture"
    with pytest.raises(NodeError, match="view 'front': its silhouette is 10 x 10 px"):
        fit(big, cams, [np.ones((10, 10), bool)] + sil[1:])


# --------------------------------------------------------------------------- the node
def views_capture(cams, masks, head_masks=None) -> Capture:
    views = tuple(View(n, Image(np.zeros((H, W, 3), np.float32)), c, m,
                       head_mask=None if head_masks is None else head_masks[i])
                  for i, ((n, c), m) in enumerate(zip(cams.items(), masks)))
    return Capture(views, None, None, None, np.zeros((0, 3)), "", np.zeros((0, 2)))


def test_the_node_fits_into_mask_or_head_mask_and_logs(scene, caplog):
    cams, sil, big = scene
    rows = np.arange(H)[:, None] < H // 2
    cap = views_capture(cams, [s & rows for s in sil], [s & ~rows for s in sil])  # hair above, head below
    with caplog.at_level(logging.INFO):
        out = fit_into(big, cap)
    assert "2551 of 2562 vertices outside a silhouette before, 0 after" in caplog.text
    ref, _ = fit_into_mesh(big, sil, list(cams.values()), names=list(cams))
    np.testing.assert_array_equal(out.vertices, ref.vertices)
    grown = fit_into(big, cap, grow=5.0)
    r = [np.linalg.norm(m.vertices - CENTER, axis=1) for m in (out, grown)]
    assert 3.0 < np.median(r[1] - r[0]) < 6.0


def test_the_node_errors(scene):
    cams, sil, big = scene
    with pytest.raises(NodeError, match="view 'front' has no mask") as e:
        fit_into(big, views_capture(cams, [None] + sil[1:]))
    assert e.value.input == "capture"
    from hairgraph.nodes.mesh import mesh_from_arrays

    with pytest.raises(NodeError, match="no faces") as e:
        fit_into(mesh_from_arrays(np.zeros((0, 3)), np.zeros((0, 3), np.int32)), views_capture(cams, sil))
    assert e.value.input == "mesh"
