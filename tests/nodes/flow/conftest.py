"""Fixtures: a spherical shell (r = 45 mm) over a spherical head (r = 30 mm), the paper's five
cameras around it, and an analytic flow down the meridians."""

import types

import numpy as np
import pytest

from hairgraph.nodes.camera import look_at
from hairgraph.nodes.types import (VOXEL_HAIR, VOXEL_HEAD, VOXEL_SCALP, VOXEL_SURFACE, Capture, Image, View,
                                   VoxelGrid)

from meshes import uv_sphere

R_HEAD, R_SHELL, Y_CUT = 30.0, 45.0, -10.0


def meridian_flow(points):
    """Unit flow down the meridians (away from the top pole) at points (N, 3)."""
    r = points / np.linalg.norm(points, axis=-1, keepdims=True)
    w = -np.array([0, 1.0, 0]) + r[..., 1:2] * r
    return w / np.maximum(np.linalg.norm(w, axis=-1, keepdims=True), 1e-12)


def five_cameras(size=480, distance=700.0, focal=2400.0):
    eyes = {"front": (0, 0, distance), "left": (distance, 0, 0), "right": (-distance, 0, 0),
            "back": (0, 0, -distance), "top": (0, distance, 0)}
    cams = {}
    for name, eye in eyes.items():
        up = (0, 0, -1) if name == "top" else (0, 1, 0)
        cams[name] = look_at(eye, (0, 0, 0), up, focal_px=focal, width=size, height=size)
    return cams


def sphere_capture(shell, head, cams):
    views = tuple(View(name, Image(np.zeros((c.height, c.width, 1), np.float32)), c) for name, c in cams.items())
    return Capture(views=views, head=head, shell=shell, traces=None, scalp_boundary=np.zeros((0, 3)),
                   parting_view="top", parting_stroke=np.array([[240.0, 200.0], [240.0, 280.0]]))


def sphere_grid(r_head=R_HEAD, r_shell=R_SHELL, edge=1.0, y_cut=Y_CUT):
    n = int(np.ceil((r_shell + 3 * edge) / edge))
    ax = np.arange(-n, n + 1) * edge
    c = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1)
    r = np.linalg.norm(c, axis=-1)
    head = r <= r_head
    hair = (r > r_head) & (r <= r_shell) & (c[..., 1] >= y_cut)
    labels = np.where(hair, VOXEL_HAIR, 0).astype(np.uint8)
    labels[head] = VOXEL_HEAD
    ph, phead = np.pad(hair, 1), np.pad(head, 1)
    out_n = np.zeros_like(hair)
    head_n = np.zeros_like(hair)
    for axis in range(3):
        for s in (1, -1):
            sl = [slice(1, -1)] * 3
            sl[axis] = slice(1 + s, ph.shape[axis] - 1 + s)
            out_n |= ~ph[tuple(sl)] & ~phead[tuple(sl)]
            head_n |= phead[tuple(sl)]
    # the surface is the shell side only: the lower cut is an open end, not the shell
    shell_side = r > r_shell - 1.5 * edge
    labels[hair & out_n & shell_side] |= VOXEL_SURFACE
    labels[hair & head_n] |= VOXEL_SCALP
    normals = np.where(hair[..., None], c / np.maximum(r, 1e-9)[..., None], 0).astype(np.float32)
    return VoxelGrid(origin=np.full(3, -n * edge), edge=float(edge), labels=labels, normals=normals,
                     center=np.zeros(3))


@pytest.fixture(scope="session")
def spheres():
    shell = uv_sphere(R_SHELL, rings=96, segments=192)
    head = uv_sphere(R_HEAD, rings=48, segments=96)
    cams = five_cameras()
    return types.SimpleNamespace(shell=shell, head=head, cameras=cams, capture=sphere_capture(shell, head, cams),
                                 grid=sphere_grid(), flow=meridian_flow, r_shell=R_SHELL, r_head=R_HEAD,
                                 y_cut=Y_CUT, make_grid=sphere_grid)
