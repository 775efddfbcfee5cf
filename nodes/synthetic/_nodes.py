"""The synthetic family's nodes: a head, a groom on it, and a capture of both."""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

import numpy as np

from hairgraph import Context, Files, NodeError, Range, node

from ..types import Capture, HeadModel, Mesh, Polyline3D, Strands

__all__ = ["head", "groom", "capture", "HeadOutputs", "GroomOutputs", "SyntheticCaptureOutputs"]


class HeadOutputs(NamedTuple):
    head: HeadModel
    mesh: Mesh
    scalp_boundary: Polyline3D
    parting: Polyline3D


class GroomOutputs(NamedTuple):
    strands: Strands
    parting: Polyline3D


class SyntheticCaptureOutputs(NamedTuple):
    capture: Capture
    files: Files


@node("synthetic.head", version=1)
def head(*, parting: Literal["centre", "side"] = "centre",
         scale: Annotated[float, Range(0.5, 2.0)] = 1.0,
         resolution: Annotated[float, Range(0.5, 5.0)] = 2.0,
         triangles: Annotated[int, Range(2000, 500000)] = 30000,
         ctx: Context) -> HeadOutputs:
    """A procedural head: skull, face and ears with a follicle region, landmarks and a parting.

    Parameters
    ----------
    parting : {"centre", "side"}
        Where the parting runs: along the midline from the forehead to the crown, or 17
        degrees to the subject's left (+X).
    scale : float
        Size factor; 1.0 is an adult head of about 150 x 230 x 200 mm (ears excluded).
    resolution : float
        Marching-cubes grid spacing (mm), also the spacing of the signed distance field.
    triangles : int
        Triangle count the mesh is decimated to.

    Returns
    -------
    HeadOutputs
        ``head`` (the bundle a groom needs), ``mesh`` (closed, outward normals, mm, Y up,
        face toward +Z), ``scalp_boundary`` (the closed hairline loop: forehead, temples,
        above and behind the ears, nape) and ``parting`` (on the scalp, front to back).

    Notes
    -----
    The surface is the zero set of blended ellipsoids (an implicit function), meshed with
    marching cubes and decimated by quadric edge collapse. Landmarks (``left_eye_outer``,
    ``left_eye_inner``, the same ``right_*``, ``nose_tip``, ``left_mouth_corner``,
    ``right_mouth_corner``, ``chin``, ``left_ear``, ``right_ear``) are exact points of the
    implicit surface; the subject's left is +X.

    Examples
    --------
    >>> out = head(triangles=8000)  # doctest: +SKIP
    >>> sorted(out.head.landmarks)[:2]  # doctest: +SKIP
    ['chin', 'left_ear']
    """
    from ._head import build_head

    ctx.log.info("building the head (grid %.1f mm)", resolution)
    model = build_head(scale=scale, parting=parting, resolution=resolution, triangles=triangles)
    return HeadOutputs(model, model.mesh, Polyline3D(model.scalp_boundary, closed=True),
                       Polyline3D(model.parting, closed=False))


