"""scalp.from_photos: the follicle region found in the masks of a small synthetic capture, against
the synthetic head's true scalp faces (issue 16: area IoU >= 0.85), and its errors on bad input."""

import dataclasses

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.scalp import from_photos, hairline_floor, photo_scalp_faces, region_iou
from hairgraph.nodes.scalp._from_photos import _components, _face_geometry
from hairgraph.nodes.scalp._region import face_adjacency

# Long straight hair (the hardest case: it hangs over the ears and the neck) on small photographs.
COUNT, POINTS, LENGTH, WIDTH, HEIGHT, HAIR_WIDTH = 1500, 40, 220.0, 324, 243, 3.0


@pytest.fixture(scope="module")
def shot():
    from hairgraph.nodes.synthetic import capture, groom, head

    h = head(triangles=12000).head
    g = groom(h, count=COUNT, points=POINTS, length=LENGTH, seed=3)
    cap = capture(h, g.strands, g.parting, width=WIDTH, height=HEIGHT, hair_width=HAIR_WIDTH, folder="").capture
    _, _, area = _face_geometry(cap.head)
    return h, cap, area


def with_view(cap, name, **changes):
    views = tuple(dataclasses.replace(v, **changes) if v.name == name else v for v in cap.views)
    return dataclasses.replace(cap, views=views)


def test_region_matches_the_true_scalp(shot):
    h, cap, area = shot
    scalp = from_photos(cap, cap.head)
    assert scalp.mesh is cap.head and scalp.faces.dtype == bool and scalp.faces.shape == (len(cap.head.faces),)
    iou = region_iou(scalp.faces, h.scalp_faces, area)
    assert iou >= 0.85, iou  # measured 0.875
    # one connected region without holes: its complement is one piece too (face, neck)
    a, b = face_adjacency(cap.head.faces)
    m = scalp.faces
    assert len(np.unique(_components(m, a, b)[m])) == 1
    assert len(np.unique(_components(~m, a, b)[~m])) == 1


def test_the_masks_alone_take_the_hanging_hair_for_scalp(shot):
    # without the hairline floor the long hair over the ears and neck counts as scalp: a
    # broken rule fails the bound by far
    h, cap, area = shot
    loose = from_photos(cap, cap.head, hairline_floor=False)
    assert region_iou(loose.faces, h.scalp_faces, area) < 0.6
    assert area[loose.faces].sum() > 1.5 * area[h.scalp_faces].sum()
    # the floor alone (everything above it: what masks saying hair everywhere would give)
    # is close on this head (its margin is set from this head's hairline); the masks add to it
    floor = hairline_floor(cap.landmarks, _face_geometry(cap.head)[0])
    assert floor is not None
    ours = region_iou(from_photos(cap, cap.head).faces, h.scalp_faces, area)
    assert region_iou(floor, h.scalp_faces, area) < ours - 0.01  # measured 0.850 and 0.875
    # without landmarks there is no floor
    assert hairline_floor({}, _face_geometry(cap.head)[0]) is None


def test_top_view_decides_the_crown(shot):
    # the top view's mask cut to its lower half (the crown's hair gone from the photograph):
    # the crown, seen directly by the top view alone, leaves the region
    h, cap, area = shot
    top = cap.view("top")
    m = np.asarray(top.mask, bool).copy()
    c, _, _ = _face_geometry(cap.head)
    uv = top.camera.project(c[h.scalp_faces])
    centre = np.nanmedian(uv, axis=0)
    yy, xx = np.mgrid[:m.shape[0], :m.shape[1]]
    m[np.hypot(xx - centre[0], yy - centre[1]) < 0.25 * min(m.shape)] = False
    cut = from_photos(with_view(cap, "top", mask=m), cap.head)
    full = from_photos(cap, cap.head)
    assert area[cut.faces].sum() < 0.9 * area[full.faces].sum(), (area[cut.faces].sum(), area[full.faces].sum())
    assert region_iou(cut.faces, h.scalp_faces, area) < 0.8, region_iou(cut.faces, h.scalp_faces, area)


@pytest.mark.parametrize("fill", [False, True])
def test_empty_or_full_mask_is_named(shot, fill):
    _, cap, _ = shot
    m = np.full_like(np.asarray(cap.view("left").mask, bool), fill)
    with pytest.raises(NodeError, match="'left'.*(empty|whole frame)"):
        from_photos(with_view(cap, "left", mask=m), cap.head)


def test_no_masks_or_no_view_sees_the_head(shot):
    _, cap, _ = shot
    bare = dataclasses.replace(cap, views=tuple(dataclasses.replace(v, mask=None) for v in cap.views))
    with pytest.raises(NodeError, match="no view of the capture has a hair mask"):
        from_photos(bare, cap.head)
    # every camera turned away from the head (the subject behind each camera)
    away = tuple(dataclasses.replace(v, camera=dataclasses.replace(v.camera, R=-v.camera.R, t=v.camera.t * [1, 1, -1]))
                 for v in cap.views)
    with pytest.raises(NodeError, match="no view sees the head"):
        from_photos(dataclasses.replace(cap, views=away), cap.head)


def test_evidence_per_view(shot):
    # the top view sees the crown directly, the front view the face; none sees under the chin
    h, cap, _ = shot
    _, seen, hair = photo_scalp_faces(cap, cap.head)
    names = [v.name for v in cap.views if v.mask is not None]
    c, nrm, _ = _face_geometry(cap.head)
    crown = (nrm[:, 1] > 0.95) & (c[:, 1] > 60.0)  # the top of the skull (not the tops of cheekbones)
    assert (seen[names.index("top")][crown] > 0).mean() > 0.99
    # 1500 strands on 324 px leave skin between them on the crown (the closing and the hole
    # filling bridge it); the face below the eyes is bare
    face = (nrm[:, 2] > 0.9) & (c[:, 1] < 0.0) & (seen[names.index("front")] > 0)
    assert (hair[names.index("top")][crown] > 0).mean() > 0.3
    assert (hair[names.index("front")][face] > 0).mean() < 0.05
    assert (seen[names.index("front")][crown] > 0).mean() < 0.05


def test_a_view_that_does_not_see_the_head_is_left_out(shot, caplog):
    # one camera turned away: a warning naming it, and the other views still find the region
    h, cap, area = shot
    v = cap.view("back")
    turned = with_view(cap, "back", camera=dataclasses.replace(v.camera, R=-v.camera.R, t=v.camera.t * [1, 1, -1]))
    with caplog.at_level("WARNING"):
        scalp = from_photos(turned, cap.head)
    assert "'back' does not see the head" in caplog.text
    assert region_iou(scalp.faces, h.scalp_faces, area) > 0.8
