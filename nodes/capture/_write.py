"""Writing a capture folder (contracts.md, ``hairgraph.capture/1``), in mm and Y up."""

from __future__ import annotations

import json
import pathlib
import re

import numpy as np

from hairgraph import Files, NodeError, atomic_write

from ..types import Capture
from ._load import FORMAT, MANIFEST

__all__ = ["capture_files", "write_capture", "IMAGE_FORMATS", "MESH_FORMATS"]

#: image_format -> (extension, pixel type written). Linear (float) images always go to EXR.
IMAGE_FORMATS = {"png": (".png", "uint8"), "tif": (".tif", "uint16"), "exr": (".exr", "float")}
MESH_FORMATS = ("obj", "ply", "off", "stl")


#: the file stems a view's stem ``s`` takes: its image, mask and head mask
_VIEW_FILES = ("{}", "{}_mask", "{}_head_mask")


def _safe_stem(name: str, taken: set) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "view"
    out, k = stem, 2
    while any(f.format(out).lower() in taken for f in _VIEW_FILES):
        out = f"{stem}_{k}"
        k += 1
    taken.update(f.format(out).lower() for f in _VIEW_FILES)
    return out


def _floats(a) -> list:
    return np.asarray(a, np.float64).tolist()


def capture_files(capture: Capture, *, image_format: str = "png", mesh_format: str = "obj") -> Files:
    """The files of a capture folder holding ``capture``, as :class:`~hairgraph.Files`.

    Parameters
    ----------
    capture : Capture
        The capture (mm, Y up).
    image_format : {"png", "tif", "exr"}
        Photographs in sRGB go to 8-bit PNG or 16-bit TIFF as they are, or to 32-bit float
        EXR linearised (the reader takes float files as linear); linear images always go to
        float EXR. A capture read back shows the same colours; PNG is exact for 8-bit
        sources, EXR for linear ones.
    mesh_format : {"obj", "ply", "off", "stl"}
        Format of ``head`` and ``shell`` (OBJ, PLY and OFF keep float64 positions exactly).

    Returns
    -------
    Files
        ``capture.json``, ``head.<ext>``, ``shell.<ext>`` or ``traces.json`` (each where the
        capture has it), and per view ``<name>.<ext>``, ``<name>_mask.png`` (hair = 255,
        8-bit grey) and ``<name>_head_mask.png`` (head = 255) where the view has them.

    Examples
    --------
    >>> files = capture_files(capture)  # doctest: +SKIP
    >>> "capture.json" in files.names  # doctest: +SKIP
    True
    """
    from .._imageio import encode_image, srgb_to_linear
    from ..mesh import mesh_bytes

    if image_format not in IMAGE_FORMATS:
        raise NodeError(f"image_format must be one of {sorted(IMAGE_FORMATS)}, got {image_format!r}",
                        input="image_format")
    if mesh_format not in MESH_FORMATS:
        raise NodeError(f"mesh_format must be one of {list(MESH_FORMATS)}, got {mesh_format!r}", input="mesh_format")
    if capture.shell is not None and capture.traces is not None:
        raise NodeError("a capture holds at most one of a shell mesh and traces", input="capture")
    files: dict[str, bytes] = {}
    doc: dict = {"format": FORMAT, "units": "mm", "up_axis": "Y"}
    if capture.head is not None:
        doc["head_mesh"] = f"head.{mesh_format}"
        files[doc["head_mesh"]] = mesh_bytes(capture.head, mesh_format)
    if capture.shell is not None:
        doc["hair_shell"] = f"shell.{mesh_format}"
        files[doc["hair_shell"]] = mesh_bytes(capture.shell, mesh_format)
    elif capture.traces is not None:
        doc["hair_traces"] = "traces.json"
        files["traces.json"] = (json.dumps([_floats(t) for t in capture.traces]) + "\n").encode()
    boundary = np.asarray(capture.scalp_boundary, np.float64).reshape(-1, 3)
    if len(boundary):
        doc["scalp_boundary"] = _floats(boundary)
    if capture.parting_view:
        doc["parting"] = {"view": capture.parting_view, "stroke": _floats(capture.parting_stroke)}
    if capture.landmarks:
        doc["landmarks"] = {str(k): _floats(v) for k, v in capture.landmarks.items()}
    views = []
    taken = {"capture", "head", "shell", "traces"}
    for view in capture.views:
        stem = _safe_stem(view.name, taken)
        img = view.image
        ext, dtype = IMAGE_FORMATS["exr" if img.colorspace == "linear" else image_format]
        pixels = img.pixels
        if ext == ".exr" and img.colorspace != "linear":
            # float files are read as linear: store the same colours, linearised
            colour = srgb_to_linear(pixels[..., :3])
            pixels = np.concatenate([colour, pixels[..., 3:]], axis=2) if pixels.shape[2] == 4 else colour
        entry: dict = {"name": view.name, "image": stem + ext}
        files[entry["image"]] = encode_image(pixels, ext, dtype=dtype)
        for key, mask in (("mask", view.mask), ("head_mask", getattr(view, "head_mask", None))):
            if mask is None:
                continue
            mask = np.asarray(mask, bool)
            if mask.shape != (img.height, img.width):
                raise NodeError(f"view {view.name!r}: {key.replace('_', ' ')} is {mask.shape[::-1]} px, image "
                                f"{img.width} x {img.height}", input="capture")
            entry[key] = f"{stem}_{key}.png"
            files[entry[key]] = encode_image(mask.astype(np.float32), ".png", dtype="uint8")
        c = view.camera
        if (c.width, c.height) != (img.width, img.height):
            raise NodeError(f"view {view.name!r}: camera is {c.width} x {c.height} px, image {img.width} x {img.height}",
                            input="capture")
        entry["camera"] = {"K": _floats(c.K), "dist": _floats(c.dist), "R": _floats(c.R), "t": _floats(c.t),
                           "width": int(c.width), "height": int(c.height)}
        if view.landmarks:
            entry["landmarks"] = {str(k): _floats(v) for k, v in view.landmarks.items()}
        views.append(entry)
    doc["views"] = views
    files[MANIFEST] = (json.dumps(doc, indent=2) + "\n").encode()
    return Files.from_mapping(files)


def write_capture(capture: Capture, folder, *, image_format: str = "png", mesh_format: str = "obj") -> pathlib.Path:
    """Write ``capture`` as a capture folder (see :func:`capture_files`); each file is written
    atomically. Returns the folder.

    Examples
    --------
    >>> write_capture(capture, "out/capture")  # doctest: +SKIP
    PosixPath('out/capture')
    """
    folder = pathlib.Path(folder)
    for name, data in capture_files(capture, image_format=image_format, mesh_format=mesh_format).items():
        atomic_write(folder / name, data)
    return folder