@node("synthetic.groom", version=2)
def groom(head: HeadModel, *, parting: Literal["head", "centre", "side"] = "head",
          length: Annotated[float, Range(20.0, 1000.0)] = 250.0,
          waviness: Annotated[float, Range(0.0, 20.0)] = 1.5,
          volume: Annotated[float, Range(1.0, 60.0)] = 20.0,
          count: Annotated[int, Range(1, 500000)] = 23000,
          points: Annotated[int, Range(4, 2000)] = 200,
          color: tuple[float, float, float] = (0.13, 0.07, 0.035),
          colour_pattern: Literal["uniform", "streaks"] = "uniform",
          seed: int = 0, ctx: Context) -> GroomOutputs:
    """Ground-truth hair grown on a synthetic head, with exact strands.

    Parameters
    ----------
    head : HeadModel
        The head (``synthetic.head``).
    parting : {"head", "centre", "side"}
        The parting the hair flows away from: the head's own, or a centre or side parting
        made on this head.
    length : float
        Mean strand length (mm); each strand varies by about 7%.
    waviness : float
        Wave amplitude (mm), wavelength 30 mm; 0 is straight hair.
    volume : float
        Hair thickness mu (mm): strands rooted at the parting lie this far outside the
        head, those rooted at the hairline next to it.
    count : int
        Number of strands (23,000 as the paper's figure 11).
    points : int
        Points per strand (root first), evenly spaced along it.
    color : tuple of float
        Mean linear RGB hair colour; each strand varies around it.
    colour_pattern : {"uniform", "streaks"}
        "uniform" (the default: one colour per strand, ``point_colors`` None, bit for bit
        the strands of before the option, so the accuracy suite's captures and published
        numbers stay as they are) or "streaks", opt-in: a colour worth recovering from the
        photographs, per point (``point_colors``; ``colors`` their mean per strand): roots
        darker (0.35 x) and tips lighter (2.2 x) than the strand's colour, and fourteen
        locks of neighbouring roots with lighter (golden) or redder (copper) lengths.
        The geometry is the same either way.
    seed : int
        Random seed: the same seed gives bit-identical strands.

    Returns
    -------
    GroomOutputs
        ``strands`` (in follicle order: by distance to the parting; ``layers`` from eq 7
        with L = 2 mu / 1 mm, eq 11) and ``parting`` (the 3D parting used).

    Notes
    -----
    Paper §5-§6 inspire the layering: strands rooted near the parting are grown outermost.
    No strand point lies inside the head (each keeps at least 1 mm outside its surface).

    Examples
    --------
    >>> h = head()  # doctest: +SKIP
    >>> g = groom(h.head, count=500)  # doctest: +SKIP
    >>> len(g.strands)  # doctest: +SKIP
    500
    """
    from ._groom import grow_groom

    if parting == "head":
        curve = np.asarray(head.parting, np.float64)
    else:
        from ._head import parting_on_head

        curve = parting_on_head(head, parting)
    if len(curve) < 2:
        raise NodeError("the head has no parting polyline", input="head")
    strands = grow_groom(head, curve, count=count, length=length, waviness=waviness, volume=volume,
                         seed=seed, points=points, color=color, colour_pattern=colour_pattern,
                         progress=lambda done, total, msg: ctx.progress(done, total, msg))
    return GroomOutputs(strands, Polyline3D(curve, closed=False))


