"""The hair region Omega_1 as a labelled voxel grid (paper §4.3, §6.2)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from hairgraph import Context, NodeError, Range, node

from ..types import (VOXEL_HAIR, VOXEL_HEAD, VOXEL_SCALP, VOXEL_SURFACE, Mesh, SurfaceRegion,
                     VoxelGrid)
from ._solid import voxelize_solid

__all__ = ["hair_region", "head_center", "shell_band"]


def head_center(head: Mesh, *, resolution: int = 96) -> np.ndarray:
    """The centroid of the volume a head mesh encloses (open boundaries capped).

    Computed from a voxelisation with ``resolution`` voxels along the longest side, so it is
    indifferent to the winding (inward-wound scans give the same centre).
    """
    lo, hi = head.bounds()
    edge = float(np.max(hi - lo)) / resolution
    if edge <= 0:
        raise NodeError("the head mesh has no extent", input="head")
    shape = np.ceil((hi - lo) / edge).astype(int) + 1
    solid = voxelize_solid(head, lo, edge, shape)
    idx = np.argwhere(solid)
    if len(idx) == 0:
        raise NodeError("the head mesh encloses no volume (is it a mesh of a head?)", input="head")
    return lo + edge * idx.mean(axis=0)


def shell_band(labels: np.ndarray, voxels: int) -> np.ndarray:
    """The hair voxels within ``voxels`` voxel edges of the outside (voxels neither hair nor
    head: the shell side, not the scalp side).

    Parameters
    ----------
    labels : (X, Y, Z) uint8 array
        ``VOXEL_*`` bits (a :class:`~hairgraph.nodes.types.VoxelGrid`'s ``labels``).
    voxels : int
        Band width in voxel edges; 0 gives an empty band.

    Returns
    -------
    (X, Y, Z) bool array

    Notes
    -----
    The distance is a dilation alternating 6- and 26-connected steps, within 7% of the
    Euclidean one in every direction, to a voxel (an exact distance transform of a 35 M-voxel grid costs
    seconds; these steps a fraction of one). ``strands.grow``'s ``inset`` and
    ``strands.interpolate``'s take this band out of the region their strands keep to.

    Examples
    --------
    >>> labels = np.zeros((7, 1, 1), np.uint8); labels[1:6] = VOXEL_HAIR; labels[3] |= VOXEL_HEAD
    >>> shell_band(labels, 1)[:, 0, 0].astype(int).tolist()
    [0, 1, 0, 0, 0, 1, 0]
    """
    from scipy import ndimage

    labels = np.asarray(labels)
    hair = (labels & VOXEL_HAIR) != 0
    outside = (labels & (VOXEL_HAIR | VOXEL_HEAD)) == 0
    if voxels <= 0:
        return np.zeros(labels.shape, bool)
    for i in range(int(voxels)):
        outside = ndimage.binary_dilation(outside, structure=ndimage.generate_binary_structure(3, 1 + 2 * (i % 2)))
    return outside & hair


def _six_neighbour_any(mask: np.ndarray) -> np.ndarray:
    """Voxels with at least one of their 6 face neighbours in ``mask`` (grid border: none)."""
    out = np.zeros_like(mask)
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    out[:, :, 1:] |= mask[:, :, :-1]
    out[:, :, :-1] |= mask[:, :, 1:]
    return out


def _surface_samples(mesh: Mesh, faces: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points on the given faces about ``spacing`` apart (barycentric grids), and their face."""
    v = mesh.vertices[mesh.faces[faces]]
    longest = np.max(np.linalg.norm(v - np.roll(v, 1, axis=1), axis=2), axis=1)
    n = np.clip(np.ceil(longest / spacing), 1, 64).astype(np.int64)
    pts, owner = [v.mean(axis=1)], [faces]
    for level in np.unique(n[n > 1]):
        sel = np.flatnonzero(n == level)
        i, j = np.meshgrid(np.arange(level + 1), np.arange(level + 1), indexing="ij")
        keep = i + j <= level
        w = np.stack([i[keep], j[keep]], 1) / level
        tri = v[sel]
        p = tri[:, None, 0] + w[None, :, 0, None] * (tri[:, None, 1] - tri[:, None, 0]) \
            + w[None, :, 1, None] * (tri[:, None, 2] - tri[:, None, 0])
        pts.append(p.reshape(-1, 3))
        owner.append(np.repeat(faces[sel], len(w)))
    return np.concatenate(pts), np.concatenate(owner)


#: bytes per voxel that building a hair region grid takes at its peak (measured: 27 with
#: normals="center" on a 279^3 grid; rounded up)
VOXEL_BYTES = 32


@node("voxels.hair_region", version=1)
def hair_region(head: Mesh, shell: Mesh, scalp: SurfaceRegion | None = None, *,
                edge: Annotated[float, Range(0.05, 50.0)] = 1.0,
                normals: Literal["center", "distance"] = "center",
                margin: Annotated[int, Range(1, 64)] = 2,
                ctx: Context) -> VoxelGrid:
    """The hair region Omega_1: voxels inside the shell and outside the head, labelled.

    Parameters
    ----------
    head : Mesh
        The head surface (open at the neck or eyes is fine: openings are capped).
    shell : Mesh
        The outer hair surface; an open shell (a cap) is closed across its openings.
    scalp : SurfaceRegion, optional
        The follicle region on the head. When given, only hair voxels next to the head
        whose nearest head point lies in the region get the SCALP bit; otherwise every hair
        voxel next to the head does.
    edge : float
        Voxel edge epsilon in mm (paper: 1 mm).
    normals : {"center", "distance"}
        Outward normal per hair voxel: ``"center"`` the unit vector from the head centre
        (paper §6.2, N(i,j,k)); ``"distance"`` the gradient of the Euclidean distance to the
        head (points straight away from the nearest scalp; falls back to ``"center"`` where
        the gradient vanishes). On grids over 4 M voxels the distance field is computed on
        every second voxel.
    margin : int
        Voxels of empty border around the shell's bounding box (at least 1, so that every
        shell-side voxel has an outside neighbour).

    Returns
    -------
    VoxelGrid
        Labels (VOXEL_HAIR; VOXEL_SURFACE: a hair voxel 6-adjacent to a voxel outside the
        shell; VOXEL_SCALP: a hair voxel 6-adjacent to a head voxel; VOXEL_HEAD: inside the
        head), unit outward normals on hair voxels and the head centre.

    Notes
    -----
    Paper §4.3: the flow voxels cover the region between the head and the shell, their
    surface voxels are those next to the shell. Inside tests use scanline parity along Z
    (:func:`hairgraph.nodes.voxels.voxelize_solid`), which needs no consistent winding.
    The head centre is the centroid of the volume the (capped) head encloses.

    Examples
    --------
    >>> grid = hair_region(head_mesh, shell_mesh, edge=2.0)   # doctest: +SKIP
    >>> int((grid.labels & VOXEL_HAIR).astype(bool).sum())    # doctest: +SKIP
    """
    for name, m in (("head", head), ("shell", shell)):
        if len(m.faces) == 0:
            raise NodeError(f"the {name} mesh has no faces", input=name)
    if scalp is not None and len(scalp.faces) != len(head.faces):
        raise NodeError(f"the scalp region masks {len(scalp.faces)} faces but the head has {len(head.faces)}: "
                        "it must be a region of this head mesh", input="scalp")
    lo, hi = shell.bounds()
    # the shell's bounding box falls on voxel faces, not on voxel centres
    origin = lo - (margin - 0.5) * edge
    shape = tuple(int(s) for s in np.maximum(np.ceil((hi - lo) / edge - 1e-9), 1).astype(int) + 2 * margin)
    n_voxels = float(np.prod(shape, dtype=np.float64))
    if n_voxels > 2.0e9:
        raise NodeError(f"a grid of {shape} voxels is too large; raise the voxel edge", input="edge")
    # the masks, labels and neighbour tests (about 8 bytes per voxel at once) and the float32
    # normals and distance field (16): estimated before the first is allocated
    ctx.check_memory(n_voxels * VOXEL_BYTES, what=f"a voxel grid of {' x '.join(map(str, shape))} "
                     f"({n_voxels:.3g} voxels of {edge:g} mm)", input="edge")
    ctx.progress(0, 4, "voxelising the shell")
    in_shell = voxelize_solid(shell, origin, edge, shape)
    ctx.progress(1, 4, "voxelising the head")
    in_head = voxelize_solid(head, origin, edge, shape)
    hair = in_shell & ~in_head
    if not hair.any():
        raise NodeError("no voxel lies inside the shell and outside the head (is the shell around the head?)",
                        input="shell")
    ctx.progress(2, 4, "labelling")
    labels = hair.view(np.uint8) * np.uint8(VOXEL_HAIR) | in_head.view(np.uint8) * np.uint8(VOXEL_HEAD)
    labels |= (hair & _six_neighbour_any(~in_shell)).view(np.uint8) * np.uint8(VOXEL_SURFACE)
    scalp_side = hair & _six_neighbour_any(in_head)
    if scalp is not None:
        from scipy.spatial import cKDTree

        idx = np.argwhere(scalp_side)
        pts, owner = _surface_samples(head, np.arange(len(head.faces)), edge)
        _, nearest = cKDTree(pts).query(origin + edge * idx)
        keep = np.asarray(scalp.faces, bool)[owner[nearest]]
        scalp_side = np.zeros_like(scalp_side)
        scalp_side[tuple(idx[keep].T)] = True
    labels |= scalp_side.view(np.uint8) * np.uint8(VOXEL_SCALP)
    del in_shell, scalp_side
    ctx.progress(3, 4, "normals")
    center = head_center(head)
    # the vector from the head centre, per axis, broadcast over the grid (float32: 22 M voxels)
    axes = [(origin[a] + edge * np.arange(shape[a]) - center[a]).astype(np.float32) for a in range(3)]
    axes = [axes[0][:, None, None], axes[1][None, :, None], axes[2][None, None, :]]
    normal_grid = np.empty(shape + (3,), np.float32)
    for a in range(3):
        normal_grid[..., a] = axes[a]
    if normals == "distance":
        from scipy.ndimage import distance_transform_edt

        # on big grids the distance field is taken on every second voxel: directions vary
        # slowly, and the transform would otherwise cost several times the rest
        step = 2 if np.prod(shape, dtype=np.float64) > 4e6 else 1
        sub = in_head[::step, ::step, ::step]
        dist = distance_transform_edt(~sub, sampling=edge * step).astype(np.float32)
        # the coarse gradient spread back over the full grid by strided copies (cheaper
        # than gathering it per hair voxel)
        grad = np.empty(shape + (3,), np.float32)
        for a, g in enumerate(np.gradient(dist)):
            for dx in range(step):
                for dy in range(step):
                    for dz in range(step):
                        block = grad[dx::step, dy::step, dz::step, a]
                        block[...] = g[:block.shape[0], :block.shape[1], :block.shape[2]]
        del dist
        ok = hair & (np.einsum("...i,...i->...", grad, grad) > (1e-6 * edge) ** 2)
        np.copyto(normal_grid, grad, where=ok[..., None])
        del grad, ok
    length = np.sqrt(np.einsum("...i,...i->...", normal_grid, normal_grid))
    inv = np.divide(1.0, length, out=np.zeros_like(length), where=hair & (length > 0))
    normal_grid *= inv[..., None]
    ctx.progress(4, 4, "done")
    return VoxelGrid(origin=origin.astype(np.float64), edge=float(edge), labels=labels,
                     normals=normal_grid, center=np.asarray(center, np.float64))
