"""Fixtures: a spherical head (r = 90 mm) with a follicle region on its top cap."""

import types

import pytest

from hairgraph.nodes.camera import look_at
from hairgraph.nodes.types import SurfaceRegion

from meshes import uv_sphere

R = 90.0


@pytest.fixture(scope="session")
def head():
    mesh = uv_sphere(R, rings=120, segments=240)
    centroid = mesh.vertices[mesh.faces].mean(axis=1)
    region = SurfaceRegion(mesh, centroid[:, 1] > 30.0)  # the cap above y = 30
    top = look_at((0, 800, 0), (0, 0, 0), (0, 0, -1), focal_px=3000, width=640, height=480)
    return types.SimpleNamespace(mesh=mesh, region=region, radius=R, top=top)
