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


def _columns(strands_per_column: np.ndarray) -> Strands:
    """Vertical strands on the 2 mm voxel columns of :func:`_box_grid`'s box: column (i, k)
    (1-based grid indices) holds ``strands_per_column[i - 1, k - 1]`` strands, each with
    exactly two sample points in every voxel of the box it crosses (y = 2 j +- 0.5 mm)."""
    roots, offsets = [], []
    for (i, k), n in np.ndenumerate(strands_per_column):
        for s in range(int(n)):  # copies 0.3 mm apart: the same voxels
            roots.append((2.0 * (i + 1) + 0.3 * s, 18.5, 2.0 * (k + 1)))
    roots = np.asarray(roots, np.float64)
    t = np.arange(19.0)  # 18.5 down to 0.5 mm: voxels j = 9 .. 1, the tip (not sampled) below
    pts = roots[:, None, :] - t[None, :, None] * np.array([0, 1.0, 0])
    S = len(roots)
    return Strands(pts.reshape(-1, 3).astype(np.float32), np.full(S, 19, np.int32), np.arange(S, dtype=np.int32),
                   np.ones(S, np.int32))


def _box_grid():
    """A 2 mm VoxelGrid (origin 0) whose hair voxels are the box i, k in 1..12, j in 1..9: on the
    metrics' region grid (10 mm margin) it covers whole 3^3 blocks, 4 x 3 x 4 of them."""
    from hairgraph.nodes.types import VOXEL_HAIR, VoxelGrid
    labels = np.zeros((14, 11, 14), np.uint8)
    labels[1:13, 1:10, 1:13] = VOXEL_HAIR
    return VoxelGrid(np.zeros(3), 2.0, labels, np.zeros((14, 11, 14, 3), np.float32), np.zeros(3))


def test_density_std_over_mean_at_2mm_and_6mm_is_exact():
    grid = _box_grid()
    i, k = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
    black = (i + k) % 2 == 0  # a checkerboard of voxel columns
    uniform = _columns(np.ones((12, 12), int))
    clumped = _columns(np.where(black, 2, 0))  # 4 / 0 points per voxel: std / mean 1
    truth = _columns(np.where(black, 3, 1))  # 6 / 2 points per voxel: std / mean 0.5
    m = strand_metrics(clumped, truth, grid=grid)
    de = m["density"]
    assert m["format"] == "hairgraph.eval/2"
    assert [sc["voxel_mm"] for sc in de["scales"]] == [2.0, 6.0] and [sc["block"] for sc in de["scales"]] == [1, 3]
    fine, coarse = de["scales"]
    assert fine["pred_cv"] == pytest.approx(1.0) and fine["truth_cv"] == pytest.approx(0.5)
    assert fine["ratio"] == pytest.approx(2.0)
    # a 3 x 3 block of columns holds 5 or 4 black ones (alternating): the clumping averages away
    assert coarse["pred_cv"] == pytest.approx(6 / 54) and coarse["truth_cv"] == pytest.approx(6 / 108)
    assert coarse["ratio"] == pytest.approx(2.0)
    # the /1 keys stay the 6 mm figure
    assert (de["voxel_mm"], de["pred_cv"], de["truth_cv"]) == (6.0, coarse["pred_cv"], coarse["truth_cv"])
    assert de["pred_interior_cv"] == coarse["pred_interior_cv"]
    even = strand_metrics(uniform, truth, grid=grid)["density"]["scales"]
    assert even[0]["pred_cv"] == pytest.approx(0.0, abs=1e-12) and even[1]["pred_cv"] == pytest.approx(0.0, abs=1e-12)
    assert even[0]["ratio"] == pytest.approx(0.0, abs=1e-12)
    same = strand_metrics(uniform, uniform, grid=grid)["density"]["scales"][0]
    assert same["truth_cv"] == pytest.approx(0.0, abs=1e-12) and same["ratio"] is None  # 0 / 0: undefined


def test_density_scales_are_configurable_and_tabled():
    from hairgraph.nodes.eval import metrics_table, suite_table
    grid = _box_grid()
    i, k = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
    clumped = _columns(np.where((i + k) % 2 == 0, 2, 0))
    truth = _columns(np.where((i + k) % 2 == 0, 3, 1))
    m = strand_metrics(clumped, truth, grid=grid, density_scales=(1, 2))
    assert [sc["block"] for sc in m["density"]["scales"]] == [1, 2, 3]  # density_block always among them
    m = strand_metrics(clumped, truth, grid=grid)
    text = metrics_table(m)
    assert "density std/mean (2 mm voxels" in text and "ratio 2.000" in text and "(6 mm voxels" in text
    row = suite_table({"checkers": m}).splitlines()[2]
    assert "1.000 / 0.500 (2.000)" in row and "0.111 / 0.056" in row
