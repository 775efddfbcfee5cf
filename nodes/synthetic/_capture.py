"""A synthetic capture: the paper's five photographs of a groom, and everything it scans.

Views (paper §2): front, left, right, back (90 degrees apart, at head height) and top,
each filling the frame, taken from far away with a long lens (nearly orthographic). The
subject's left is +X, so the ``left`` camera stands at +X. The top camera looks down with
the face toward the top of the image.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..types import Camera, Capture, Follicles, HeadModel, Image, Strands, View

__all__ = ["PHOTO_LIGHTS", "VIEW_DIRECTIONS", "EXTRA_VIEWS", "five_cameras", "rig_cameras", "perturb_camera",
           "build_capture", "truth_follicles"]

# Studio lighting in camera coordinates (x right, y down, z forward; direction toward the
# light, intensity): a key light close to the lens, so that the shadows hair casts on the
# skin fall mostly behind the hair, a fill from the right and a rim light from behind.
PHOTO_LIGHTS = ((-0.25, -0.35, -1.0, 1.6), (0.6, -0.2, -0.8, 0.5), (0.1, -0.5, 0.85, 1.1))
PHOTO_AMBIENT = 0.1

# view -> (direction from the target to the camera, image up)
VIEW_DIRECTIONS = {
    "front": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "left": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "right": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "back": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "top": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
}


def five_cameras(points: np.ndarray, *, width: int, height: int, distance: float = 2500.0,
                 fill: float = 0.9) -> dict[str, Camera]:
    """Cameras for the five views, each framing ``points`` (the head and hair) so that they
    fill ``fill`` of the image's limiting side."""
    from ..camera import look_at

    pts = np.asarray(points, np.float64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = 0.5 * (lo + hi)
    cams = {}
    for name, (direction, up) in VIEW_DIRECTIONS.items():
        eye = target + distance * np.asarray(direction)
        probe = look_at(eye, target, up, focal_px=1.0, width=width, height=height)
        xc = probe.to_camera(pts)
        xn = xc[:, :2] / xc[:, 2:3]
        span_x = 2 * np.abs(xn[:, 0]).max()
        span_y = 2 * np.abs(xn[:, 1]).max()
        focal = fill * min(width / span_x, height / span_y)
        cams[name] = look_at(eye, target, up, focal_px=focal, width=width, height=height)
    return cams


#: views added to the five, (azimuth from the front toward +X, elevation) in degrees: 8 views
#: add three from 40 degrees above the horizon between the five's, 12 four more at head height
#: on the diagonals
EXTRA_VIEWS = {5: (), 8: ((45.0, 40.0), (165.0, 40.0), (285.0, 40.0))}
EXTRA_VIEWS[12] = EXTRA_VIEWS[8] + ((45.0, 0.0), (135.0, 0.0), (225.0, 0.0), (315.0, 0.0))


def rig_cameras(points: np.ndarray, *, width: int, height: int, views: int = 5, distance: float = 2500.0,
                fill: float = 0.9) -> dict[str, Camera]:
    """The five cameras (:func:`five_cameras`) and, for ``views`` 8 or 12, those of
    :data:`EXTRA_VIEWS`, named ``az<azimuth>_el<elevation>``, each by the same rule (the same
    target and distance, framing ``points`` to ``fill`` of the image's limiting side)."""
    from ..camera import look_at

    if views not in EXTRA_VIEWS:
        raise ValueError(f"views must be one of {sorted(EXTRA_VIEWS)}, got {views}")
    cams = five_cameras(points, width=width, height=height, distance=distance, fill=fill)
    pts = np.asarray(points, np.float64)
    target = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    for az, el in EXTRA_VIEWS[views]:
        a, e = np.radians(az), np.radians(el)
        eye = target + distance * np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])
        probe = look_at(eye, target, (0.0, 1.0, 0.0), focal_px=1.0, width=width, height=height)
        xn = probe.to_camera(pts)
        xn = xn[:, :2] / xn[:, 2:3]
        focal = fill * min(width / (2 * np.abs(xn[:, 0]).max()), height / (2 * np.abs(xn[:, 1]).max()))
        cams[f"az{az:g}_el{el:g}"] = look_at(eye, target, (0.0, 1.0, 0.0), focal_px=focal, width=width,
                                             height=height)
    return cams


