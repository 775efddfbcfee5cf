"""mesh.fit_template: the default template (the synthetic head) fitted to a small synthetic capture of
a *different* head (scaled, stretched, tapered, a wider jaw and a fuller forehead, turned and moved),
within 3 mm (mean) of it over the face and scalp (issue 16); 2D landmarks triangulated; the errors
and warnings of too few landmarks; the same inputs give the same mesh bytes."""

import dataclasses
import json
import logging
import pathlib
import sys

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.mesh import fit_head, fit_template, mesh_bytes, similarity, triangulate_landmarks
from hairgraph.nodes.mesh._fit_template import default_template
from hairgraph.nodes.shell._visual_hull import is_watertight

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[3] / "benchmarks"))
from bench_fit_template import HEADS, deformed_capture, surface_errors  # noqa: E402

# a small capture (648 x 486 photographs, 1000 strands of 12 cm) of head A (6% larger, 5%
# wider, 4% shorter than the template, the jaw 8 mm wider each side, the forehead 6 mm fuller,
# turned and moved); a template of 10,000 triangles
TEMPLATE = dict(template_resolution=3.0, template_triangles=10000)


@pytest.fixture(scope="module")
def shot():
    return deformed_capture(HEADS["A"])


@pytest.fixture(scope="module")
def template():
    return default_template(TEMPLATE["template_resolution"], TEMPLATE["template_triangles"])


def test_fit_is_within_3mm_of_the_true_head(shot, template):
    cap, truth, lm = shot
    mesh, lms = template
    fitted, report = fit_head(mesh, lms, cap)
    assert report.source == "capture" and len(report.landmarks) == 10 and report.affine
    sim = surface_errors(report.similarity_vertices, mesh.faces, truth, lm)
    fit = surface_errors(fitted.vertices, fitted.faces, truth, lm)
    # an honest target: the similarity alone is off by 2.0 mm mean, 5.3-5.6 mm p95
    assert sim["true_mean"] > 1.5 and sim["true_p95"] > 4.0, sim
    assert fit["fit_mean"] < 3.0 and fit["true_mean"] < 3.0, fit  # measured 0.45 / 0.43
    assert fit["fit_p95"] < 2.5 and fit["true_p95"] < 2.5, fit     # measured 1.44 / 1.44
    warp = surface_errors(report.warp_vertices, mesh.faces, truth, lm)
    assert fit["true_p95"] < warp["true_p95"], (fit, warp)  # the photographs add to the landmarks (2.08)
    # closed, outward, no fold, inside the visual hull
    assert is_watertight(fitted.faces) and np.array_equal(fitted.faces, mesh.faces)
    tri = fitted.vertices[fitted.faces]
    assert np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() > 0
    centre = fitted.vertices.mean(axis=0)
    assert np.mean(np.einsum("ij,ij->i", fitted.normals, fitted.vertices - centre) > 0) > 0.95
    assert report.folded_faces == 0 and report.outside_hull < 0.01
    assert report.skin_constraints > 100 and report.residual_fit < 0.5


def test_fit_from_triangulated_landmarks(shot, template, caplog):
    # no 3D landmarks: those seen by two views (the eyes' outer corners, the mouth corners, the
    # nose tip) are triangulated, those seen by one (the chin, the inner eye corners) are left
    # out with a warning
    cap, truth, lm = shot
    bare = dataclasses.replace(cap, landmarks={})
    with caplog.at_level(logging.WARNING):
        out = fit_template(bare, **TEMPLATE)
    assert "'chin' is seen by one view only (front)" in caplog.text
    fit = surface_errors(out.vertices, out.faces, truth, lm)
    assert fit["fit_mean"] < 3.0 and fit["true_mean"] < 3.0, fit  # measured 1.12 / 1.08 (similarity 2.11 / 2.08)


def test_triangulation_recovers_the_3d_landmarks(shot):
    cap, _, lm = shot
    points, errors = triangulate_landmarks(cap.views)
    assert len(points) >= 4
    for name, p in points.items():
        assert np.linalg.norm(np.asarray(p) - lm[name]) < 1.0, (name, p, lm[name])
        assert errors[name] < 0.1
    # every landmark seen by two or more views is there
    seen = {}
    for v in cap.views:
        for n in v.landmarks:
            seen[n] = seen.get(n, 0) + 1
    assert set(points) == {n for n, k in seen.items() if k >= 2}


