"""The capture family's nodes."""

from __future__ import annotations

import dataclasses

from typing import Literal, NamedTuple

from hairgraph import Context, Files, Folder, node

from ..types import Capture, Mesh, Polyline3D, SurfaceRegion
from ._complete import complete_capture, views_only
from ._load import load_capture, require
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
    problem is an error naming the file and the field (``views[2].camera.R``). A capture
    without a ``head_mesh`` or ``scalp_boundary`` (photographs alone, issue 16) is an error
    naming the missing field, since this node's ``head`` and ``scalp_boundary`` outputs are
    them: read such a capture with ``capture.read``.

    Examples
    --------
    >>> out = load(path="captures/anna")  # doctest: +SKIP
    >>> [v.name for v in out.capture.views]  # doctest: +SKIP
    ['front', 'left', 'right', 'back', 'top']
    """
    capture = load_capture(path, clean=clean, ctx=ctx)
    _parts(capture, "path", "capture.load")
    ctx.log.info("%s: %d views, head %d vertices", path, len(capture.views), len(capture.head.vertices))
    return unpack(capture)


def _parts(capture: Capture, input: str, node_type: str) -> tuple:
    hint = (f"{node_type}'s head and scalp_boundary outputs are the capture's; read a capture of photographs "
            f"alone with capture.read")
    return (require(capture, "head_mesh", input=input, why=hint),
            require(capture, "scalp_boundary", input=input, why=hint))


@node("capture.read", version=1)
def read(*, path: Folder, clean: bool = True, ctx: Context) -> Capture:
    """Read a capture folder as one ``Capture``, with whatever optional parts it has.

    Parameters
    ----------
    path : Folder
        The capture folder (see ``capture.load``).
    clean : bool
        Repair the head and shell meshes when the capture has them.

    Returns
    -------
    Capture
        The capture in mm and Y up; ``head`` None, no shell or traces, an empty
        ``scalp_boundary`` or no parting where ``capture.json`` leaves them out.

    Notes
    -----
    Issue 16: a capture of photographs, masks and cameras alone. Nodes that need a part the
    capture lacks fail naming the node, its input and the missing field
    (:func:`~hairgraph.nodes.capture.require`).

    Examples
    --------
    >>> capture = read(path="captures/phone")  # doctest: +SKIP
    >>> capture.head is None  # doctest: +SKIP
    True
    """
    capture = load_capture(path, clean=clean, ctx=ctx)
    missing = [name for name, absent in (("head_mesh", capture.head is None),
                                         ("hair_shell / hair_traces", capture.shell is None and not capture.traces),
                                         ("scalp_boundary", len(capture.scalp_boundary) < 3),
                                         ("parting", not capture.parting_view)) if absent]
    ctx.log.info("%s: %d views%s", path, len(capture.views),
                 f"; without {', '.join(missing)}" if missing else "")
    return capture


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
    Paper §2: the head model and the traced follicle region are inputs of the method. A
    capture without them is an error naming the missing field.

    Examples
    --------
    >>> out = unpack(capture)  # doctest: +SKIP
    >>> out.head is capture.head  # doctest: +SKIP
    True
    """
    head, boundary = _parts(capture, "capture", "capture.unpack")
    return CaptureOutputs(capture, head, Polyline3D(boundary, closed=True))


@node("capture.complete", version=1)
def complete(capture: Capture, head: Mesh | None = None, shell: Mesh | None = None,
             scalp: SurfaceRegion | None = None, parting: Polyline3D | None = None, *,
             ctx: Context) -> CaptureOutputs:
    """A capture with the parts it lacks filled in from ones found in its photographs, as
    ``capture.load`` gives a complete capture folder.

    Parameters
    ----------
    capture : Capture
        A capture (``capture.read``), with or without a head mesh, shell or traces, scalp
        boundary and parting.
    head : Mesh, optional
        The head where the capture has no ``head_mesh`` (``mesh.fit_template``).
    shell : Mesh, optional
        The hair shell where it has neither ``hair_shell`` nor ``hair_traces``
        (``shell.visual_hull``).
    scalp : SurfaceRegion, optional
        The follicle region where it has no ``scalp_boundary`` (``scalp.from_photos``): its
        outer boundary loop becomes the capture's scalp boundary.
    parting : Polyline3D, optional
        The parting on the head where it has none (``follicles.find_parting``): projected
        into the view that looks down on it most squarely, it becomes the capture's parting
        stroke.

    Returns
    -------
    CaptureOutputs
        ``capture`` (the completed capture), ``head`` and ``scalp_boundary``, so that a
        pipeline written against ``capture.load`` runs unchanged on it.

    Notes
    -----
    Issue 16: every hand-made part the capture has wins; a found part is used only where
    the capture lacks it (the log names which). A part the capture lacks and no input gives
    is an error naming that input. ``capture.write`` writes the completed capture as a
    folder, to look at or correct by hand and run again with ``capture.load``. Not in the
    paper, whose inputs these parts are (§2, §3).

    Examples
    --------
    >>> out = complete(capture, head=fitted, shell=hull, scalp=region, parting=line)  # doctest: +SKIP
    >>> out.capture.head is fitted  # doctest: +SKIP
    True
    """
    done, filled = complete_capture(capture, head=head, shell=shell, scalp=scalp, parting=parting)
    given = [name for name in ("head_mesh", "hair_shell", "scalp_boundary", "parting") if name not in filled]
    ctx.log.info("complete: %s from the photographs%s", ", ".join(filled) or "nothing",
                 f"; the capture's own {', '.join(given)}" if given else "")
    return unpack(done)


@node("capture.views_only", version=1)
def photographs_only(capture: Capture, *, landmarks: bool = True, ctx: Context) -> Capture:
    """What a capture of photographs alone has: its views and (optionally) its 3D landmarks,
    without the head mesh, shell or traces, scalp boundary and parting.

    Parameters
    ----------
    capture : Capture
        Any capture (e.g. ``synthetic.capture``'s, whose truth then measures what a graph
        such as ``graphs/photos_only.json`` makes of its photographs).
    landmarks : bool
        Keep the 3D landmarks (a studio that calibrates its cameras on the subject's face
        has them); False drops them, leaving the views' 2D landmarks.

    Returns
    -------
    Capture
        The views (photographs, hair and head masks, cameras, 2D landmarks) and the 3D
        landmarks, ``head`` None, no shell or traces, no scalp boundary, no parting.

    Notes
    -----
    Issue 16. The same views as ``capture`` (bit for bit), so a reconstruction from them
    compares with one from the whole capture.

    Examples
    --------
    >>> bare = photographs_only(capture)  # doctest: +SKIP
    >>> bare.head is None and bare.parting_view == ""  # doctest: +SKIP
    True
    """
    out = views_only(capture)
    if not landmarks:
        out = dataclasses.replace(out, landmarks={})
    ctx.log.info("views only: %d views%s", len(out.views), f", {len(out.landmarks)} 3D landmarks" if out.landmarks else "")
    return out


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
