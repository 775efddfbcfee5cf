"""Image files through OpenImageIO: read any format it reads, write PNG / EXR / TIFF / JPEG.

Pixels inside hairgraph are float32 H x W x C. Integer files are scaled to [0, 1] (8-bit by
255, 16-bit by 65535); float files are taken as they are.
"""

from __future__ import annotations

import os
import pathlib
import tempfile

import numpy as np

from hairgraph import HairgraphError

__all__ = ["image_size", "read_pixels", "read_image", "write_image", "encode_image", "linear_to_srgb", "srgb_to_linear"]

_INTEGER_FORMATS = {"uint8": 255.0, "uint16": 65535.0, "uint32": 4294967295.0, "int8": 127.0, "int16": 32767.0}


def image_size(path: os.PathLike | str) -> tuple[int, int, int]:
    """``(width, height, channels)`` from an image file's header, without decoding its
    pixels. Raises :class:`HairgraphError` naming the file when it is missing or unreadable."""
    import OpenImageIO as oiio

    path = pathlib.Path(path)
    if not path.is_file():
        raise HairgraphError(f"{path}: image file not found")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise HairgraphError(f"{path}: not a readable image ({oiio.geterror() or 'unknown format'})")
    try:
        spec = inp.spec()
        return int(spec.width), int(spec.height), int(spec.nchannels)
    finally:
        inp.close()


def read_pixels(path: os.PathLike | str) -> tuple[np.ndarray, str]:
    """Read an image file. Returns float32 pixels H x W x C and the stored pixel format
    (``"uint8"``, ``"uint16"``, ``"half"``, ``"float"``...). Raises :class:`HairgraphError`
    naming the file when it is missing or unreadable, or when decoding it would take more
    than the memory budget (:func:`hairgraph.check_memory`; the size is read from the
    header first: a small file may declare a huge image)."""
    import OpenImageIO as oiio

    from hairgraph import NodeError, check_memory

    path = pathlib.Path(path)
    if not path.is_file():
        raise HairgraphError(f"{path}: image file not found")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise HairgraphError(f"{path}: not a readable image ({oiio.geterror() or 'unknown format'})")
    try:
        spec = inp.spec()
        fmt = str(spec.format)
        if spec.width <= 0 or spec.height <= 0 or spec.nchannels <= 0:
            raise HairgraphError(f"{path}: the image declares {spec.width} x {spec.height} px, {spec.nchannels} "
                                 f"channel(s)")
        # float32 pixels plus the decoder's own buffer of the stored format
        need = float(spec.width) * spec.height * spec.nchannels * (4 + max(1, int(spec.format.size())))
        try:
            check_memory(need, what=f"decoding the {spec.width} x {spec.height} x {spec.nchannels} image")
        except NodeError as e:
            raise HairgraphError(f"{path}: {e.reason}") from None
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        if pixels is None:
            raise HairgraphError(f"{path}: could not read pixels ({inp.geterror()})")
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return np.ascontiguousarray(pixels), fmt


def read_image(path: os.PathLike | str, *, source: str = ""):
    """Read an image file as a :class:`~hairgraph.nodes.types.Image` (sRGB unless the file is
    float, which is taken as linear)."""
    from .types import Image

    pixels, fmt = read_pixels(path)
    colorspace = "linear" if fmt in ("half", "float", "double") else "sRGB"
    return Image(pixels, colorspace, source or pathlib.Path(path).name)


def write_image(path: os.PathLike | str, pixels: np.ndarray, *, dtype: str | None = None) -> None:
    """Write pixels (H x W or H x W x C float) to ``path``; the format follows the extension.
    ``dtype`` defaults to ``uint8`` for PNG/JPEG, ``half`` for EXR, ``uint16`` for TIFF. Values
    are written as given (convert linear to sRGB first for display formats). Atomic: a
    temporary file is renamed into place."""
    import OpenImageIO as oiio

    path = pathlib.Path(path)
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    ext = path.suffix.lower()
    if dtype is None:
        dtype = {".png": "uint8", ".jpg": "uint8", ".jpeg": "uint8", ".exr": "half", ".tif": "uint16",
                 ".tiff": "uint16"}.get(ext, "uint8")
    if dtype in _INTEGER_FORMATS:
        pixels = np.clip(pixels, 0.0, 1.0)
    buf = oiio.ImageBuf(np.ascontiguousarray(pixels))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=ext, dir=path.parent, prefix=".tmp-")
    os.close(fd)
    try:
        if not buf.write(tmp, dtype):
            raise HairgraphError(f"{path}: could not write image ({buf.geterror()})")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def encode_image(pixels: np.ndarray, ext: str = ".png", *, dtype: str | None = None) -> bytes:
    """The bytes of an image file of format ``ext`` holding ``pixels`` (for artefacts)."""
    with tempfile.TemporaryDirectory(prefix="hairgraph-img-") as d:
        p = pathlib.Path(d) / f"image{ext}"
        write_image(p, pixels, dtype=dtype)
        return p.read_bytes()


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1) on linear values."""
    x = np.clip(np.asarray(x, np.float32), 0.0, None)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(np.float32)


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    """Inverse of :func:`linear_to_srgb`."""
    x = np.asarray(x, np.float32)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4)).astype(np.float32)
