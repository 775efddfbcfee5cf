"""strand_metrics on hand-built cases whose answers are known exactly."""

from __future__ import annotations

import numpy as np
import pytest

from hairgraph.nodes.types import Strands
from hairgraph.nodes.eval import DEFAULT_THRESHOLDS, sample_strands, strand_metrics

from meshes import uv_sphere


def lines(n_x: int = 6, n_z: int = 5, length: float = 60.0, spacing: float = 10.0, shift=(0.0, 0.0, 0.0),
          reverse: bool = False, points: int = 31) -> Strands:
    """Parallel vertical strands (root at the top, growing down -Y) on a grid ``spacing`` apart:
    farther apart than any threshold, so each strand can only match its own twin."""
    xs, zs = np.meshgrid(np.arange(n_x) * spacing, np.arange(n_z) * spacing, indexing="ij")
    roots = np.c_[xs.ravel(), np.full(xs.size, 100.0), zs.ravel()] + np.asarray(shift)
    t = np.linspace(0.0, length, points)
    pts = roots[:, None, :] - t[None, :, None] * np.array([0, 1.0, 0])
    if reverse:
        pts = pts[:, ::-1]
    S = len(roots)
    return Strands(pts.reshape(-1, 3).astype(np.float32), np.full(S, points, np.int32),
                   np.arange(S, dtype=np.int32), np.ones(S, np.int32))


def _backends():
    from hairgraph.nodes import _opencl
    return ["numpy", "opencl"] if _opencl.available() else ["numpy"]


BACKENDS = _backends()


def values(m: dict, variant: str, key: str) -> list[float]:
    return [r[variant][key] for r in m["thresholds"]]


def test_sampling_is_every_vertex_but_the_tip_at_the_segment_length():
    s = sample_strands(lines(n_x=2, n_z=1, length=60.0), 1.0)
    assert len(s) == 2 * 60  # 61 points per strand after resampling, tips dropped
    np.testing.assert_allclose(s.directions, np.tile([0, -1.0, 0], (120, 1)), atol=1e-6)
    assert s.strand.tolist() == [0] * 60 + [1] * 60
    half = sample_strands(lines(n_x=1, n_z=1, length=60.0), 2.0)
    assert len(half) == 30