def test_too_few_landmarks_is_an_error(shot, template):
    cap, _, _ = shot
    mesh, lms = template
    # only the front view keeps its 2D landmarks: none is seen twice
    views = tuple(v if v.name == "front" else dataclasses.replace(v, landmarks={}) for v in cap.views)
    one = dataclasses.replace(cap, landmarks={}, views=views)
    with pytest.raises(NodeError, match="at least 4 landmarks.*there are 0") as e:
        fit_head(mesh, lms, one, rounds=0)
    assert e.value.input == "capture"
    # three 3D landmarks are not enough either, and the error lists what is missing
    three = dataclasses.replace(cap, landmarks={k: cap.landmarks[k] for k in ("chin", "nose_tip", "left_ear")})
    with pytest.raises(NodeError, match=r"there are 3 \(chin, left_ear, nose_tip\); missing: left_eye_inner"):
        fit_head(mesh, lms, three, rounds=0)


def test_same_inputs_give_the_same_mesh(shot):
    cap, _, _ = shot
    a = fit_template(cap, **TEMPLATE, rounds=2)
    b = fit_template(cap, **TEMPLATE, rounds=2)
    assert mesh_bytes(a, "ply") == mesh_bytes(b, "ply")


def test_a_user_template_with_its_landmarks(shot, template, tmp_path):
    cap, _, _ = shot
    mesh, lms = template
    with pytest.raises(NodeError, match="needs its landmarks"):
        fit_template(cap, mesh, rounds=0)
    from_dict = fit_template(cap, mesh, lms, rounds=0)
    path = tmp_path / "landmarks.json"
    path.write_text(json.dumps({"landmarks": lms}))
    from_file = fit_template(cap, mesh, landmarks_file=path, rounds=0)
    np.testing.assert_array_equal(from_dict.vertices, from_file.vertices)
    with pytest.raises(NodeError, match="'nose_tip' must be"):
        fit_template(cap, mesh, {**lms, "nose_tip": [1.0, 2.0]}, rounds=0)


def test_similarity_recovers_a_known_transform():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    src = rng.normal(size=(8, 3)) * 50
    R = Rotation.from_euler("xyz", (10, -20, 5), degrees=True).as_matrix()
    dst = 1.07 * src @ R.T + [3.0, -4.0, 12.0]
    S = similarity(src, dst)
    np.testing.assert_allclose(S[:3, :3], 1.07 * R, atol=1e-9)
    np.testing.assert_allclose(S[:3, 3], [3.0, -4.0, 12.0], atol=1e-9)


def test_views_without_head_masks_take_the_hull(shot, template, caplog):
    # no head masks: the visual hull's projection stands for each view's silhouette (skin =
    # the part outside the hair mask); without the hull, the views say nothing (a warning)
    from hairgraph.nodes.shell import visual_hull_mesh

    cap, truth, lm = shot
    mesh, lms = template
    hull, _ = visual_hull_mesh(cap, voxel_size=2.0)
    bare = dataclasses.replace(cap, views=tuple(dataclasses.replace(v, head_mask=None) for v in cap.views))
    with caplog.at_level(logging.WARNING):
        alone, rep_alone = fit_head(mesh, lms, bare, log=logging.getLogger("test"))
    assert "have no head mask (and no hull is connected)" in caplog.text
    assert rep_alone.rounds == 0 and np.array_equal(alone.vertices, rep_alone.warp_vertices)
    fitted, report = fit_head(mesh, lms, bare, hull=hull)
    fit = surface_errors(fitted.vertices, fitted.faces, truth, lm)
    assert report.skin_constraints > 100 and report.folded_faces == 0
    assert fit["fit_mean"] < 3.0 and fit["true_mean"] < 3.0, fit
    # a hull carved from the hair masks alone has lost the face: not used, with a warning
    hair_only, _ = visual_hull_mesh(bare, voxel_size=2.0, use_head=False)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        _, rep_blind = fit_head(mesh, lms, bare, hull=hair_only, log=logging.getLogger("test"))
    assert "lie outside the visual hull there" in caplog.text
    assert rep_blind.rounds == 0


def test_a_template_head_node_is_the_default_template(shot, template):
    """template_head (a synthetic.head's head) at the default template's resolution and size
    fits the same mesh as the default template, bit for bit; with a template mesh too it is an
    error."""
    from hairgraph.nodes.synthetic import head

    cap = shot[0]
    model = head(resolution=TEMPLATE["template_resolution"], triangles=TEMPLATE["template_triangles"]).head
    a = fit_template(cap, rounds=1, **TEMPLATE)
    b = fit_template(cap, template_head=model, rounds=1)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)
    with pytest.raises(NodeError) as e:
        fit_template(cap, template=model.mesh, template_head=model, rounds=1)
    assert e.value.input == "template_head"
