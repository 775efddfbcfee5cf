"""The capture family's nodes."""

from __future__ import annotations

from typing import Literal, NamedTuple

from hairgraph import Context, Files, Folder, node

from ..types import Capture, Mesh, Polyline3D
from ._load import load_capture
from ._write import capture_files


class CaptureOutputs(NamedTuple):
    capture: Capture
    head: Mesh
    scalp_boundary: Polyline3D


@node("capture.load", version=1)
def load(*, path: Folder, clean: bool = True, ctx: Context) -> CaptureOutputs:
    """Read a capture folder (``capture.json``, format ``hairgraph.capture/1``).

    Parameters
    ----------
    path : Folder
        The capture folder. Every path in its manifest is relative to it and may not leave
        it (no absolute paths, no ``..``, no symbolic links pointing outside).
    clean : bool
        Repair the head and shell meshes (merge, deduplicate, orient outward, close small
        holes).

    Returns
    -------
    CaptureOutputs
        ``capture``: views (images, cameras, masks, 2D landmarks), head, shell or traces,
        parting and 3D landmarks, in mm and Y up; ``head``: the head mesh;
        ``scalp_boundary``: the closed loop around the follicle region.

    Notes
    -----
    Paper §2 (inputs: head and hair-shape models, follicle region, five photographs,
    landmarks, parting stroke). Units are converted to mm and Z-up captures turned Y-up,
    cameras with them; views given as K plus 2D landmarks get their pose by PnP. Every
    problem is an error naming the file and the field (``views[2].camera.R``).

    Examples
    --------
    >>> out = load(path="captures/anna")  # doctest: +SKIP
    >>> [v.name for v in out.capture.views]  # doctest: +SKIP
    ['front', 'left', 'right', 'back', 'top']
    """
    capture = load_capture(path, clean=clean, ctx=ctx)
    ctx.log.info("%s: %d views, head %d vertices", path, len(capture.views), len(capture.head.vertices))
    return unpack(capture)


@node("capture.unpack", version=1)
def unpack(capture: Capture) -> CaptureOutputs:
    """The parts of a capture made in the graph (e.g. by ``synthetic.capture``), as
    ``capture.load`` gives them for a capture folder.

    Parameters
    ----------
    capture : Capture
        Any capture.

    Returns
    -------
    CaptureOutputs
        ``capture`` (the same value, so its cache hash passes through), ``head`` and
        ``scalp_boundary``, so that a pipeline written against ``capture.load`` runs unchanged.

    Notes
    -----
    Paper §2: the head model and the traced follicle region are inputs of the method.

    Examples
    --------
    >>> out = unpack(capture)  # doctest: +SKIP
    >>> out.head is capture.head  # doctest: +SKIP
    True
    """
    return CaptureOutputs(capture, capture.head, Polyline3D(capture.scalp_boundary, closed=True))


@node("capture.write", version=1)
def write(capture: Capture, *, image_format: Literal["png", "tif", "exr"] = "png",
          mesh_format: Literal["obj", "ply", "off", "stl"] = "obj") -> Files:
    """Write a capture as a capture folder (``capture.json`` and its files, mm, Y up).

    Parameters
    ----------
    capture : Capture
        The capture to write (e.g. a synthetic one).
    image_format : {"png", "tif", "exr"}
        Photographs: 8-bit PNG, 16-bit TIFF or float EXR (linear images always go to EXR).
    mesh_format : {"obj", "ply", "off", "stl"}
        Format of the head and shell meshes.

    Returns
    -------
    Files
        The folder's files, written by the engine into the output folder; ``capture.load``
        reads them back to the same capture.

    Notes
    -----
    The inverse of ``capture.load`` (contracts.md, "Capture folder").

    Examples
    --------
    >>> files = write(capture, image_format="exr")  # doctest: +SKIP
    """
    return capture_files(capture, image_format=image_format, mesh_format=mesh_format)
