"""Root-to-tip colour in USD: per-point colour written as a vertex primvars:displayColor and
read back; per-strand colour stays uniform."""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from hairgraph.nodes.usd import export_groom, read_strands, validate



def coloured(strands):
    rng = np.random.default_rng(5)
    return strands.with_point_colors(rng.random((len(strands.points), 3)).astype(np.float32))


def display_color(folder):
    """The strands' displayColor: (interpolation, number of values)."""
    stage = Usd.Stage.Open(str(folder / "groom.usda"))
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Groom/Strands")).GetPrimvar("displayColor")
    return pv.GetInterpolation(), len(pv.Get())


def test_point_colours_are_vertex_display_colour_and_read_back(tmp_path, groom):
    strands = coloured(groom.make_strands())
    files = export_groom(strands, groom.make_head(), groom.make_follicles(strands))
    validate(files)
    folder = groom.write(files, tmp_path)
    assert display_color(folder) == (UsdGeom.Tokens.vertex, len(strands.points))
    back = read_strands(folder / "groom.usda")
    np.testing.assert_array_equal(back.point_colors, strands.point_colors)
    np.testing.assert_allclose(back.colors, strands.colors, rtol=1e-5, atol=1e-6)


def test_per_strand_colour_stays_uniform(tmp_path, groom):
    strands = groom.make_strands()
    folder = groom.write(export_groom(strands, groom.make_head(), groom.make_follicles(strands)), tmp_path)
    assert display_color(folder) == (UsdGeom.Tokens.uniform, len(strands))
    back = read_strands(folder / "groom.usda")
    assert back.point_colors is None
    np.testing.assert_array_equal(back.colors, strands.colors)


def test_resampled_export_resamples_the_colours(tmp_path, groom):
    # a colour ramp root to tip on every strand stays a ramp at the resampled points
    strands = groom.make_strands()
    t = np.concatenate([np.linspace(0.0, 1.0, c) for c in strands.counts])
    ramp = np.stack([t, 1.0 - t, np.full_like(t, 0.5)], axis=1).astype(np.float32)
    strands = strands.with_point_colors(ramp)
    folder = groom.write(export_groom(strands, groom.make_head(), groom.make_follicles(strands), curve_type="cubic",
                                resample_to=12), tmp_path)
    back = read_strands(folder / "groom.usda")
    assert back.point_colors.shape == (12 * len(strands), 3)
    pc = back.point_colors.reshape(len(strands), 12, 3)
    np.testing.assert_allclose(pc[:, 0], [[0.0, 1.0, 0.5]] * len(strands), atol=1e-6)
    np.testing.assert_allclose(pc[:, -1], [[1.0, 0.0, 0.5]] * len(strands), atol=1e-6)
    assert np.all(np.diff(pc[..., 0], axis=1) >= -1e-6)
