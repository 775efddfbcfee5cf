"""Strand colour against ground truth: CIE Delta E 2000 at matched points (contracts.md,
"Strand colour metrics")."""

from __future__ import annotations

import numpy as np

from ..types import Strands

__all__ = ["COLOUR_FORMAT", "linear_to_lab", "colour_metrics"]

#: Format of :func:`colour_metrics`' dict.
COLOUR_FORMAT = "hairgraph.eval.colour/1"


def linear_to_lab(rgb: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of linear RGB colours (..., 3): encoded to sRGB first, as
    :func:`skimage.color.rgb2lab` expects (it decodes sRGB to linear itself)."""
    from skimage.color import rgb2lab

    from .._imageio import linear_to_srgb

    srgb = linear_to_srgb(np.clip(np.asarray(rgb, np.float64), 0.0, 1.0))
    return rgb2lab(np.asarray(srgb, np.float64).reshape(-1, 1, 3)).reshape(np.shape(rgb))


def colour_metrics(pred: Strands, truth: Strands, *, radius: float = 3.0,
                   visible: np.ndarray | None = None) -> dict:
    """Delta E 2000 between the colours of predicted points and of their nearest true points.

    Parameters
    ----------
    pred, truth : Strands
        Both with colour (``point_colors``, else ``colors`` per strand); linear RGB.
    radius : float
        A predicted point is matched to its nearest true point when one lies within this
        many mm; unmatched points are not scored.
    visible : numpy.ndarray, optional
        (P,) bool over the predicted points (e.g. ``recover_colours``' ``seen``): scored
        again over these alone, as ``visible``.

    Returns
    -------
    dict
        ``format``, ``radius_mm``, ``points``, and ``all`` (and ``visible`` when given), each
        with ``matched`` (points scored), ``matched_share``, ``mean_delta_e``,
        ``median_delta_e``, ``p90_delta_e`` (None where nothing matched).

    Examples
    --------
    >>> import numpy as np
    >>> from hairgraph.nodes.types import Strands
    >>> pts = np.array([[0, 0, 0], [0, 1, 0]], np.float32)
    >>> a = Strands(pts, np.array([2], np.int32), np.zeros(1, np.int32), np.zeros(1, np.int32),
    ...             colors=np.array([[0.2, 0.1, 0.05]], np.float32))
    >>> colour_metrics(a, a)["all"]["mean_delta_e"]
    0.0
    """
    from scipy.spatial import cKDTree
    from skimage.color import deltaE_ciede2000

    pc = pred.colors_per_point()
    tc = truth.colors_per_point()
    if pc is None or tc is None:
        raise ValueError("both strand sets need colour (point_colors or colors)")
    P = np.asarray(pred.points, np.float64)
    dist, idx = cKDTree(np.asarray(truth.points, np.float64)).query(P, k=1, distance_upper_bound=radius)
    matched = np.isfinite(dist)
    de = np.full(len(P), np.nan)
    if matched.any():
        de[matched] = deltaE_ciede2000(linear_to_lab(pc[matched]), linear_to_lab(tc[idx[matched]]))
    out = {"format": COLOUR_FORMAT, "radius_mm": float(radius), "points": int(len(P)),
           "all": _stats(de, matched)}
    if visible is not None:
        v = np.asarray(visible, bool)
        out["visible"] = _stats(de[v], matched[v])
    return out


def _stats(de: np.ndarray, matched: np.ndarray) -> dict:
    n = int(matched.sum())
    if n == 0:
        return {"matched": 0, "matched_share": 0.0, "mean_delta_e": None, "median_delta_e": None,
                "p90_delta_e": None}
    d = de[matched]
    return {"matched": n, "matched_share": float(n / max(len(matched), 1)), "mean_delta_e": float(np.mean(d)),
            "median_delta_e": float(np.median(d)), "p90_delta_e": float(np.percentile(d, 90))}