def perturb_camera(camera: Camera, rng: np.random.Generator, *, degrees: float, mm: float) -> Camera:
    """The camera rotated by a random small rotation of about ``degrees`` and moved by about
    ``mm`` (calibration error)."""
    from scipy.spatial.transform import Rotation

    if degrees <= 0 and mm <= 0:
        return camera
    rot = Rotation.from_rotvec(np.radians(degrees) * rng.normal(size=3) / np.sqrt(3)).as_matrix()
    R = rot @ camera.R
    center = camera.center + mm * rng.normal(size=3) / np.sqrt(3)
    return dataclasses.replace(camera, R=R, t=-R @ center)


def truth_follicles(strands: Strands, head: HeadModel) -> Follicles:
    """The groom's roots as follicles (positions, outward normals, ids, layers)."""
    from ._field import GridField

    roots = strands.points[strands.offsets[:-1]].astype(np.float64)
    _, normal = GridField(head.sdf, head.sdf_origin, head.sdf_edge).normal(roots)
    return Follicles(positions=roots.astype(np.float32), normals=normal.astype(np.float32),
                     ids=np.asarray(strands.follicle_ids, np.int32), layers=np.asarray(strands.layers, np.int32),
                     distance=np.full(len(roots), np.nan, np.float32))


def _visible(camera: Camera, points: np.ndarray, raster, tolerance: float = 2.0) -> np.ndarray:
    """Whether each 3D point is the visible surface in ``raster`` (within ``tolerance`` mm)."""
    uv = camera.project(points)
    z = camera.to_camera(points)[:, 2]
    iu = np.round(uv).astype(np.int64)
    inside = (iu[:, 0] >= 0) & (iu[:, 0] < camera.width) & (iu[:, 1] >= 0) & (iu[:, 1] < camera.height)
    ok = np.zeros(len(points), bool)
    d = raster.depth[iu[inside, 1], iu[inside, 0]]
    ok[inside] = np.abs(d - z[inside]) <= tolerance
    return ok


