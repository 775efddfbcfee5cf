"""Small real capture folders for the fault suite (as tests/engine/test_batch.py makes them)."""

from __future__ import annotations

import pathlib

import numpy as np

W, H = 48, 36


def tiny_capture(seed: int):
    """A small capture (two views, a sphere head and shell) that differs per seed."""
    from hairgraph.nodes.camera import look_at
    from hairgraph.nodes.types import Capture, Image, View
    from meshes import uv_sphere

    rng = np.random.default_rng(seed)
    centre = np.array([0.0, 1600.0, 0.0])
    head = uv_sphere(80.0 + seed, rings=6, segments=12, center=centre)
    shell = uv_sphere(95.0 + seed, rings=6, segments=12, center=centre)
    d = rng.normal(size=(8, 3))
    landmarks = {f"lm{i}": (centre + 90 * v / np.linalg.norm(v)).tolist() for i, v in enumerate(d)}
    views = []
    for name, eye, up in [("front", [0, 1600, 1200], [0, 1, 0]), ("top", [0, 2800, 30], [0, 0, -1])]:
        cam = look_at(eye, centre, up, focal_px=80.0, width=W, height=H)
        pixels = rng.integers(0, 256, (H, W, 3)).astype(np.float32) * np.float32(1 / 255)
        uv = cam.project(np.array(list(landmarks.values())))
        views.append(View(name, Image(pixels, "sRGB", f"{name}.png"), cam, rng.random((H, W)) < 0.3,
                          {n: p.tolist() for n, p in zip(landmarks, uv)}))
    boundary = np.array([[60 * np.cos(a), 1660.0, 60 * np.sin(a)] for a in np.linspace(0, 2 * np.pi, 9)[:-1]])
    return Capture(tuple(views), head, shell, None, boundary, "top",
                   np.array([[20.5, 15.0], [24.0, 16.0], [28.0, 17.5]]), landmarks)


def write_tiny_capture(folder: pathlib.Path, seed: int = 0, mesh_format: str = "obj") -> pathlib.Path:
    from hairgraph import load_plugins
    from hairgraph.nodes.capture import write_capture

    load_plugins()
    write_capture(tiny_capture(seed), folder, mesh_format=mesh_format)
    return folder


LOAD_GRAPH = {
    "format": "hairgraph/1",
    "inputs": {"capture": {"type": "folder"}},
    "nodes": {"load": {"type": "capture.load", "params": {"path": "$inputs.capture"}},
              "write": {"type": "capture.write", "inputs": {"capture": "load.capture"}}},
    "outputs": {"files": "write.out"},
}
