"""Fixtures: a spherical head (r = 90 mm) with a follicle region on its top cap."""

import types

import numpy as np
import pytest

from hairgraph.nodes.camera import look_at
from hairgraph.nodes.mesh import mesh_from_arrays
from hairgraph.nodes.types import SurfaceRegion

R = 90.0


def uv_sphere(radius, rings=120, segments=240):
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    v = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    v = np.vstack([[0, 1, 0], v, [0, -1, 0]]) * radius
    ring = lambda i, j: 1 + i * segments + (j % segments)  # noqa: E731
    faces = []
    for j in range(segments):
        faces.append((0, ring(0, j), ring(0, j + 1)))
        faces.append((len(v) - 1, ring(rings - 2, j + 1), ring(rings - 2, j)))
    for i in range(rings - 2):
        for j in range(segments):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            faces += [(a, c, b), (b, c, d)]
    faces = np.array(faces)
    tri = v[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = (n * tri.mean(axis=1)).sum(axis=1) < 0
    faces[flip] = faces[flip][:, ::-1]
    return mesh_from_arrays(v, faces)


@pytest.fixture(scope="session")
def head():
    mesh = uv_sphere(R)
    centroid = mesh.vertices[mesh.faces].mean(axis=1)
    region = SurfaceRegion(mesh, centroid[:, 1] > 30.0)  # the cap above y = 30
    top = look_at((0, 800, 0), (0, 0, 0), (0, 0, -1), focal_px=3000, width=640, height=480)
    return types.SimpleNamespace(mesh=mesh, region=region, radius=R, top=top)
