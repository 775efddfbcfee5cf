"""A capture of photographs completed with parts found in them (issue 16)."""

from __future__ import annotations

import dataclasses

import numpy as np

from hairgraph import NodeError

from ..types import Capture, Mesh, Polyline3D, SurfaceRegion

__all__ = ["complete_capture", "region_boundary", "parting_stroke", "views_only"]


def region_boundary(region: SurfaceRegion) -> np.ndarray:
    """The outer boundary of a region of faces as a closed 3D loop (B, 3): the longest of its
    boundary loops (holes inside it, such as a bald crown, are the shorter ones).

    Raises ValueError when the region has no boundary (no faces, or the whole closed mesh)."""
    from ..mesh import boundary_loops

    faces = np.asarray(region.mesh.faces)[np.asarray(region.faces, bool)]
    loops = boundary_loops(faces)
    if not loops:
        raise ValueError("the region has no boundary (no faces, or all of a closed mesh)")
    v = np.asarray(region.mesh.vertices, np.float64)

    def length(loop):
        p = v[loop]
        return float(np.linalg.norm(p - np.roll(p, 1, axis=0), axis=1).sum())

    return v[max(loops, key=length)]


def parting_stroke(capture: Capture, parting: np.ndarray) -> tuple[str, np.ndarray]:
    """The 3D parting as a stroke in the view that looks down on it most squarely: (view
    name, (P, 2) pixels), its points in front of that camera and inside its frame."""
    pts = np.asarray(parting, np.float64).reshape(-1, 3)
    if len(pts) < 2:
        raise ValueError("the parting has fewer than two points")
    best = None
    for view in capture.views:
        cam = view.camera
        forward = np.asarray(cam.R, np.float64)[2]  # the camera's +z in world coordinates
        z = cam.to_camera(pts)[:, 2]
        uv = cam.project(pts)
        ok = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= cam.width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= cam.height - 1)
        if ok.sum() < 2:
            continue
        score = (-forward[1], ok.mean())  # looking down (-Y) first, then how much of it is in frame
        if best is None or score > best[0]:
            best = (score, view.name, uv[ok])
    if best is None:
        raise ValueError("no view sees two points of the parting")
    return best[1], best[2]


def complete_capture(capture: Capture, *, head: Mesh | None = None, shell: Mesh | None = None,
                     scalp: SurfaceRegion | None = None, parting: Polyline3D | None = None
                     ) -> tuple[Capture, list[str]]:
    """The capture with each part it lacks taken from the given ones (the capture's own win);
    returns it and the names of the parts filled in."""
    filled = []
    changes = {}
    if capture.head is None:
        if head is None:
            raise NodeError("the capture has no head_mesh and none is given", input="head")
        changes["head"] = head
        filled.append("head_mesh")
    if capture.shell is None and not capture.traces:
        if shell is None:
            raise NodeError("the capture has no hair_shell or hair_traces and no shell is given", input="shell")
        changes["shell"] = shell
        filled.append("hair_shell")
    if len(capture.scalp_boundary) < 3:
        if scalp is None:
            raise NodeError("the capture has no scalp_boundary and no scalp region is given", input="scalp")
        try:
            changes["scalp_boundary"] = region_boundary(scalp)
        except ValueError as e:
            raise NodeError(f"the scalp region gives no boundary: {e}", input="scalp") from None
        filled.append("scalp_boundary")
    if not capture.parting_view:
        if parting is None:
            raise NodeError("the capture has no parting and none is given", input="parting")
        try:
            view, stroke = parting_stroke(capture, parting.points)
        except ValueError as e:
            raise NodeError(str(e), input="parting") from None
        changes["parting_view"], changes["parting_stroke"] = view, stroke
        filled.append("parting")
    return (dataclasses.replace(capture, **changes) if changes else capture), filled


def views_only(capture: Capture) -> Capture:
    """The capture's views (photographs, masks, head masks, cameras, 2D landmarks) and 3D
    landmarks, without its head mesh, shell or traces, scalp boundary and parting."""
    return dataclasses.replace(capture, head=None, shell=None, traces=None, scalp_boundary=np.zeros((0, 3)),
                               parting_view="", parting_stroke=np.zeros((0, 2)))
