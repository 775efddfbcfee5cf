"""Hair masks of views: the capture's own mask, else the shell's silhouette through the
view's camera (rasterised with :func:`hairgraph.nodes.render.rasterize_mesh`)."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError
from hairgraph.nodes.types import Image, Mesh, View

__all__ = ["view_hair_mask", "image_mask", "mask_image", "display_gray"]


def view_hair_mask(view: View, shell: Mesh | None, *, close: int = 0, input_name: str = "shell") -> np.ndarray:
    """Bool H x W hair mask of a view: ``view.mask`` when the capture has one (closed by
    ``close`` pixels: coverage masks of strands have gaps between the strands), else the pixels
    the shell covers in the view's camera."""
    h, w = view.image.height, view.image.width
    if view.mask is not None:
        m = np.asarray(view.mask)
        if m.shape[:2] != (h, w):
            raise NodeError(f"view {view.name!r}: mask is {m.shape[1]} x {m.shape[0]} px but the image is "
                            f"{w} x {h}", input="capture")
        m = (m.reshape(h, w) != 0) if m.ndim == 2 or m.shape[2] == 1 else np.any(m != 0, axis=2)
        if close > 0:
            import cv2

            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * close + 1, 2 * close + 1))
            # (OpenCV's default border neither grows nor shrinks the mask at the frame)
            m = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_CLOSE, k) != 0
        return m
    if shell is None:
        raise NodeError(f"view {view.name!r} has no hair mask and no shell is available to project "
                        "(connect a shell, e.g. from shell.from_traces)", input=input_name)
    from hairgraph.nodes.render import rasterize_mesh

    raster = rasterize_mesh(shell, view.camera)
    face = raster.face
    if face.shape != (h, w):
        raise NodeError(f"view {view.name!r}: camera is {view.camera.width} x {view.camera.height} px but "
                        f"the image is {w} x {h}", input="capture")
    return face >= 0


def image_mask(mask: Image | None, shape: tuple[int, int], *, input_name: str = "mask") -> np.ndarray | None:
    """A mask port (Image, non-zero = hair) as bool H x W, checked against ``shape``."""
    if mask is None:
        return None
    m = mask.pixels
    if m.shape[:2] != tuple(shape):
        raise NodeError(f"mask is {m.shape[1]} x {m.shape[0]} px but the image is {shape[1]} x {shape[0]}",
                        input=input_name)
    return np.any(m != 0, axis=2)


def mask_image(binary: np.ndarray, source: str = "") -> Image:
    """A bool H x W array as a single-channel 0/1 float Image."""
    return Image(np.ascontiguousarray(np.asarray(binary, np.float32)[..., None]), "linear", source)


def display_gray(image: Image) -> np.ndarray:
    """Luminance H x W as a photograph stores it (sRGB-encoded): linear images (EXR) are
    encoded first, so thresholds such as the paper's t = 40 mean the same for every file."""
    g = image.gray()
    if image.colorspace == "linear":
        from hairgraph.nodes._imageio import linear_to_srgb

        g = linear_to_srgb(g)
    return np.ascontiguousarray(g, np.float32)
