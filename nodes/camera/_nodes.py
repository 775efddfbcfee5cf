"""The camera family's nodes."""

from __future__ import annotations

import dataclasses
from typing import Annotated, NamedTuple

import numpy as np

from hairgraph import Context, NodeError, Range, node

from ..types import Capture
from ._pnp import solve_pnp as _solve


class PnPOutputs(NamedTuple):
    capture: Capture
    errors: dict


@node("camera.solve_pnp", version=1)
def solve_pnp(capture: Capture, *, ransac: bool = False,
              ransac_threshold: Annotated[float, Range(0, None, exclusive_min=True)] = 8.0,
              ctx: Context) -> PnPOutputs:
    """Solve every landmarked view's pose (R, t) from its 2D landmarks and the 3D ones.

    Parameters
    ----------
    capture : Capture
        A capture whose views carry 2D ``landmarks`` (name -> pixel) and whose
        ``landmarks`` hold the same names in 3D (mm). Each view's K and distortion are kept.
    ransac : bool
        Reject outlier landmarks with RANSAC before refining.
    ransac_threshold : float
        RANSAC inlier threshold (px).

    Returns
    -------
    PnPOutputs
        ``capture``: the capture with the solved cameras (views without 2D landmarks are
        unchanged); ``errors``: view name -> RMS reprojection error in pixels.

    Notes
    -----
    Paper §2 (camera calibration of the five views); OpenCV solvePnP, see
    :func:`hairgraph.nodes.camera.solve_pnp`.

    Examples
    --------
    >>> out = solve_pnp(capture)  # doctest: +SKIP
    >>> out.errors["front"] < 1.0  # doctest: +SKIP
    True
    """
    views, errors = [], {}
    landmarked = [v for v in capture.views if v.landmarks]
    if not landmarked:
        raise NodeError("no view has 2D landmarks to solve a camera from", input="capture")
    for i, view in enumerate(capture.views):
        if not view.landmarks:
            views.append(view)
            continue
        names = [n for n in sorted(view.landmarks) if n in capture.landmarks]
        missing = sorted(set(view.landmarks) - set(capture.landmarks))
        if missing:
            ctx.log.info("view %s: landmarks %s have no 3D position, ignored", view.name, missing)
        X = np.array([capture.landmarks[n] for n in names], np.float64).reshape(-1, 3)
        x = np.array([view.landmarks[n] for n in names], np.float64).reshape(-1, 2)
        cam = view.camera
        camera, rms = _solve(cam.K, cam.dist, X, x, cam.width, cam.height, ransac=ransac,
                             ransac_threshold=ransac_threshold, where=f"view {view.name!r} (views[{i}]): ")
        views.append(dataclasses.replace(view, camera=camera))
        errors[view.name] = rms
        ctx.progress(i + 1, len(capture.views), view.name)
    return PnPOutputs(dataclasses.replace(capture, views=tuple(views)), errors)
