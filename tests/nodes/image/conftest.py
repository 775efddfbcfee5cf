"""Synthetic pictures with known hair orientation: parallel lines, concentric arcs, two
crossing families of lines (bright anti-aliased lines on a dark noisy background)."""

import types

import numpy as np
import pytest

from hairgraph.nodes.types import Camera, Capture, Image, View


def angle_error(a, b):
    """Unsigned angle between orientations a and b (radians, period pi)."""
    d = np.abs(np.mod(np.asarray(a) - np.asarray(b), np.pi))
    return np.minimum(d, np.pi - d)


def line_distance(shape, angle, spacing, phase=0.0):
    """Distance of every pixel to the nearest line of a family at ``angle`` (0 = +u)."""
    h, w = shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    s = -x * np.sin(angle) + y * np.cos(angle) + phase
    return np.abs((s % spacing) - spacing / 2)


def render(distance, *, width=0.8, noise=0.02, seed=0):
    rng = np.random.default_rng(seed)
    img = 0.15 + 0.7 * np.exp(-distance ** 2 / (2 * width ** 2)) + rng.normal(0, noise, distance.shape)
    return img.astype(np.float32)


def parallel_lines(shape=(160, 200), angle=0.3, spacing=9.0, seed=0):
    """Picture and (distance, orientation) families: one family of straight lines."""
    d = line_distance(shape, angle, spacing)
    return render(d, seed=seed), [(d, np.full(shape, angle % np.pi))]


def arcs(shape=(200, 200), center=(60.0, 50.0), spacing=9.0, seed=0):
    """Concentric circles around ``center`` (u, v): orientation perpendicular to the radius."""
    h, w = shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    r = np.hypot(x - center[0], y - center[1])
    d = np.abs((r % spacing) - spacing / 2)
    truth = np.mod(np.arctan2(y - center[1], x - center[0]) + np.pi / 2, np.pi)
    return render(d, seed=seed), [(d, truth)]


def crossings(shape=(200, 200), a1=0.3, a2=1.9, spacing=18.0, seed=0):
    """Two families of lines crossing; near a crossing either orientation is true."""
    d1 = line_distance(shape, a1, spacing)
    d2 = line_distance(shape, a2, spacing, phase=5.0)
    return render(np.minimum(d1, d2), seed=seed), [(d1, np.full(shape, a1 % np.pi)), (d2, np.full(shape, a2 % np.pi))]


def orientation_error(u, v, angles, families, reach=3.0):
    """Error of measured orientations at pixels (u, v) against the nearest family within
    ``reach`` pixels of its line (inf where none is that near)."""
    u = np.clip(np.rint(u).astype(int), 0, families[0][0].shape[1] - 1)
    v = np.clip(np.rint(v).astype(int), 0, families[0][0].shape[0] - 1)
    err = np.full(len(u), np.inf)
    for d, truth in families:
        e = np.where(d[v, u] <= reach, angle_error(angles, truth[v, u]), np.inf)
        err = np.minimum(err, e)
    return err


def single_view_capture(gray, mask=None, name="front", parting=None):
    """A one-view capture of a grey picture (identity camera; mask = everything)."""
    h, w = gray.shape
    cam = Camera(np.array([[100.0, 0, w / 2], [0, 100.0, h / 2], [0, 0, 1]]), np.zeros(0), np.eye(3),
                 np.array([0, 0, 500.0]), w, h)
    m = np.ones((h, w), bool) if mask is None else mask
    view = View(name, Image(gray[..., None].astype(np.float32), "sRGB", f"{name}.png"), cam, m)
    stroke = np.zeros((0, 2)) if parting is None else np.asarray(parting, np.float64)
    return Capture((view,), None, None, None, np.zeros((0, 3)), name, stroke)


@pytest.fixture(scope="session")
def synth():
    return types.SimpleNamespace(parallel_lines=parallel_lines, arcs=arcs, crossings=crossings,
                                 orientation_error=orientation_error, angle_error=angle_error,
                                 single_view_capture=single_view_capture, line_distance=line_distance,
                                 render=render)