@pytest.mark.parametrize("backend", BACKENDS)
def test_identical_sets_score_one(backend):
    m = strand_metrics(lines(), lines(), backend=backend)
    for variant in ("signed", "unsigned"):
        for key in ("precision", "recall", "f1", "consistency"):
            assert values(m, variant, key) == [1.0] * 4
    assert [(r["distance_mm"], r["angle_deg"]) for r in m["thresholds"]] == list(DEFAULT_THRESHOLDS)
    assert m["surface_orientation"]["signed"]["median_deg"] == pytest.approx(0.0, abs=1e-3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_3mm_shift_fails_at_2mm_and_passes_at_4mm(backend):
    m = strand_metrics(lines(shift=(3.0, 0, 0)), lines(), backend=backend)
    for variant in ("signed", "unsigned"):
        for key in ("precision", "recall", "f1"):
            got = values(m, variant, key)
            assert got[0] == 0.0, (variant, key, got)
            assert got[2] == 1.0 and got[3] == 1.0, (variant, key, got)


@pytest.mark.parametrize("backend", BACKENDS)
def test_reversed_strands_score_zero_signed_and_one_unsigned(backend):
    m = strand_metrics(lines(reverse=True), lines(), backend=backend)
    for key in ("precision", "recall", "f1"):
        assert values(m, "signed", key) == [0.0] * 4  # even at 90 deg: reversed is 180 deg off
        assert values(m, "unsigned", key) == [1.0] * 4
    assert values(m, "signed", "consistency") == [None] * 4  # nothing matched, nothing to share
    so = m["surface_orientation"]
    assert so["signed"]["median_deg"] == pytest.approx(180.0, abs=1e-3)
    assert so["unsigned"]["median_deg"] == pytest.approx(0.0, abs=1e-3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_subsets_give_the_expected_precision_and_recall(backend):
    truth = lines(n_x=6, n_z=5)  # 30 strands of equal length
    keep = np.arange(30) < 12  # the first 12 strands
    o = truth.offsets
    pts = np.concatenate([truth.points[o[i]:o[i + 1]] for i in np.flatnonzero(keep)])
    pred = Strands(pts, truth.counts[keep], truth.follicle_ids[keep], truth.layers[keep])
    m = strand_metrics(pred, truth, backend=backend)
    assert values(m, "signed", "precision") == [1.0] * 4
    assert values(m, "signed", "recall") == pytest.approx([12 / 30] * 4)
    assert values(m, "unsigned", "f1") == pytest.approx([2 * 0.4 / 1.4] * 4)
    # and the other way round
    m = strand_metrics(truth, pred, backend=backend)
    assert values(m, "signed", "precision") == pytest.approx([0.4] * 4)
    assert values(m, "signed", "recall") == [1.0] * 4


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_strand_split_in_two_halves_its_consistency(backend):
    truth = lines(n_x=3, n_z=1, points=61)
    o = truth.offsets
    parts, counts = [], []
    for i in range(len(truth)):
        s = truth.points[o[i]:o[i + 1]]
        parts += [s[:31], s[30:]]  # two predicted strands of 30 mm each
        counts += [31, 31]
    pred = Strands(np.concatenate(parts), np.array(counts, np.int32), np.zeros(6, np.int32), np.zeros(6, np.int32))
    m = strand_metrics(pred, truth, backend=backend)
    assert values(m, "signed", "precision") == [1.0] * 4
    assert values(m, "signed", "recall") == [1.0] * 4
    cons = values(m, "signed", "consistency")
    assert cons == pytest.approx([31 / 60] * 4, abs=1.5 / 60)  # the boundary point goes either way


def test_angle_thresholds_separate_tilted_strands():
    truth = lines(n_x=1, n_z=1, length=40.0)
    root = truth.points[0].astype(np.float64)
    d = np.array([np.sin(np.radians(25.0)), -np.cos(np.radians(25.0)), 0.0])
    pts = root + np.linspace(0, 8.0, 9)[:, None] * d
    pred = Strands(pts.astype(np.float32), np.array([9], np.int32), np.zeros(1, np.int32), np.zeros(1, np.int32))
    m = strand_metrics(pred, truth, region_metrics=False)
    # every predicted point lies within 8 sin 25 = 3.4 mm of the truth; 25 deg off
    p = values(m, "signed", "precision")
    assert p[0] < 1.0  # 20 deg rejects
    assert p[2] == 1.0 and p[3] == 1.0  # 40 and 90 deg accept all (within 4 mm)


def test_region_metrics_with_head_and_shell():
    truth = lines()
    # the head lies inside the block of strands (some points in it), the shell clips the strands' ends
    # (some points outside it)
    head = uv_sphere(20.0, rings=23, segments=48, center=(25.0, 40.0, 20.0))
    shell = uv_sphere(45.0, rings=23, segments=48, center=(25.0, 70.0, 20.0))
    m = strand_metrics(truth, truth, head=head, shell=shell)
    ps = sample_strands(truth, 1.0).positions
    in_head = np.linalg.norm(ps - [25, 40, 20], axis=1) < 20
    out_shell = np.linalg.norm(ps - [25, 70, 20], axis=1) > 45
    assert m["inside_head"]["points"] == pytest.approx(in_head.sum(), abs=0.02 * len(ps))
    assert m["outside_shell"]["points"] == pytest.approx(out_shell.sum(), abs=0.02 * len(ps))
    assert m["density"]["region"] == "shell"
    assert 0 < m["coverage"]["pred"] <= 1 and m["coverage"]["pred"] == m["coverage"]["truth"]
    none = strand_metrics(truth, truth)
    assert none["inside_head"] is None and none["outside_shell"] is None


def test_density_uniformity_prefers_even_filling():
    rng = np.random.default_rng(0)
    box = 40.0

    def vertical(roots):
        t = np.linspace(0, box, 41)
        pts = roots[:, None, :] - t[None, :, None] * np.array([0, 1.0, 0])
        S = len(roots)
        return Strands(pts.reshape(-1, 3).astype(np.float32), np.full(S, 41, np.int32), np.arange(S, dtype=np.int32),
                       np.ones(S, np.int32))

    even = vertical(np.c_[rng.uniform(0, box, 2000), np.full(2000, box), rng.uniform(0, box, 2000)])
    lumpy_xz = np.r_[rng.uniform(0, box, (200, 2)), rng.normal(box / 2, 3, (1800, 2)).clip(0, box)]
    lumpy = vertical(np.c_[lumpy_xz[:, 0], np.full(2000, box), lumpy_xz[:, 1]])
    m_even = strand_metrics(even, even)
    m_lumpy = strand_metrics(lumpy, even)
    assert m_even["density"]["pred_cv"] < 0.5 * m_lumpy["density"]["pred_cv"]
    assert m_lumpy["coverage"]["pred"] < m_even["coverage"]["pred"]


def test_empty_prediction_is_zero_recall_and_undefined_precision():
    truth = lines(n_x=2, n_z=2)
    empty = Strands(np.zeros((0, 3), np.float32), np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0, np.int32))
    m = strand_metrics(empty, truth)
    assert values(m, "signed", "precision") == [None] * 4
    assert values(m, "signed", "recall") == [0.0] * 4


def test_numpy_and_opencl_matching_agree_on_random_hair():
    from hairgraph.nodes import _opencl
    from hairgraph.nodes.eval import match_samples

    if not _opencl.available():
        pytest.skip("no OpenCL device")
    rng = np.random.default_rng(7)

    def random_hair(n):
        counts = rng.integers(5, 40, n)
        roots = rng.uniform(-15, 15, (n, 3))
        steps = rng.normal(size=(int(counts.sum()), 3)) * 0.6 + np.array([0, -1.0, 0])
        start = np.repeat(np.cumsum(counts) - counts, counts)
        pts = np.cumsum(steps, axis=0)
        pts = pts - pts[start] + np.repeat(roots, counts, axis=0)
        return Strands(pts.astype(np.float32), counts.astype(np.int32), np.arange(n, dtype=np.int32),
                       np.ones(n, np.int32))

    pred, truth = sample_strands(random_hair(300)), sample_strands(random_hair(250))
    thresholds = DEFAULT_THRESHOLDS + ((1.0, 10.0),)
    a = match_samples(pred, truth, thresholds, backend="numpy")
    b = match_samples(pred, truth, thresholds, backend="opencl")
    assert 0.05 < a["matched"].mean() < 0.95  # a mix of matched and unmatched points
    agree = a["matched"] == b["matched"]
    assert agree.mean() > 0.9999, agree.mean()  # float32 rounding at a boundary at most
    both = a["matched"] & b["matched"]
    assert (a["strand"][both] == b["strand"][both]).mean() > 0.999
    finite = np.isfinite(a["nearest_distance"])
    np.testing.assert_array_equal(finite, np.isfinite(b["nearest_distance"]))
    np.testing.assert_allclose(a["nearest_distance"][finite], b["nearest_distance"][finite], atol=1e-4)
    np.testing.assert_allclose(a["nearest_cos"][finite], b["nearest_cos"][finite], atol=1e-5)


def test_inside_solid_agrees_with_the_exact_test():
    from hairgraph.nodes.eval._metrics import hair_region_grid, inside_solid
    from hairgraph.nodes.voxels import inside_mesh

    rng = np.random.default_rng(2)
    head = uv_sphere(30.0, rings=31, segments=64)
    pts = rng.uniform(-45, 45, (20000, 3))
    region = hair_region_grid(pts, edge=2.0, head=head)
    fast = inside_solid(head, region.head, region, pts)
    exact = inside_mesh(head, pts)
    assert 0.1 < exact.mean() < 0.9
    np.testing.assert_array_equal(fast, exact)
    far = np.array([[500.0, 0, 0], [0, 0, 0]])  # off the grid and in the middle
    assert inside_solid(head, region.head, region, far).tolist() == [False, True]
