"""The mesh family's nodes."""

from __future__ import annotations

import pathlib
from typing import Annotated, Literal

import numpy as np

from hairgraph import Context, File, NodeError, Range, node

from ..types import Capture, HeadModel, Mesh
from ._clean import clean_mesh
from ._io import load_mesh


@node("mesh.load", version=1)
def load(*, path: File, clean: bool = True, units: Literal["mm", "cm", "m"] = "mm",
         up_axis: Literal["Y", "Z"] = "Y", ctx: Context) -> Mesh:
    """Read a mesh file (OBJ, PLY, STL, OFF or USD) as a mesh in mm, Y up.

    Parameters
    ----------
    path : File
        The mesh file. OBJ, PLY, STL and OFF are read with pymeshlab (polygons
        triangulated); a USD layer contributes every ``UsdGeom.Mesh`` on its stage, in world
        space.
    clean : bool
        Repair the mesh (see ``mesh.clean``): merge close vertices, drop duplicate and
        degenerate faces, orient faces consistently outward, close small holes.
    units : {"mm", "cm", "m"}
        The length unit of an OBJ/PLY/STL/OFF file. A USD stage declares its own
        (``metersPerUnit``), which is used instead.
    up_axis : {"Y", "Z"}
        The up axis of an OBJ/PLY/STL/OFF file; Z-up is turned to Y-up by
        (x, y, z) -> (x, z, -y). A USD stage's ``upAxis`` is used instead.

    Returns
    -------
    Mesh
        Vertices in mm, Y up, area-weighted vertex normals.

    Notes
    -----
    Paper §2: the coarse head model the method starts from (contracts.md, "Units and axes").

    Examples
    --------
    >>> head = load(path="head.obj", units="cm")  # doctest: +SKIP
    """
    path = pathlib.Path(path)
    usd = path.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz")
    mesh = load_mesh(path, clean=clean, units=None if usd else units, up_axis=None if usd else up_axis)
    ctx.log.info("%s: %d vertices, %d faces", path.name, len(mesh.vertices), len(mesh.faces))
    return mesh


@node("mesh.clean", version=1)
def clean(mesh: Mesh, *, merge_distance: Annotated[float, Range(0, None)] = 1e-3,
          min_area: Annotated[float, Range(0, None)] = 1e-12, orient: bool = True,
          max_hole_edges: Annotated[int, Range(0, None)] = 30) -> Mesh:
    """Repair a triangle mesh: merge, deduplicate, orient outward, close small holes.

    Parameters
    ----------
    mesh : Mesh
        The mesh to repair.
    merge_distance : float
        Vertices closer than this (mm) are merged.
    min_area : float
        Faces with an area at or below this (mm^2) are dropped as degenerate.
    orient : bool
        Orient faces consistently within each connected part, and outward: a part is
        flipped when its signed volume about its centroid is negative (for an open part,
        the area-weighted vote of normals pointing away from its centroid).
    max_hole_edges : int
        Close boundary loops of at most this many edges; 0 closes none.

    Returns
    -------
    Mesh
        The repaired mesh with area-weighted vertex normals.

    Notes
    -----
    Input preparation for paper §2-§4.3: the voxel hair region needs a head whose normals
    point outward and whose small holes (eyes, nostrils) are closed.

    Examples
    --------
    >>> from hairgraph.nodes.mesh import mesh_from_arrays
    >>> m = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
    ...                      [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    >>> len(clean(m).faces)
    4
    """
    return clean_mesh(mesh, merge_distance=merge_distance, min_area=min_area, orient=orient,
                      max_hole_edges=max_hole_edges)


