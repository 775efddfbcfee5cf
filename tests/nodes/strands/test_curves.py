"""strands.resample and strands.smooth."""

import numpy as np
import pytest

from hairgraph import NodeError
from hairgraph.nodes.strands import resample, smooth
from hairgraph.nodes.types import Strands


def _helices(n=5, pts=50, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 4 * np.pi, pts)
    lines = []
    for i in range(n):
        line = np.stack([10 * np.cos(t) + i, 10 * np.sin(t), 3 * t], axis=1)
        lines.append(line + noise * rng.standard_normal(line.shape))
    counts = np.full(n, pts, np.int32)
    widths = np.tile(np.linspace(0.1, 0.02, pts), n).astype(np.float32)
    return Strands(np.concatenate(lines).astype(np.float32), counts, np.arange(10, 10 + n, dtype=np.int32),
                   np.arange(1, n + 1, dtype=np.int32), widths=widths,
                   colors=np.full((n, 3), 0.2, np.float32)), t


def _length(s, i):
    return np.linalg.norm(np.diff(s.strand(i), axis=0), axis=1).sum()


def test_resample_segment_length_keeps_ends_and_attributes():
    s, _ = _helices()
    r = resample(s, segment_length=0.5)
    for i in range(len(s)):
        seg = np.linalg.norm(np.diff(r.strand(i), axis=0), axis=1)
        assert abs(seg.mean() - 0.5) < 0.02
        assert seg.std() < 0.02
        np.testing.assert_allclose(r.strand(i)[[0, -1]], s.strand(i)[[0, -1]], atol=1e-4)
        assert abs(_length(r, i) - _length(s, i)) < 0.01 * _length(s, i)
    np.testing.assert_array_equal(r.follicle_ids, s.follicle_ids)
    np.testing.assert_array_equal(r.layers, s.layers)
    np.testing.assert_array_equal(r.colors, s.colors)
    assert len(r.widths) == len(r.points)
    assert r.widths[r.offsets[:-1]].min() > 0.099 and r.widths[r.offsets[1:] - 1].max() < 0.021


def test_resample_count():
    s, _ = _helices()
    r = resample(s, count=12)
    assert r.counts.tolist() == [12] * len(s)
    with pytest.raises(NodeError):
        resample(s, segment_length=None, count=None)


def test_resample_points_lie_on_the_polyline():
    line = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0]], np.float32)
    s = Strands(line, np.array([3], np.int32), np.array([0], np.int32), np.array([1], np.int32))
    r = resample(s, segment_length=1.0)
    assert r.counts.tolist() == [8]
    p = r.points
    on_first = (np.abs(p[:, 1]) < 1e-5) & (p[:, 0] <= 4 + 1e-5)
    on_second = (np.abs(p[:, 0] - 4) < 1e-5) & (p[:, 1] <= 3 + 1e-5)
    assert np.all(on_first | on_second)


def test_smooth_reduces_noise_without_shrinking():
    clean, t = _helices()
    noisy, _ = _helices(noise=0.3)
    sm = smooth(noisy, iterations=10)
    err_before = np.linalg.norm(noisy.points - clean.points, axis=1)[1:-1].mean()
    err_after = np.linalg.norm(sm.points - clean.points, axis=1)[1:-1].mean()
    assert err_after < 0.6 * err_before
    radius = np.linalg.norm(sm.points[:, :2] - np.repeat(np.arange(5), 50)[:, None] * [1, 0], axis=1)
    assert abs(np.median(radius) - 10) < 0.2  # Taubin keeps the helix radius
    roots, tips = sm.offsets[:-1], sm.offsets[1:] - 1
    np.testing.assert_array_equal(sm.points[roots], noisy.points[roots])
    np.testing.assert_array_equal(sm.points[tips], noisy.points[tips])
    np.testing.assert_array_equal(sm.follicle_ids, noisy.follicle_ids)
    np.testing.assert_array_equal(sm.layers, noisy.layers)


def test_resampling_beyond_the_memory_budget_is_refused_before_allocating(monkeypatch):
    from hairgraph import NodeError

    s = Strands(np.array([[0, 0, 0], [0, 300, 0]], np.float32), np.array([2], np.int32),
                np.array([0], np.int32), np.array([1], np.int32))
    monkeypatch.setenv("HAIRGRAPH_MEMORY_LIMIT", "64M")
    with pytest.raises(NodeError) as e:
        resample(s, segment_length=1e-6)  # 3e8 points
    assert e.value.input == "segment_length" and "memory budget" in str(e.value)
    with pytest.raises(NodeError) as e:
        resample(s, count=10**8)
    assert e.value.input == "count"
    assert resample(s, segment_length=1.0).counts.tolist() == [301]  # within the budget


def _smooth_per_point(strands, iterations, strength):
    """Taubin smoothing written point by point: each interior point from its two
    neighbours' previous values (Jacobi), roots and tips fixed."""
    p = strands.points.astype(np.float64)
    for _ in range(iterations):
        for factor in (strength, -(strength + 0.03)):
            prev = p.copy()
            start = 0
            for c in strands.counts:
                for i in range(start + 1, start + c - 1):
                    p[i] = prev[i] + factor * (0.5 * (prev[i - 1] + prev[i + 1]) - prev[i])
                start += c
    return p.astype(np.float32)


def test_smooth_equals_the_per_point_update_bit_for_bit():
    """The whole-array slices give every strand (one, two or many points, any order) the
    same numbers as the update written point by point."""
    rng = np.random.default_rng(3)
    counts = np.array([1, 2, 3, 7, 1, 40, 2, 15], np.int32)
    s = Strands(rng.normal(size=(counts.sum(), 3)).astype(np.float32), counts,
                np.arange(len(counts), dtype=np.int32), np.ones(len(counts), np.int32))
    out = smooth(s, iterations=4, strength=0.6)
    np.testing.assert_array_equal(out.points, _smooth_per_point(s, 4, 0.6))
    ends = np.concatenate([s.offsets[:-1], s.offsets[1:] - 1])
    np.testing.assert_array_equal(out.points[ends], s.points[ends])
    assert not np.array_equal(out.points, s.points)


def test_resample_and_smooth_carry_point_colours():
    s, _ = _helices()
    t = np.concatenate([np.linspace(0.0, 1.0, c) for c in s.counts])
    s = s.with_point_colors(np.stack([t, 1 - t, 0.5 + 0 * t], axis=1))
    r = resample(s, segment_length=2.0)
    assert r.point_colors.shape == (len(r.points), 3)
    first, last = r.offsets[:-1], r.offsets[1:] - 1
    np.testing.assert_allclose(r.point_colors[first], [[0, 1, 0.5]] * len(s), atol=1e-6)
    np.testing.assert_allclose(r.point_colors[last], [[1, 0, 0.5]] * len(s), atol=1e-6)
    np.testing.assert_allclose(r.colors, r.point_colors.reshape(len(s), -1, 3).mean(axis=1) if
                               len(set(r.counts)) == 1 else r.colors, rtol=0.02)
    m = smooth(s, iterations=2)
    assert m.point_colors is s.point_colors
