"""Sphere meshes for the tests, built in one place.

``tests/conftest.py`` puts this folder on ``sys.path``, so a test (or a ``conftest.py``) anywhere
under ``tests/`` imports them with ``from meshes import icosphere, uv_sphere``.
"""

from __future__ import annotations

import numpy as np
import pymeshlab

from hairgraph.nodes.mesh import mesh_from_arrays
from hairgraph.nodes.types import Mesh


def uv_sphere(radius, rings=32, segments=64, center=(0.0, 0.0, 0.0)) -> Mesh:
    """A latitude/longitude sphere with its poles on +-Y.

    ``rings`` bands from pole to pole (``rings - 1`` rings of ``segments`` vertices each, the
    first at +X, turning toward +Z), one vertex per pole; vertex 0 is the +Y pole, the last the
    -Y pole. Faces (the +Y cap, the bands ring by ring, the -Y cap) are counter-clockwise seen
    from outside; the normals are the exact unit radial directions.
    """
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.c_[(np.sin(t) * np.cos(p)).ravel(), np.cos(t).ravel(), (np.sin(t) * np.sin(p)).ravel()]
    unit = np.vstack([[0.0, 1.0, 0.0], ring, [0.0, -1.0, 0.0]])
    j = np.arange(segments)
    k = (j + 1) % segments
    top = np.c_[np.zeros(segments, int), 1 + k, 1 + j]
    row = 1 + segments * np.arange(rings - 2)[:, None]
    a, b = (row + j).ravel(), (row + k).ravel()  # (ring i, j) and (ring i, j + 1)
    bands = np.stack([np.c_[a, b, b + segments], np.c_[a, b + segments, a + segments]], axis=1).reshape(-1, 3)
    base = 1 + (rings - 2) * segments
    bottom = np.c_[base + j, base + k, np.full(segments, len(unit) - 1)]
    faces = np.vstack([top, bands, bottom]).astype(np.int32)
    return Mesh(unit * radius + np.asarray(center, np.float64), faces, unit)


def icosphere(radius, subdiv=5, center=(0.0, 0.0, 0.0)) -> Mesh:
    """MeshLab's subdivided icosahedron (``create_sphere``, 20 * 4**subdiv faces) of ``radius``
    about ``center``, with area-weighted vertex normals (:func:`mesh_from_arrays`)."""
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=radius, subdiv=subdiv)
    m = ms.current_mesh()
    return mesh_from_arrays(m.vertex_matrix() + np.asarray(center), m.face_matrix())