@node("synthetic.capture", version=2)
def capture(head: HeadModel, strands: Strands, parting: Polyline3D | None = None, *,
            width: Annotated[int, Range(16, 16384)] = 2592,
            height: Annotated[int, Range(16, 16384)] = 1944,
            shell: Literal["mesh", "traces"] = "mesh",
            camera_noise_deg: Annotated[float, Range(0.0, 10.0)] = 0.0,
            camera_noise_mm: Annotated[float, Range(0.0, 100.0)] = 0.0,
            landmark_noise_px: Annotated[float, Range(0.0, 50.0)] = 0.0,
            sensor_noise: Annotated[float, Range(0.0, 0.2)] = 0.01,
            hair_width: Annotated[float, Range(0.005, 2.0)] = 0.2,
            shadow_density: Annotated[float, Range(0.0, 10.0)] = 1.0,
            views: Literal[5, 8, 12] = 5,
            head_masks: bool = False,
            folder: str = "capture",
            seed: int = 0,
            backend: Literal["auto", "numpy", "opencl"] = "auto",
            ctx: Context) -> SyntheticCaptureOutputs:
    """Photograph a groom as the paper does and write its capture folder, with exact truth.

    Parameters
    ----------
    head : HeadModel
        The head (``synthetic.head``).
    strands : Strands
        The groom (``synthetic.groom``), drawn in the photographs and exported as truth.
    parting : Polyline3D, optional
        The 3D parting (``synthetic.groom``'s ``parting``); the head's when not connected.
        Projected into the top view, it is the capture's parting stroke.
    width, height : int
        Photograph size in pixels (the paper's 2592 x 1944 by default).
    shell : {"mesh", "traces"}
        Whether the capture carries the hair shell as a mesh, or only traces sampled on it
        (horizontal sections about 1 cm apart over the hair, like the paper's threads).
    camera_noise_deg, camera_noise_mm : float
        Calibration error: the cameras written are the rendering cameras rotated and moved
        by random amounts of about this size.
    landmark_noise_px : float
        Standard deviation (px) of the noise on 2D landmarks and on the parting stroke.
    sensor_noise : float
        Photon-like noise on the linear image before 8-bit sRGB quantisation.
    hair_width : float
        Rendered hair width (mm); each of a few tens of thousands of strands stands for
        several real hairs, so it is wider than a single hair.
    shadow_density : float
        Optical density of hair per mm for self-shadowing (``render.strands``).
    views : {5, 8, 12}
        The paper's five views; 8 adds three from 40 degrees above the horizon at azimuths
        45, 165 and 285 degrees (from the front toward the subject's left), 12 four more at
        head height at 45, 135, 225 and 315 degrees (named ``az<azimuth>_el<elevation>``),
        all framed by the same rule (:func:`hairgraph.nodes.synthetic.rig_cameras`), for
        studying how results improve with views (``shell.visual_hull``).
    head_masks : bool
        Also give each view a head mask (``<name>_head_mask.png``): the head mesh's pixels
        not under the hair mask (skin, face, ears, neck), as a studio's segmentation would.
    folder : str
        Folder (relative) the capture's files are named under in ``files``; "" for none.
    seed : int
        Seed of all noise.
    backend : {"auto", "numpy", "opencl"}
        Renderer backend.

    Returns
    -------
    SyntheticCaptureOutputs
        ``capture`` (five views front, left, right, back, top, or ``views``: sRGB images,
        cameras, hair masks from the render's coverage, head masks with ``head_masks``,
        visible 2D landmarks; the head, the shell or
        traces, scalp boundary, parting stroke, 3D landmarks) and ``files``: the capture
        folder per contracts.md (``capture.json``, images, masks, meshes) plus the ground
        truth as USD under ``truth/`` (``truth/groom.usda`` with its ``layers/``), all
        under ``folder``.

    Notes
    -----
    Paper §2: five photographs 90 degrees apart plus one from above, far away with a long
    lens; §3: the shell, the follicle region, the landmarks and the parting stroke.

    Examples
    --------
    >>> h = head()  # doctest: +SKIP
    >>> g = groom(h.head, count=2000)  # doctest: +SKIP
    >>> out = capture(h.head, g.strands, g.parting, width=648, height=486)  # doctest: +SKIP
    >>> [v.name for v in out.capture.views]  # doctest: +SKIP
    ['front', 'left', 'right', 'back', 'top']
    """
    from ..capture import capture_files
    from ._capture import build_capture

    if len(strands) == 0:
        raise NodeError("the groom has no strands", input="strands")
    # every view's photograph and masks kept (17 bytes a pixel each) and one render's
    # buffers (about 64 bytes a pixel) at a time
    ctx.check_memory(float(width) * height * (views * 17 + 64), what=f"{views} {width} x {height} photographs",
                     input="width")
    curve = np.asarray(head.parting if parting is None else parting.points, np.float64)
    cap, truth = build_capture(head, strands, curve, width=width, height=height, shell_kind=shell,
                               camera_noise_deg=camera_noise_deg, camera_noise_mm=camera_noise_mm,
                               landmark_noise_px=landmark_noise_px, sensor_noise=sensor_noise,
                               hair_width=hair_width, render_params={"shadow_density": shadow_density},
                               seed=seed, backend=backend, views=views, head_masks=head_masks,
                               progress=lambda done, total, msg: ctx.progress(done, total, msg))
    prefix = folder.strip("/") + "/" if folder.strip("/") else ""
    files = capture_files(cap).merged([Files.from_mapping(truth)])
    files = Files.from_mapping({prefix + name: blob for name, blob in files.items()})
    return SyntheticCaptureOutputs(cap, files)
