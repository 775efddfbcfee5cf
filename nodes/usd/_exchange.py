"""Exchange formats of the hair-capture community: USC-HairSalon ``.data`` and PLY polylines.

USC-HairSalon ``.data`` (Hu et al. 2015), little-endian::

    int32 S                        number of strands
    S times: int32 n, n x float32 (x, y, z)

The file declares no unit. The database's strands grow from its ``head_model.obj``, whose
head stands about 1.7 units above the floor: the unit is taken to be the metre, and the
``units`` parameter says otherwise for files made elsewhere (e.g. ``"mm"`` for files this
module writes with ``units="mm"``). The files are Y up, as hairgraph is. Roots come first.
Strands of fewer than ``min_points`` points (the database marks bald follicles with
one-point strands) are dropped on reading.
"""

from __future__ import annotations

import os
import pathlib

import numpy as np

from hairgraph import NodeError

from ..types import Strands

__all__ = ["read_hair_data", "write_hair_data", "hair_data_bytes", "parse_hair_data",
           "ply_polylines_bytes", "write_ply_polylines", "UNIT_MM"]

UNIT_MM = {"m": 1000.0, "cm": 10.0, "mm": 1.0}


def _unit(units: str) -> float:
    try:
        return UNIT_MM[units]
    except KeyError:
        raise NodeError(f"units must be one of {sorted(UNIT_MM)}, not {units!r}", input="units") from None


def parse_hair_data(data: bytes, *, units: str = "m", min_points: int = 2, source: str = "<bytes>") -> Strands:
    """Strands (mm) from the bytes of a USC-HairSalon ``.data`` file (see the module notes)."""
    scale = _unit(units)
    if len(data) < 4 or len(data) % 4:
        raise NodeError(f"{source}: a .data file is a whole number of 4-byte words, got {len(data)} bytes",
                        input="path")
    words = np.frombuffer(data, "<i4")
    n_strands = int(words[0])
    if n_strands < 0:
        raise NodeError(f"{source}: negative strand count {n_strands}", input="path")
    counts = np.empty(n_strands, np.int64)
    headers = np.empty(n_strands, np.int64)
    pos = 1
    total = len(words)
    for i in range(n_strands):  # each header's place depends on the previous strand's length
        if pos >= total:
            raise NodeError(f"{source}: truncated after {i} of {n_strands} strands", input="path")
        n = int(words[pos])
        if n < 0 or pos + 1 + 3 * n > total:
            raise NodeError(f"{source}: strand {i} claims {n} vertices past the end of the file", input="path")
        headers[i] = pos
        counts[i] = n
        pos += 1 + 3 * n
    if pos != total:
        raise NodeError(f"{source}: {4 * (total - pos)} bytes after the last strand", input="path")
    keep = counts >= max(min_points, 1)
    counts_k, headers_k = counts[keep], headers[keep]
    # float word indices of every kept vertex: header + 1 + 3 * j + (0, 1, 2)
    owner = np.repeat(np.arange(len(counts_k)), counts_k)
    j = np.arange(counts_k.sum()) - np.repeat(np.concatenate([[0], np.cumsum(counts_k)[:-1]]), counts_k)
    first = headers_k[owner] + 1 + 3 * j
    floats = words.view("<f4")
    points = floats[first[:, None] + np.arange(3)].astype(np.float64) * scale
    if not np.all(np.isfinite(points)):
        raise NodeError(f"{source}: non-finite vertex coordinates", input="path")
    S = len(counts_k)
    return Strands(points=points.astype(np.float32), counts=counts_k.astype(np.int32),
                   follicle_ids=np.flatnonzero(keep).astype(np.int32), layers=np.zeros(S, np.int32))


def read_hair_data(path: os.PathLike | str, *, units: str = "m", min_points: int = 2) -> Strands:
    """Read a USC-HairSalon ``.data`` file as :class:`Strands` (mm).

    Parameters
    ----------
    path : path
        The ``.data`` file.
    units : {"m", "cm", "mm"}
        The file's length unit (metres for the USC-HairSalon database; see the module notes).
    min_points : int
        Strands with fewer points are dropped (one-point strands mark bald follicles).

    Returns
    -------
    Strands
        ``follicle_ids`` are the strands' indices in the file (so dropped strands leave
        gaps), ``layers`` 0.

    Examples
    --------
    >>> strands = read_hair_data("strands00001.data")  # doctest: +SKIP
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise NodeError(f"{path}: no such file", input="path")
    return parse_hair_data(path.read_bytes(), units=units, min_points=min_points, source=str(path))


def hair_data_bytes(strands: Strands, *, units: str = "m") -> bytes:
    """The bytes of a USC-HairSalon ``.data`` file holding ``strands`` (written in ``units``)."""
    scale = _unit(units)
    counts = np.asarray(strands.counts, np.int64)
    S, P = len(counts), int(counts.sum())
    words = np.empty(1 + S + 3 * P, "<i4")
    words[0] = S
    headers = 1 + np.arange(S) + 3 * np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    words[headers] = counts
    is_float = np.ones(len(words), bool)
    is_float[0] = False
    is_float[headers] = False
    words.view("<f4")[is_float] = (np.asarray(strands.points, np.float64) / scale).astype("<f4").ravel()
    return words.tobytes()


def write_hair_data(strands: Strands, path: os.PathLike | str, *, units: str = "m") -> None:
    """Write ``strands`` as a USC-HairSalon ``.data`` file (see :func:`hair_data_bytes`)."""
    pathlib.Path(path).write_bytes(hair_data_bytes(strands, units=units))


def ply_polylines_bytes(strands: Strands, *, units: str = "mm") -> bytes:
    """Strands as a binary little-endian PLY: ``vertex`` (float x, y, z) and ``edge``
    (int vertex1, vertex2) elements, one edge per segment, root to tip.

    Point clouds and mesh viewers (MeshLab, CloudCompare, Blender) show the edges as lines.
    """
    scale = _unit(units)
    counts = np.asarray(strands.counts, np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    P = int(offsets[-1])
    last = np.zeros(P, bool)
    last[offsets[1:][counts > 0] - 1] = True
    starts = np.flatnonzero(~last)
    edges = np.stack([starts, starts + 1], axis=1).astype("<i4")
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"comment hairgraph strands, {len(counts)} polylines, units {units}, Y up, root first\n"
        f"element vertex {P}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element edge {len(edges)}\nproperty int vertex1\nproperty int vertex2\nend_header\n"
    ).encode("ascii")
    verts = (np.asarray(strands.points, np.float64) / scale).astype("<f4")
    return header + verts.tobytes() + edges.tobytes()


def write_ply_polylines(strands: Strands, path: os.PathLike | str, *, units: str = "mm") -> None:
    """Write ``strands`` as PLY polylines (see :func:`ply_polylines_bytes`)."""
    pathlib.Path(path).write_bytes(ply_polylines_bytes(strands, units=units))