def _photograph(rgba: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    """Linear render -> an 8-bit sRGB photograph (with a little sensor noise), as float32."""
    from .._imageio import linear_to_srgb

    rgb = np.clip(rgba[..., :3], 0.0, None)
    if noise > 0:
        rgb = rgb + rng.normal(scale=noise, size=rgb.shape).astype(np.float32) * np.sqrt(rgb + 1e-3)
    srgb = linear_to_srgb(np.clip(rgb, 0.0, 1.0))
    return (np.round(srgb * 255.0) / 255.0).astype(np.float32)


def build_capture(head: HeadModel, strands: Strands, parting: np.ndarray, *, width: int = 2592,
                  height: int = 1944, shell_kind: str = "mesh", camera_noise_deg: float = 0.0,
                  camera_noise_mm: float = 0.0, landmark_noise_px: float = 0.0, sensor_noise: float = 0.01,
                  hair_width: float = 0.08, render_params: dict | None = None, seed: int = 0,
                  backend: str = "auto", views: int = 5, head_masks: bool = False,
                  progress=None) -> tuple[Capture, dict]:
    """Render and assemble a capture (see ``synthetic.capture``); also returns the extra
    ground-truth layers (relative path -> bytes)."""
    from ..render import rasterize_mesh, render_strands
    from ._shell import _shell_volume, hair_shell, shell_traces

    rng = np.random.default_rng(seed)
    mesh = head.mesh
    pts = np.asarray(strands.points, np.float64)
    chin = min(v[1] for v in head.landmarks.values()) if head.landmarks else mesh.vertices[:, 1].min()
    frame = np.vstack([pts, mesh.vertices[mesh.vertices[:, 1] > chin - 10.0]])
    cams = rig_cameras(frame, width=width, height=height, views=views)
    render_params = dict(render_params or {})
    render_params.setdefault("width_mm", hair_width)
    render_params.setdefault("lights", PHOTO_LIGHTS)
    render_params.setdefault("ambient", PHOTO_AMBIENT)
    strands_render = dataclasses.replace(strands, widths=None)  # drawn hair_width wide, not hair-thin

    shown = []
    total = len(cams) + 1
    for k, (name, cam) in enumerate(cams.items()):
        if progress is not None:
            progress(k, total, f"rendering {name}")
        rgba = render_strands(strands_render, cam, head=mesh, backend=backend, seed=seed, **render_params)
        coverage = _hair_coverage(strands_render, cam, mesh, render_params, backend, seed)
        mask = coverage > 0.5
        raster = rasterize_mesh(mesh, cam)
        names = list(head.landmarks)
        p3 = np.array([head.landmarks[n] for n in names], np.float64).reshape(-1, 3)
        uv = cam.project(p3)
        seen = _visible(cam, p3, raster)
        iu = np.clip(np.round(uv).astype(np.int64), 0, [width - 1, height - 1])
        seen &= ~mask[iu[:, 1], iu[:, 0]]  # hidden under hair: nobody can click it
        uv = uv + landmark_noise_px * rng.normal(size=uv.shape)
        lm2d = {n: [float(u), float(v)] for n, (u, v), s in zip(names, uv, seen) if s}
        written = perturb_camera(cam, rng, degrees=camera_noise_deg, mm=camera_noise_mm)
        image = Image(_photograph(rgba, rng, sensor_noise), "sRGB", f"{name}.png")
        # the rest of the head (skin, face, ears, neck down to the mesh's cut): where the
        # head is in front of the background and not under the hair mask
        head_mask = (np.isfinite(raster.depth) & ~mask) if head_masks else None
        shown.append(View(name=name, image=image, camera=written, mask=mask, landmarks=lm2d, head_mask=head_mask))

    if progress is not None:
        progress(total - 1, total, "shell and traces")
    volume = _shell_volume(strands, mesh, edge=2.0, closing=8.0, margin=3.0)
    shell = traces = None
    if shell_kind == "mesh":
        shell = hair_shell(strands, mesh, volume=volume)
    else:
        traces = shell_traces(volume, strands)
    top = cams["top"]
    stroke = top.project(np.asarray(parting, np.float64))
    stroke = stroke + landmark_noise_px * rng.normal(size=stroke.shape)
    capture = Capture(views=tuple(shown), head=mesh, shell=shell, traces=traces,
                      scalp_boundary=np.asarray(head.scalp_boundary, np.float64), parting_view="top",
                      parting_stroke=stroke.astype(np.float64),
                      landmarks={k: [float(x) for x in v] for k, v in head.landmarks.items()})
    return capture, _truth_layers(strands, head)


def _hair_coverage(strands: Strands, camera: Camera, mesh, params: dict, backend: str, seed: int) -> np.ndarray:
    """Hair coverage per pixel, occluded by the head: a render with unit-albedo hair lit only
    by ambient light, over a black head and background."""
    from ..render import render_strands

    flat = dict(params)
    flat.update(hair_color=(1.0, 1.0, 1.0), color_variation=0.0, lights=((0.0, 0.0, -1.0, 0.0),), ambient=1.0, specular=(0.0, 0.0),
                shadow_density=0.0, skin_color=(0.0, 0.0, 0.0), background=(0.0, 0.0, 0.0))
    bare = dataclasses.replace(strands, colors=None, point_colors=None)
    rgba = render_strands(bare, camera, head=mesh, backend=backend, seed=seed, **flat)
    return rgba[..., 0]


def _truth_layers(strands: Strands, head: HeadModel) -> dict:
    """The ground truth as USD layers under ``truth/`` (contracts.md layout)."""
    from ..usd import groom_layers

    layers = groom_layers(strands, head=head.mesh, follicles=truth_follicles(strands, head), name="groom")
    return {f"truth/{k}": v for k, v in layers.items()}
