"""scalp.region on synthetic.head: the region its scalp boundary encloses is its scalp."""

import numpy as np
import pytest

from hairgraph.nodes.scalp import region
from hairgraph.nodes.types import Polyline3D


@pytest.mark.slow
def test_synthetic_head_scalp_region_matches_its_follicle_faces():
    from hairgraph.nodes.synthetic import head as synthetic_head

    out = synthetic_head(resolution=3.0, triangles=12000)
    model = out.head
    # the loop a few mm off the surface, as a stylus trace would be
    loop = np.asarray(model.scalp_boundary, np.float64)
    outward = loop - model.center
    loop = loop + 3.0 * outward / np.linalg.norm(outward, axis=1, keepdims=True)
    scalp = region(model.mesh, Polyline3D(loop, closed=True))
    t = model.mesh.vertices[model.mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    truth = np.asarray(model.scalp_faces, bool)
    assert area[truth ^ scalp.faces].sum() < 0.03 * area[truth].sum()
