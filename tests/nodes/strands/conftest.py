"""Fixtures: a hair region between two concentric spheres, with an analytic flow."""

import numpy as np
import pytest

from hairgraph.nodes.follicles._layers import assign_layers
from hairgraph.nodes.types import (VOXEL_HAIR, VOXEL_HEAD, VOXEL_SCALP, VOXEL_SURFACE, FlowField, Follicles,
                                   VoxelGrid)

R_HEAD, R_SHELL, Y_CUT = 30.0, 45.0, -10.0


def sphere_field(r_head=R_HEAD, r_shell=R_SHELL, edge=1.0, y_cut=Y_CUT, flow="meridian"):
    """Hair = between the spheres and above y_cut; flow down the meridians (or around Y)."""
    n = int(np.ceil((r_shell + 3 * edge) / edge))
    ax = np.arange(-n, n + 1) * edge
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    c = np.stack([x, y, z], axis=-1)
    r = np.linalg.norm(c, axis=-1)
    head = r <= r_head
    hair = (r > r_head) & (r <= r_shell) & (y >= y_cut)
    labels = np.where(hair, VOXEL_HAIR, 0).astype(np.uint8)
    labels[head] = VOXEL_HEAD
    pad_h = np.pad(hair, 1)
    pad_head = np.pad(head, 1)
    outside_nbr = np.zeros_like(hair)
    head_nbr = np.zeros_like(hair)
    for axis in range(3):
        for s in (1, -1):
            sl = [slice(1, -1)] * 3
            sl[axis] = slice(1 + s, pad_h.shape[axis] - 1 + s)
            outside_nbr |= ~pad_h[tuple(sl)] & ~pad_head[tuple(sl)]
            head_nbr |= pad_head[tuple(sl)]
    labels[hair & outside_nbr] |= VOXEL_SURFACE
    labels[hair & head_nbr] |= VOXEL_SCALP
    rhat = c / np.maximum(r, 1e-9)[..., None]
    normals = np.where(hair[..., None], rhat, 0).astype(np.float32)
    if flow == "meridian":
        w = -np.array([0, 1.0, 0]) + rhat[..., 1:2] * rhat
    else:  # around the Y axis
        w = np.cross(np.array([0, 1.0, 0]), c)
    wn = np.linalg.norm(w, axis=-1, keepdims=True)
    vectors = np.where(hair[..., None] & (wn > 1e-9), w / np.maximum(wn, 1e-9), 0).astype(np.float32)
    grid = VoxelGrid(origin=np.full(3, -n * edge), edge=float(edge), labels=labels, normals=normals,
                     center=np.zeros(3))
    return FlowField(grid=grid, vectors=vectors, defined=hair.copy())


def cap_follicles(n=400, r_head=R_HEAD, y_min=0.6, layers=4):
    """Follicles spread on the head's top cap (Fibonacci points with y / r >= y_min)."""
    k = np.arange(4 * n)
    yy = 1 - 2 * (k + 0.5) / (4 * n)
    keep = yy >= y_min
    yy, k = yy[keep], k[keep]
    phi = k * np.pi * (3 - np.sqrt(5))
    rr = np.sqrt(1 - yy ** 2)
    nrm = np.stack([rr * np.cos(phi), yy, rr * np.sin(phi)], axis=1)
    pos = nrm * r_head
    dist = np.arccos(np.clip(yy, -1, 1)) * r_head  # from the top pole
    order = np.argsort(dist, kind="stable")
    dist = dist[order]
    return Follicles(positions=pos[order].astype(np.float32), normals=nrm[order].astype(np.float32),
                     ids=np.arange(len(order), dtype=np.int32), layers=assign_layers(dist, layers),
                     distance=dist.astype(np.float32))


@pytest.fixture(scope="session")
def meridian_field():
    return sphere_field()


@pytest.fixture(scope="session")
def follicles_cap():
    return cap_follicles()


@pytest.fixture(scope="session")
def spheres():
    """The builders and radii, for tests that need other variants."""
    import types

    return types.SimpleNamespace(field=sphere_field, follicles=cap_follicles, r_head=R_HEAD, r_shell=R_SHELL,
                                 y_cut=Y_CUT)