@node("mesh.fit_template", version=1)
def fit_template(capture: Capture, template: Mesh | None = None, template_landmarks: dict | None = None,
                 hull: Mesh | None = None, template_head: HeadModel | None = None, *,
                 landmarks_file: File | None = None,
                 template_resolution: Annotated[float, Range(1.0, 5.0)] = 2.0,
                 template_triangles: Annotated[int, Range(2000, 500000)] = 20000,
                 landmark_smoothing: Annotated[float, Range(0.0, None)] = 1e4,
                 spacing: Annotated[float, Range(5.0, 100.0)] = 26.0,
                 sigma: Annotated[float, Range(5.0, 200.0)] = 32.0,
                 stiffness: Annotated[float, Range(1e-6, None)] = 1.0,
                 landmark_weight: Annotated[float, Range(0.0, None)] = 20.0,
                 rounds: Annotated[int, Range(0, 50)] = 5,
                 reach: Annotated[float, Range(0.0, 100.0)] = 15.0,
                 max_side: Annotated[int, Range(64, 16384)] = 800,
                 ctx: Context) -> Mesh:
    """A bald head for a capture without a scan: a template head fitted to its landmarks and
    photographs (issue 16).

    Parameters
    ----------
    capture : Capture
        Views with cameras, masks (hair ``mask`` and, for the outline, ``head_mask``) and 2D
        landmarks, and/or the capture's 3D ``landmarks``. Its head mesh is not used.
    template : Mesh, optional
        The head to fit (closed, outward, mm, Y up, face toward +Z). Not connected: the
        synthetic head (``synthetic.head``'s mesh at scale 1, ``template_resolution`` and
        ``template_triangles``), with its own landmarks.
    template_landmarks : dict, optional
        The template's landmarks, name -> [x, y, z] mm, named as the capture's (required
        with a connected ``template``, here or by ``landmarks_file``).
    hull : Mesh, optional
        The visual hull (``shell.visual_hull``): in a view without a head mask, its
        projection stands for the view's silhouette and the part of it outside the hair
        mask for the skin. Views without a head mask are not used when it is not connected,
        nor where more than a fifth of the landmarks fall outside it (a hull carved from hair
        masks alone, which has lost the face; a warning).
    template_head : HeadModel, optional
        A ``synthetic.head``'s head as the template, with its own landmarks: the default
        template made by a node of its own, so that a graph builds it beside its first nodes
        and caches it for every capture (``graphs/photos_only.json``; the same mesh as the
        default at ``resolution`` 2 and ``triangles`` 20,000). Not with ``template``.
    landmarks_file : File, optional
        A JSON file of the template's landmarks: ``{"name": [x, y, z], ...}`` or
        ``{"landmarks": {...}}`` (mm, the template's frame); ``template_landmarks`` wins.
    template_resolution, template_triangles : float, int
        The default template's marching-cubes grid (mm) and triangle count.
    landmark_smoothing : float
        Smoothing of the thin-plate landmark warp (``scipy.interpolate.RBFInterpolator``'s
        ``smoothing``, against the kernel r^2 log r in mm): 0 interpolates the landmarks
        exactly, 1e6 and more leaves only its affine part. The default, 1e4, bends a little
        less than the landmarks ask: exact landmarks lose about 0.1 mm of the fit's mean,
        landmarks 2 mm off (clicked by hand) gain 0.3-0.4 mm.
    spacing : float
        Distance (mm) between the control points of the silhouette fit's displacement field.
    sigma : float
        Width (mm) of the field's Gaussians: the smallest feature the fit bends.
    stiffness : float
        Weight of the field's smoothness (its RKHS norm) against the evidence.
    landmark_weight : float
        Weight of each landmark (per axis) against one outline vertex of one view.
    rounds : int
        Rounds of the silhouette fit (each finds the outline again and refits); 0: the
        landmark warp alone.
    reach : float
        How far (mm, at the subject) an outline vertex looks for the skin's outline.
    max_side : int
        The views are worked on shrunk to at most this many pixels on their longer side.

    Returns
    -------
    Mesh
        The fitted head: the template's triangles (closed and manifold as the template),
        moved; outward normals, mm, Y up, face toward +Z.

    Notes
    -----
    Landmarks: the capture's 3D ``landmarks``; without them, the views' 2D landmarks,
    triangulated (rays' least-squares point refined on the reprojection error) where two or
    more views see one; a landmark seen by one view only is left out with a warning. Fewer
    than 4 landmarks shared with the template is an error. Then: (1) a similarity
    (Umeyama: rotation, uniform scale, translation) of the template's landmarks onto the
    capture's; (2) their residuals spread by a thin-plate spline with an affine part, when
    six or more landmarks span the head in 3D (the ears with the face), else by Gaussians of
    60 mm that fade to the similarity (a few face landmarks say nothing of the cranium's
    depth); (3) ``rounds`` of a smooth fit to the photographs: a displacement field of
    Gaussians (``sigma``) on control points ``spacing`` apart, least squares with the
    landmarks and, per view, the vertices on the outline of the head's own projection:
    pulled across the outline onto the skin's edge against the background where the view
    shows one within ``reach`` (its skin silhouette), and back inside the silhouette of
    head and hair where they stick out of it (the visual hull); where hair covers the
    outline, only the hull bounds it. The cranium under the hair follows the landmarks and
    the template's shape. A fold (a face turned over by the fit) is logged as a warning.

    Accuracy (benchmarks/bench_fit_template.py: three heads made from the synthetic head by
    other scales, stretches, a taper and bumps on the jaw, forehead, cheeks, chin and back,
    turned and moved, photographed at 648 x 486 with short hair and head masks; the face and
    scalp above the chin, fitted to true, mean / p95 mm, similarity alone -> fitted): with the
    capture's exact 3D landmarks 2.02 / 5.51 -> 0.50 / 1.67, 3.71 / 8.06 -> 1.33 / 4.07,
    1.33 / 5.95 -> 0.63 / 2.59; with 2 mm of noise on them 2.72 / 7.66 -> 1.75 / 4.61,
    3.48 / 9.25 -> 2.02 / 4.95, 2.92 / 10.19 -> 2.17 / 6.62; with the 2D landmarks
    triangulated (5, 6 and 4 of them: those hair hides or one view sees are lost)
    2.10 / 5.37 -> 1.06 / 2.87, 3.89 / 8.49 -> 1.51 / 4.85, 1.73 / 7.13 -> 1.51 / 6.82; no
    fold, 4-10 s a fit (20,000 triangles, 2 busy cores). What no photograph shows stays the
    template's: the cranium under the hair (a flatter back, a taller skull) follows the
    landmarks only, so with face landmarks alone its error is the template's (the last
    head's p95).

    Raises
    ------
    NodeError
        Fewer than 4 usable landmarks (naming where they were looked for and which are
        missing); a connected template without landmarks; an empty silhouette.

    Examples
    --------
    >>> head = fit_template(capture)  # doctest: +SKIP
    >>> len(head.faces) > 0  # doctest: +SKIP
    True
    """
    from ._fit_template import default_template, fit_head
    from ._fit_template import template_landmarks as read_landmarks

    if template_head is not None:
        if template is not None:
            raise NodeError("connect a template mesh or a template head, not both", input="template_head")
        template = template_head.mesh
        lms = {k: [float(x) for x in v] for k, v in template_head.landmarks.items()}
        if template_landmarks is not None or landmarks_file is not None:
            lms = read_landmarks(template_landmarks if template_landmarks is not None else landmarks_file)
    elif template is None:
        ctx.log.info("building the default template (the synthetic head, %d triangles)", template_triangles)
        template, lms = default_template(float(template_resolution), int(template_triangles))
        if template_landmarks is not None or landmarks_file is not None:
            lms = read_landmarks(template_landmarks if template_landmarks is not None else landmarks_file)
    else:
        if not len(template.faces):
            raise NodeError("the template mesh has no faces", input="template")
        lms = read_landmarks(template_landmarks if template_landmarks is not None else landmarks_file)
        if not lms:
            raise NodeError("a connected template needs its landmarks (input template_landmarks or parameter "
                            "landmarks_file): the fit aligns them to the capture's", input="template_landmarks")
    head, report = fit_head(template, lms, capture, hull=hull, landmark_smoothing=landmark_smoothing,
                            spacing=spacing, sigma=sigma, stiffness=stiffness, landmark_weight=landmark_weight,
                            rounds=rounds, reach=reach, max_side=max_side, log=ctx.log)
    ctx.log.info("mesh.fit_template: %d landmarks (%s), similarity scale %.3f, landmark residual %.2f mm after the "
                 "similarity, %.2f after the fit; %d skin and %d hull outline constraints, %d rounds",
                 len(report.landmarks), report.source, report.similarity_scale, report.residual_similarity,
                 report.residual_fit, report.skin_constraints, report.hull_constraints, report.rounds)
    if report.folded_faces:
        ctx.log.warning("mesh.fit_template: %d faces folded over by the fit (try a larger sigma or stiffness)",
                        report.folded_faces)
    if report.outside_hull > 0.05:
        ctx.log.warning("mesh.fit_template: %.1f%% of the head's vertices lie outside the visual hull",
                        100 * report.outside_hull)
    return head


