"""Reading a capture folder (contracts.md, ``hairgraph.capture/1``).

Every problem is a :class:`~hairgraph.NodeError` that names the file and the field, as
``<folder>/capture.json: views[2].camera.R: not a rotation ...``.
"""

from __future__ import annotations

import functools
import json
import math
import os
import pathlib
from importlib import resources
from typing import Any

import numpy as np

from hairgraph import HairgraphError, NodeError

from ..types import Camera, Capture, View
from ..mesh import UNIT_SCALE, USD_EXTENSIONS, Z_UP_TO_Y_UP

__all__ = ["load_capture", "capture_schema", "require", "FORMAT", "MANIFEST", "OPTIONAL_FIELDS"]

FORMAT = "hairgraph.capture/1"
MANIFEST = "capture.json"


@functools.lru_cache(maxsize=1)
def capture_schema() -> dict:
    """The JSON Schema (2020-12) of ``capture.json``."""
    return json.loads(resources.files(__package__).joinpath("capture.schema.json").read_text())


def pointer(path) -> str:
    """A JSON location as ``views[2].camera.R`` ("(root)" for the document itself)."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(root)"


class _Reader:
    """Loads one capture folder; ``fail`` builds the errors."""

    def __init__(self, folder: pathlib.Path, *, clean: bool) -> None:
        self.folder = folder
        self.manifest = folder / MANIFEST
        self.clean = clean
        self.units = "mm"
        self.up_axis = "Y"
        self.scale = 1.0
        self.rotate = False

    def fail(self, where, message: str, file: pathlib.Path | str | None = None) -> NodeError:
        loc = pointer(where) if not isinstance(where, str) else where
        target = f" {file}:" if file is not None else ""
        return NodeError(f"{self.manifest}: {loc}:{target} {message}", input="path")

    # ------------------------------------------------------------------ paths

    def resolve(self, where, rel: str) -> pathlib.Path:
        """The file a manifest path names, refusing paths that leave the folder."""
        if "\0" in rel:
            raise self.fail(where, f"path {rel!r} contains a NUL character")
        if rel.startswith(("/", "\\")) or (len(rel) > 1 and rel[1] == ":") or os.path.isabs(rel):
            raise self.fail(where, f"absolute path {rel!r}: paths must be relative to the capture folder")
        parts = rel.replace("\\", "/").split("/")
        if ".." in parts:
            raise self.fail(where, f"path {rel!r} leaves the capture folder ('..' is not allowed)")
        path = self.folder.joinpath(*parts)
        real_root = self.folder.resolve()
        real = path.resolve()
        if real != real_root and real_root not in real.parents:
            raise self.fail(where, f"path {rel!r} leaves the capture folder (a symbolic link points to {real})")
        if not path.is_file():
            raise self.fail(where, "file not found", path)
        return path

    # ------------------------------------------------------------------ geometry

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Capture coordinates to mm, Y up."""
        p = np.asarray(points, np.float64) * self.scale
        return p @ Z_UP_TO_Y_UP.T if self.rotate else p

    def mesh(self, where, rel: str):
        from ..mesh import load_mesh

        path = self.resolve(where, rel)
        usd = path.suffix.lower() in USD_EXTENSIONS
        units = None if usd else self.units
        up = None if usd else self.up_axis
        try:
            return load_mesh(path, clean=self.clean, units=units, up_axis=up)
        except NodeError as e:
            raise self.fail(where, e.reason) from None

    def traces(self, where, rel: str) -> tuple:
        path = self.resolve(where, rel)
        data = self.json_file(where, path)
        if not isinstance(data, list) or not data:
            raise self.fail(where, "traces must be a non-empty JSON list of 3D polylines [[[x, y, z], ...], ...]", path)
        out = []
        for i, line in enumerate(data):
            try:
                arr = np.asarray(line, np.float64)
            except (TypeError, ValueError):
                arr = np.zeros((0,))
            if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) < 2:
                raise self.fail(where, f"[{i}] must be a polyline of at least 2 points [x, y, z]", path)
            if not np.all(np.isfinite(arr)):
                raise self.fail(where, f"[{i}] holds a non-finite coordinate", path)
            out.append(self.to_world(arr))
        return tuple(out)

    def json_file(self, where, path: pathlib.Path) -> Any:
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise self.fail(where, f"unreadable ({e})", path) from None
        try:
            return json.loads(text)
        except json.JSONDecodeError as e:
            raise self.fail(where, f"not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})", path) from None
        except RecursionError:
            raise self.fail(where, "not valid JSON here (nested too deeply)", path) from None

    # ------------------------------------------------------------------ views

    def camera_arrays(self, where: list, cam: dict) -> dict:
        K = np.asarray(cam["K"], np.float64)
        if K.shape != (3, 3):
            raise self.fail(where + ["K"], f"must be a 3 x 3 matrix, got shape {K.shape}")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or np.any(K[1:, 0] != 0) or K[2, 1] != 0 or K[2, 2] != 1:
            raise self.fail(where + ["K"], "must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
        dist = np.asarray(cam.get("dist", []), np.float64).reshape(-1)
        if len(dist) not in (0, 4, 5):
            raise self.fail(where + ["dist"], f"must hold 4 or 5 coefficients (k1, k2, p1, p2[, k3]), got {len(dist)}")
        out = {"K": K, "dist": dist}
        if "R" in cam:
            R = np.asarray(cam["R"], np.float64)
            if R.shape != (3, 3):
                raise self.fail(where + ["R"], f"must be a 3 x 3 matrix, got shape {R.shape}")
            deviation = float(np.abs(R @ R.T - np.eye(3)).max())
            det = float(np.linalg.det(R))
            if deviation > 1e-4 or det < 0:
                raise self.fail(where + ["R"], f"not a rotation (|R R^T - I| = {deviation:.3g}, det = {det:.3g})")
            if deviation > 1e-12:  # printed with few digits: take the nearest rotation
                u, _, vt = np.linalg.svd(R)
                R = u @ vt
            t = np.asarray(cam["t"], np.float64).reshape(3) * self.scale
            if self.rotate:  # X' = M X: x_c = R X + t = (R M^-1) X' + t
                R = R @ Z_UP_TO_Y_UP.T
            out.update(R=R, t=t)
        return out

    def view(self, i: int, doc: dict, landmarks3d: dict) -> tuple[View, float | None]:
        from .._imageio import read_image, read_pixels

        where = ["views", i]
        image_path = self.resolve(where + ["image"], doc["image"])
        cam_doc = doc.get("camera") or {}
        if "width" in cam_doc or "height" in cam_doc:  # the header against the camera, before decoding
            from .._imageio import image_size

            try:
                w0, h0, _ = image_size(image_path)
            except HairgraphError as e:
                raise self.fail(where + ["image"], str(e).replace(f"{image_path}: ", ""), image_path) from None
            for key, size in (("width", w0), ("height", h0)):
                if key in cam_doc and cam_doc[key] != size:
                    raise self.fail(where + ["camera", key], f"camera is for a {key} of {cam_doc[key]} px but the "
                                    f"image {doc['image']} has {size} px", image_path)
        try:
            image = read_image(image_path, source=doc["image"])
        except HairgraphError as e:
            raise self.fail(where + ["image"], str(e).replace(f"{image_path}: ", ""), image_path) from None
        h, w = image.height, image.width
        masks = {}
        for key in ("mask", "head_mask"):
            if key not in doc:
                masks[key] = None
                continue
            mask_path = self.resolve(where + [key], doc[key])
            try:
                pixels, _ = read_pixels(mask_path)
            except HairgraphError as e:
                raise self.fail(where + [key], str(e).replace(f"{mask_path}: ", ""), mask_path) from None
            if pixels.shape[:2] != (h, w):
                raise self.fail(where + [key], f"{key.replace('_', ' ')} is {pixels.shape[1]} x {pixels.shape[0]} "
                                f"px but the image {doc['image']} is {w} x {h}", mask_path)
            colour = pixels[..., :3] if pixels.shape[2] >= 3 else pixels[..., :1]  # alpha is not hair
            masks[key] = np.any(colour != 0, axis=2)
        mask = masks["mask"]
        landmarks2d = {name: [float(u), float(v)] for name, (u, v) in doc.get("landmarks", {}).items()}
        cam_doc = doc.get("camera")
        if cam_doc is None:
            if landmarks2d:
                raise self.fail(where + ["camera"], "a view with 2D landmarks still needs camera.K (the pose is "
                                "solved from the landmarks, the intrinsics are not)")
            raise self.fail(where, "a view needs a camera (K, R, t) or camera.K with 2D landmarks")
        cam = self.camera_arrays(where + ["camera"], cam_doc)
        for key, size in (("width", w), ("height", h)):
            if key in cam_doc and cam_doc[key] != size:
                raise self.fail(where + ["camera", key], f"camera is for a {key} of {cam_doc[key]} px but the image "
                                f"{doc['image']} has {size} px", image_path)
        cx, cy = cam["K"][0, 2], cam["K"][1, 2]
        if not (-0.5 <= cx <= w - 0.5 and -0.5 <= cy <= h - 0.5):
            raise self.fail(where + ["camera", "K"], f"principal point ({cx:g}, {cy:g}) lies outside the "
                            f"{w} x {h} image {doc['image']}: the image size disagrees with the camera", image_path)
        rms = None
        if "R" in cam:
            camera = Camera(cam["K"], cam["dist"], cam["R"], cam["t"], w, h)
        else:
            if not landmarks2d:
                raise self.fail(where, "a view needs a camera (K, R, t) or camera.K with 2D landmarks")
            from ..camera import solve_pnp

            names = sorted(n for n in landmarks2d if n in landmarks3d)
            X = np.array([landmarks3d[n] for n in names], np.float64).reshape(-1, 3)
            x = np.array([landmarks2d[n] for n in names], np.float64).reshape(-1, 2)
            if len(names) < 4:
                unknown = sorted(set(landmarks2d) - set(landmarks3d))
                extra = f" ({', '.join(unknown)} have no 3D position in landmarks)" if unknown else ""
                raise self.fail(where + ["landmarks"], f"solving the camera pose needs at least 4 landmarks known in "
                                f"3D, got {len(names)}{extra}")
            try:
                camera, rms = solve_pnp(cam["K"], cam["dist"], X, x, w, h)
            except NodeError as e:
                raise self.fail(where + ["landmarks"], e.reason) from None
        return View(doc["name"], image, camera, mask, landmarks2d, masks["head_mask"]), rms


def _schema_message(error) -> str:
    """A schema violation in words a user can act on."""
    schema, instance = error.schema, error.instance
    if error.validator == "not" and not error.absolute_path:
        return "at most one of hair_shell (a mesh) and hair_traces (a JSON file of polylines) may be given"
    if error.validator in ("minItems", "maxItems") and isinstance(schema, dict) and "prefixItems" in schema:
        n = len(schema["prefixItems"])
        shape = f"a {n} x 3 matrix of numbers" if all("$ref" in p for p in schema["prefixItems"]) else f"{n} numbers"
        return f"must be {shape}, got {json.dumps(instance)}"
    if error.validator == "additionalProperties" and isinstance(instance, dict):
        known = list(schema.get("properties", {}))
        extra = sorted(k for k in instance if k not in known and not k.startswith("x-"))
        return (f"unknown propert{'y' if len(extra) == 1 else 'ies'} {', '.join(map(repr, extra))} (known: "
                f"{', '.join(known)}; names starting with 'x-' are free)")
    return error.message


def _first_non_finite(value, path=()):
    if isinstance(value, float) and not math.isfinite(value):
        return list(path)
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return None
    for k, v in items:
        found = _first_non_finite(v, path + (k,))
        if found is not None:
            return found
    return None


#: a view whose photograph the head covers less of than this (pixels across) sees nothing of it
MIN_HEAD_PIXELS = 8.0


def _check_head_in_view(reader, i: int, view, head, what: str = "head mesh") -> None:
    """The head must lie in front of a view's camera and cover some of its photograph:
    a degenerate pose (t = 0: the camera at the origin, inside the head; a camera 1e308 mm
    away) otherwise runs on with no hair seen in that view. ``head`` is the head mesh, or
    the shell's when the capture has no head (``what`` names it)."""
    depth = view.camera.to_camera(head.vertices)[:, 2]
    behind = int(np.count_nonzero(~(depth > 0)))
    # a head mesh may reach past a close camera (a neck, a torso): a quarter is a camera inside
    if behind > len(depth) // 4:
        raise reader.fail(["views", i, "camera"],
                          f"view {view.name!r}: {behind} of {len(depth)} {what} vertices lie behind the camera "
                          f"(is the camera inside the head, or its pose wrong?)")
    with np.errstate(all="ignore"):
        px = view.camera.project(head.vertices[depth > 0])
    finite = np.all(np.isfinite(px), axis=1)
    cam = view.camera
    lo, hi = (px[finite].min(axis=0), px[finite].max(axis=0)) if finite.any() else (np.zeros(2), np.zeros(2))
    size = float(np.max(hi - lo)) if finite.all() else 0.0
    if not size >= MIN_HEAD_PIXELS:
        raise reader.fail(["views", i, "camera"],
                          f"view {view.name!r}: the {what.replace(' mesh', '')} projects {size:.3g} px across in its {cam.width} x "
                          f"{cam.height} photograph: the camera's pose or intrinsics are wrong")


#: parting strokes longer than this are used, with a warning
MAX_STROKE_POINTS = 100_000


def load_capture(folder, *, clean: bool = True, ctx=None) -> Capture:
    """Read a capture folder into a :class:`~hairgraph.nodes.types.Capture` (mm, Y up).

    Parameters
    ----------
    folder : path-like
        The capture folder (or its ``capture.json``).
    clean : bool
        Repair the head and shell meshes (:func:`hairgraph.nodes.mesh.clean_mesh`).
    ctx : Context, optional
        For progress and log messages.

    Returns
    -------
    Capture

    Raises
    ------
    NodeError
        For every problem, naming the file and the field (``views[2].camera.R``): a missing
        or unreadable file, a manifest that breaks the schema, a bad camera matrix, a view
        with neither a camera nor landmarks, a path leaving the folder, an image or mask
        whose size disagrees with its camera or image, a degenerate landmark set.

    Notes
    -----
    Paper §2 (the inputs). Lengths are scaled from ``units`` to mm; a Z-up capture is turned
    by M: (x, y, z) -> (x, z, -y), cameras with it (R' = R M^-1, t' = t). Views with K and
    2D landmarks but no R, t get their pose from :func:`hairgraph.nodes.camera.solve_pnp`.

    ``head_mesh``, ``hair_shell`` / ``hair_traces``, ``scalp_boundary`` and ``parting`` are
    optional (issue 16: a capture of photographs, masks and cameras alone): a missing one is
    ``head`` None, ``shell`` and ``traces`` None, ``scalp_boundary`` (0, 3), ``parting_view``
    ""; a node that needs one asks :func:`require`, which names the missing field. Each view
    is checked to see the head mesh (else the hair shell) when the capture has one.

    Examples
    --------
    >>> capture = load_capture("captures/anna")  # doctest: +SKIP
    >>> capture.head is None  # photographs, masks and cameras only  # doctest: +SKIP
    True
    """
    import jsonschema

    folder = pathlib.Path(folder)
    if folder.name == MANIFEST and folder.is_file():
        folder = folder.parent
    if not folder.is_dir():
        raise NodeError(f"{folder}: capture folder not found", input="path")
    reader = _Reader(folder, clean=clean)
    if not reader.manifest.is_file():
        raise NodeError(f"{reader.manifest}: file not found (a capture folder holds a {MANIFEST})", input="path")
    real_manifest = reader.manifest.resolve()
    if real_manifest.parent != folder.resolve():
        raise NodeError(f"{reader.manifest}: the manifest leaves the capture folder (a symbolic link points to "
                        f"{real_manifest})", input="path")
    doc = reader.json_file("(root)", reader.manifest)
    from hairgraph._graph import json_value_problems

    deep = [path for path, message in json_value_problems(doc, max_depth=32) if message.startswith("nested")]
    if deep:
        raise reader.fail(list(deep[0]), "nested more than 32 levels deep (not a capture manifest)")
    bad = _first_non_finite(doc)
    if bad is not None:
        raise reader.fail(bad, "numbers must be finite (NaN and Infinity are not allowed)")
    if isinstance(doc, dict) and doc.get("format") not in (None, FORMAT):
        raise reader.fail(["format"], f"unsupported format {doc.get('format')!r} (this reader knows {FORMAT!r})")
    validator = jsonschema.Draft202012Validator(capture_schema())
    error = jsonschema.exceptions.best_match(validator.iter_errors(doc))
    if error is not None:
        raise reader.fail(list(error.absolute_path), _schema_message(error))

    reader.units = doc.get("units", "mm")
    reader.up_axis = doc.get("up_axis", "Y")
    reader.scale = UNIT_SCALE[reader.units]
    reader.rotate = reader.up_axis == "Z"
    names = [v["name"] for v in doc["views"]]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise reader.fail(["views", i, "name"], f"view name {n!r} is used twice")
    parting = doc.get("parting")
    if parting is not None and parting["view"] not in names:
        raise reader.fail(["parting", "view"], f"no view is called {parting['view']!r} (views: {', '.join(names)})")

    landmarks = {n: reader.to_world(np.array(p, np.float64)[None])[0].tolist()
                 for n, p in doc.get("landmarks", {}).items()}

    for i, vdoc in enumerate(doc["views"]):  # cheap checks first, before meshes and images load
        if "camera" in vdoc:
            reader.camera_arrays(["views", i, "camera"], vdoc["camera"])
    head = reader.mesh(["head_mesh"], doc["head_mesh"]) if "head_mesh" in doc else None
    shell = reader.mesh(["hair_shell"], doc["hair_shell"]) if "hair_shell" in doc else None
    traces = reader.traces(["hair_traces"], doc["hair_traces"]) if "hair_traces" in doc else None
    boundary = reader.to_world(np.array(doc.get("scalp_boundary", np.zeros((0, 3))), np.float64).reshape(-1, 3))
    # the head in view: the head mesh, else the shell (a capture of photographs alone: not checked here)
    seen, seen_as = (head, "head mesh") if head is not None else (shell, "hair shell")

    views = []
    for i, vdoc in enumerate(doc["views"]):
        view, rms = reader.view(i, vdoc, landmarks)
        shared = sorted(n for n in view.landmarks if n in landmarks)
        if shared:
            depth = view.camera.to_camera(np.array([landmarks[n] for n in shared]))[:, 2]
            behind = [n for n, z in zip(shared, depth) if not z > 0]
            if behind:
                raise reader.fail(["views", i, "camera"],
                                  f"view {view.name!r}: landmark(s) {', '.join(behind[:5])}"
                                  f"{' ...' if len(behind) > 5 else ''} lie behind the camera, which sees them in "
                                  f"its photograph (is the camera inside the head, or its pose wrong?)")
        if seen is not None and len(seen.vertices):
            _check_head_in_view(reader, i, view, seen, seen_as)
        if ctx is not None:
            if rms is not None:
                ctx.log.info("view %s: pose solved from %d landmarks, RMS reprojection error %.3f px",
                             view.name, len(shared), rms)
            elif shared:  # a given camera: say how well it agrees with the landmarks
                from ..camera import reprojection_rms

                err = reprojection_rms(view.camera, np.array([landmarks[n] for n in shared]),
                                       np.array([view.landmarks[n] for n in shared]))
                log = ctx.log.warning if err > 5.0 else ctx.log.info
                log("view %s: the given camera reprojects %d landmarks with an RMS error of %.3f px",
                    view.name, len(shared), err)
        views.append(view)
        if ctx is not None:
            ctx.progress(i + 1, len(doc["views"]), f"view {view.name}")
    stroke = np.array(parting["stroke"], np.float64) if parting else np.zeros((0, 2))
    if len(stroke) > MAX_STROKE_POINTS and ctx is not None:
        ctx.log.warning("the parting stroke has %d points (more than %d): it is used as drawn, which is slow "
                        "and no more accurate; resample it to a point every few pixels", len(stroke),
                        MAX_STROKE_POINTS)
    return Capture(tuple(views), head, shell, traces, boundary, parting["view"] if parting else "", stroke,
                   landmarks)



#: the optional top-level fields of a capture, by manifest name -> what a missing one is
OPTIONAL_FIELDS = {
    "head_mesh": "head None",
    "hair_shell": "shell None",
    "hair_traces": "traces None",
    "scalp_boundary": "scalp_boundary of shape (0, 3)",
    "parting": "parting_view '' and parting_stroke of shape (0, 2)",
}


def require(capture: Capture, field: str, *, input: str = "capture", why: str = ""):
    """A capture's optional field, or a :class:`~hairgraph.NodeError` naming it when absent.

    Parameters
    ----------
    capture : Capture
        The capture.
    field : {"head_mesh", "hair_shell", "hair_traces", "hair_shell or hair_traces", "scalp_boundary", "parting"}
        The field by its name in ``capture.json``.
    input : str
        The node's input (or parameter) the capture came in by, for the error.
    why : str
        What the node needs it for, appended to the error (``"to orient by"``).

    Returns
    -------
    object
        ``head_mesh``: the head :class:`~hairgraph.nodes.types.Mesh`; ``hair_shell``: the
        shell mesh; ``hair_traces``: the tuple of polylines; ``hair_shell or hair_traces``:
        whichever is given; ``scalp_boundary``: the (B, 3) loop; ``parting``:
        ``(view name, (P, 2) stroke)``.

    Raises
    ------
    NodeError
        ``input 'capture': the capture has no head_mesh (...)``; the engine adds the node,
        so the message names the node, the input and the field.

    Examples
    --------
    >>> from hairgraph import NodeError
    >>> from hairgraph.nodes.types import Capture
    >>> bare = Capture((), None, None, None, np.zeros((0, 3)), "", np.zeros((0, 2)))
    >>> try:
    ...     require(bare, "head_mesh", why="for the head output")
    ... except NodeError as e:
    ...     print(e)
    input 'capture': the capture has no head_mesh (for the head output; a capture of photographs alone leaves it out: add one to capture.json)
    """
    if field == "head_mesh":
        value = capture.head
    elif field == "hair_shell":
        value = capture.shell
    elif field == "hair_traces":
        value = capture.traces or None
    elif field == "hair_shell or hair_traces":
        value = capture.shell if capture.shell is not None else (capture.traces or None)
    elif field == "scalp_boundary":
        b = np.asarray(capture.scalp_boundary, np.float64).reshape(-1, 3)
        value = b if len(b) >= 3 else None
    elif field == "parting":
        value = (capture.parting_view, capture.parting_stroke) if capture.parting_view else None
    else:
        raise ValueError(f"unknown capture field {field!r}")
    if value is None:
        lead = f"{why}; " if why else ""
        raise NodeError(f"the capture has no {field} ({lead}a capture of photographs alone leaves it out: add one "
                        f"to capture.json)", input=input)
    return value