@node("mesh.fit_into", version=1)
def fit_into(mesh: Mesh, capture: Capture, *, iterations: Annotated[int, Range(1, 500)] = 30,
             step: Annotated[float, Range(0.05, 1.0)] = 1.0, smoothing: Annotated[int, Range(0, 50)] = 1,
             grow: Annotated[float, Range(0.0, 20.0)] = 0.0, tolerance: Annotated[float, Range(0.0, 1.0)] = 0.0,
             ctx: Context) -> Mesh:
    """Shrink a mesh (the visual hull) until it projects inside every view's silhouette
    (issue 16).

    Parameters
    ----------
    mesh : Mesh
        A closed mesh around the subject, e.g. ``shell.visual_hull``'s. Its faces are kept.
    capture : Capture
        Views with cameras and masks: the silhouette of a view is ``mask | head_mask``, or
        ``mask | projection of the head mesh`` without a head mask, as ``shell.visual_hull``
        forms it.
    iterations : int
        At most this many rounds of moves (it also stops after five rounds that left no
        fewer vertices outside).
    step : float
        The share of each round's (smoothed) displacement applied.
    smoothing : int
        Umbrella passes over the displacement field per round (each vertex halfway towards
        its neighbours' mean): more keeps the surface smoother and moves it more slowly; 0
        moves only the vertices outside.
    grow : float
        Dilate every silhouette by this much (mm at the subject) first, as
        ``shell.visual_hull``'s ``grow``: give the same value to fit into the silhouettes the
        hull was carved from.
    tolerance : float
        Stop when no more than this share of the vertices is outside a silhouette.

    Returns
    -------
    Mesh
        The input's faces (watertight and outward where the input is), its vertices moved;
        the input itself when no vertex is outside.

    Notes
    -----
    Per round, each vertex outside a view's silhouette (its nearest pixel not a silhouette
    pixel) is moved onto the centre of the silhouette's nearest pixel (Euclidean distance
    transform), back-projected at its depth in that camera; of the views' moves the largest
    is taken, the field smoothed over the mesh and applied; where a step would turn a face
    over, that face's vertices are held still for the round (and the step halved after two
    tries; eight tries, else the fit stops with a warning). A vertex outside a
    view's frame or behind its camera is free in that view. Vertices only: an edge between
    two inside vertices can still cross a concave notch of a silhouette.

    benchmarks/bench_visual_hull.py --fit-into measures it on the synthetic capture's hull
    (see :mod:`hairgraph.nodes.mesh._fit_into`): a small gain, 6.08 -> 6.03 mm hull->truth
    mean from the true-shell masks at 5 views and 1 mm, 49% of the vertices outside -> 2 of
    93,496, no fold, 5 s.

    Raises
    ------
    NodeError
        ``input 'mesh'``: a mesh without faces; ``input 'capture'``: a view without a mask
        or head mask, or one that sees none of the mesh.

    Examples
    --------
    >>> shell = fit_into(hull, capture)  # doctest: +SKIP
    """
    import time

    from ..shell import grow_silhouettes, view_silhouettes
    from ._fit_into import fit_into_mesh

    if mesh is None or not len(mesh.faces):
        raise NodeError("the mesh has no faces: mesh.fit_into moves a closed mesh's vertices", input="mesh")
    if not len(capture.views):
        raise NodeError("the capture has no views", input="capture")
    for v in capture.views:
        if v.mask is None and v.head_mask is None:
            raise NodeError(f"view {v.name!r} has no mask: mesh.fit_into fits into every view's silhouette (its "
                            f"hair mask united with its head mask)", input="capture")
    t0 = time.perf_counter()
    sils = view_silhouettes(capture, log=ctx.log)
    cams = [v.camera for v in capture.views]
    if grow > 0:
        sils = grow_silhouettes(sils, cams, np.asarray(mesh.vertices, np.float64).mean(axis=0), grow)
    out, r = fit_into_mesh(mesh, sils, cams, names=[v.name for v in capture.views], iterations=iterations,
                           step=step, smoothing=smoothing, tolerance=tolerance, log=ctx.log)
    ctx.log.info("mesh.fit_into: %d of %d vertices outside a silhouette before, %d after (%d rounds); moves mean "
                 "%.2f mm, largest %.2f mm; %d faces folded; %.1f s", r.outside_before, r.vertices, r.outside_after,
                 r.iterations, r.mean_move, r.max_move, r.folded_faces, time.perf_counter() - t0)
    if r.outside_after and not r.stalled and r.outside_after > tolerance * r.vertices:
        ctx.log.warning("mesh.fit_into: %d vertices still outside after %d rounds (more iterations, or less "
                        "smoothing)", r.outside_after, r.iterations)
    return out
