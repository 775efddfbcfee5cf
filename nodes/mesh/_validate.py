"""Mesh files checked before a native loader sees them.

pymeshlab's readers trust the file: an OBJ face index past the vertex count (or below
``-2**31``) makes them write outside their arrays and the process dies (SIGSEGV); an OFF or
PLY header can declare counts that the loader allocates before reading a byte of data.
:func:`validate_mesh_file` reads the whole file in Python first and refuses, with the line
(or record) and the reason, anything the loader would have to trust:

- every face refers to vertices (and texture coordinates, normals) that exist, and has at
  least three corners;
- counts declared by a header (OFF, PLY, binary STL) agree with the data that follows, and
  the data is all there;
- every coordinate is a finite number.

It returns the vertex and face counts so that callers can check them against a budget.
"""

from __future__ import annotations

import math
import pathlib
import re
import struct

import numpy as np

from hairgraph import NodeError

__all__ = ["validate_mesh_file", "MeshFileInfo"]

NL = b"\n"
_KEYWORD = re.compile(rb"^[A-Za-z_][A-Za-z0-9_]*$")


class MeshFileInfo(tuple):
    """``(vertices, faces)``: the counts a validated file declares."""

    __slots__ = ()

    def __new__(cls, vertices: int, faces: int) -> "MeshFileInfo":
        return super().__new__(cls, (int(vertices), int(faces)))

    @property
    def vertices(self) -> int:
        return self[0]

    @property
    def faces(self) -> int:
        return self[1]


class _Bad(Exception):
    pass


def validate_mesh_file(path: pathlib.Path) -> MeshFileInfo:
    """Check an OBJ, OFF, PLY or STL file as described in the module docstring.

    Raises
    ------
    NodeError
        ``"<path>: not a readable mesh (<where>: <why>)"``, input ``path``.
    """
    path = pathlib.Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise NodeError(f"{path}: cannot read the mesh file ({e.strerror or e})", input="path") from None
    ext = path.suffix.lower()
    try:
        if ext == ".obj":
            return _obj(data)
        if ext == ".off":
            return _off(data)
        if ext == ".ply":
            return _ply(data)
        if ext == ".stl":
            return _stl(data)
    except _Bad as e:
        raise NodeError(f"{path}: not a readable mesh ({e})", input="path") from None
    raise NodeError(f"{path}: no validator for mesh format {ext!r}", input="path")


def _float(tok: bytes, where: str) -> float:
    try:
        x = float(tok)
    except ValueError:
        raise _Bad(f"{where}: {_show(tok)} is not a number") from None
    if not math.isfinite(x):
        raise _Bad(f"{where}: coordinate {_show(tok)} is not finite")
    return x


def _int(tok: bytes, where: str) -> int:
    try:
        return int(tok)
    except ValueError:
        raise _Bad(f"{where}: {_show(tok)} is not an integer index") from None


def _show(tok: bytes) -> str:
    text = tok[:40].decode("utf-8", "replace")
    return repr(text + ("..." if len(tok) > 40 else ""))


# --------------------------------------------------------------------------- OBJ


def _obj(data: bytes) -> MeshFileInfo:
    nul = data.find(b"\x00")
    if nul >= 0:
        raise _Bad(f"line {data.count(NL, 0, nul) + 1}: NUL byte (not a text file)")
    lines = data.split(b"\n")
    info = _obj_fast(lines)
    if info is not None:
        return info
    _obj_exact(lines)  # finds the problem and says where
    raise _Bad("malformed OBJ")  # pragma: no cover - the two passes agree


def _obj_fast(lines: list[bytes]) -> MeshFileInfo | None:
    """One quick pass deciding whether the file is sound (None when it is not): the same
    rules as :func:`_obj_exact`, with the per-token work done by builtins."""
    isfinite = math.isfinite
    nv = nt = nn = 0
    n_faces = 0
    max_ref = [0, 0, 0]  # largest positive vertex / texture / normal index used
    try:
        for raw in lines:
            toks = raw.split()
            if not toks:
                continue
            kw = toks[0]
            if kw == b"v":
                if len(toks) < 4 or not isfinite(sum(map(float, toks[1:]))):
                    return None
                nv += 1
            elif kw == b"f" or kw == b"l" or kw == b"p":
                n = len(toks) - 1
                if n < (3 if kw == b"f" else 2 if kw == b"l" else 1):
                    return None
                if kw == b"f":
                    n_faces += n - 2
                if b"/" not in raw:
                    ints = list(map(int, toks[1:]))
                    lo = min(ints)
                    if lo <= 0 and (lo == 0 or -lo > nv or 0 in ints):
                        return None
                    hi = max(ints)
                    if hi > max_ref[0]:
                        max_ref[0] = hi
                    continue
                so_far = (nv, nt, nn)
                for corner in toks[1:]:
                    parts = corner.split(b"/")
                    if len(parts) > 3 or parts[0] == b"":
                        return None
                    for j, part in enumerate(parts):
                        if part:
                            i = int(part)
                            if i > 0:
                                if i > max_ref[j]:
                                    max_ref[j] = i
                            elif i == 0 or -i > so_far[j]:
                                return None
            elif kw == b"vt" or kw == b"vn":
                if not isfinite(sum(map(float, toks[1:]))):
                    return None
                if kw == b"vt":
                    nt += 1
                else:
                    nn += 1
            elif kw[:1] == b"#":
                continue
            elif not _KEYWORD.match(kw):
                return None
    except (ValueError, OverflowError):
        return None
    if max_ref[0] > nv or max_ref[1] > nt or max_ref[2] > nn:
        return None
    return MeshFileInfo(nv, n_faces)


def _obj_exact(lines: list[bytes]) -> MeshFileInfo:
    counts = {b"v": 0, b"vt": 0, b"vn": 0}
    refs: list[tuple[int, bytes, list[bytes]]] = []  # face / line / point records, checked at the end
    n_faces = 0
    for no, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line[:1] == b"#":
            continue
        toks = line.split()
        kw = toks[0]
        if kw == b"v":
            if len(toks) < 4:
                raise _Bad(f"line {no}: a vertex needs three coordinates")
            for t in toks[1:4]:
                _float(t, f"line {no}")
            for t in toks[4:]:  # w or vertex colour
                _float(t, f"line {no}")
            counts[b"v"] += 1
        elif kw in (b"vt", b"vn"):
            for t in toks[1:]:
                _float(t, f"line {no}")
            counts[kw] += 1
        elif kw in (b"f", b"l", b"p"):
            need = {b"f": 3, b"l": 2, b"p": 1}[kw]
            if len(toks) - 1 < need:
                raise _Bad(f"line {no}: {'a face' if kw == b'f' else 'an element'} needs at least {need} "
                           f"vertices, got {len(toks) - 1}")
            # negative indices count back from the elements read so far
            refs.append((no, kw, toks[1:], counts[b"v"], counts[b"vt"], counts[b"vn"]))  # type: ignore[arg-type]
            if kw == b"f":
                n_faces += len(toks) - 3
        elif not _KEYWORD.match(kw):
            raise _Bad(f"line {no}: {_show(kw)} is not an OBJ statement")
    nv, nt, nn = counts[b"v"], counts[b"vt"], counts[b"vn"]
    for no, kw, corners, sv, st, sn in refs:  # type: ignore[misc]
        for corner in corners:
            parts = corner.split(b"/")
            if len(parts) > 3 or parts[0] == b"":
                raise _Bad(f"line {no}: {_show(corner)} is not a vertex reference")
            for part, total, so_far, what in zip(parts, (nv, nt, nn), (sv, st, sn),
                                                 ("vertex", "texture coordinate", "normal")):
                if part == b"":
                    continue
                i = _int(part, f"line {no}")
                if i > 0:
                    ok = i <= total
                elif i < 0:
                    ok = -i <= so_far
                else:
                    ok = False
                if i == 0:
                    raise _Bad(f"line {no}: {what} index 0 (OBJ indices start at 1)")
                if not ok:
                    raise _Bad(f"line {no}: {what} index {i} refers to a missing {what} (the file has "
                               f"{total if i >= 0 else so_far}{'' if i >= 0 else ' before this line'})")
    return MeshFileInfo(nv, n_faces)


# --------------------------------------------------------------------------- OFF


def _tokens_by_line(data: bytes):
    for no, raw in enumerate(data.split(b"\n"), 1):
        toks = (raw.split(b"#", 1)[0] if b"#" in raw else raw).split()
        if toks:
            yield no, toks


def _off(data: bytes) -> MeshFileInfo:
    if b"\x00" in data:
        raise _Bad("NUL byte (binary OFF is not supported)")
    it = _tokens_by_line(data)
    try:
        no, toks = next(it)
    except StopIteration:
        raise _Bad("empty file") from None
    head = toks[0]
    if not head.endswith(b"OFF") or head.lstrip(b"STCN4n") != b"OFF":
        raise _Bad(f"line {no}: expected an OFF header, got {_show(head)}")
    if b"4" in head or b"n" in head:
        raise _Bad(f"line {no}: {_show(head)} (4D or n-dimensional OFF) is not supported")
    if len(toks) > 1 and toks[1].upper() == b"BINARY":
        raise _Bad(f"line {no}: binary OFF is not supported")
    rest = toks[1:]
    if not rest:
        try:
            no, rest = next(it)
        except StopIteration:
            raise _Bad("no vertex and face counts") from None
    if len(rest) < 2:
        raise _Bad(f"line {no}: expected vertex, face and edge counts")
    nv, nf = _int(rest[0], f"line {no}"), _int(rest[1], f"line {no}")
    if nv < 0 or nf < 0:
        raise _Bad(f"line {no}: negative counts {nv} {nf}")
    # each declared element takes one line: more elements than lines is a lie
    if nv + nf > data.count(NL) + 1:
        raise _Bad(f"line {no}: the header declares {nv} vertices and {nf} faces, but the file has only "
                   f"{data.count(NL) + 1} lines")
    isfinite = math.isfinite
    for k in range(nv):
        try:
            no, toks = next(it)
        except StopIteration:
            raise _Bad(f"the header declares {nv} vertices, the file holds {k}") from None
        if len(toks) < 3:
            raise _Bad(f"line {no}: a vertex needs three coordinates")
        try:
            ok = isfinite(sum(map(float, toks)))
        except ValueError:
            ok = False
        if not ok:
            for t in toks:
                _float(t, f"line {no}")
            raise _Bad(f"line {no}: coordinates too large")
    tris = 0
    for k in range(nf):
        try:
            no, toks = next(it)
        except StopIteration:
            raise _Bad(f"the header declares {nf} faces, the file holds {k}") from None
        n = _int(toks[0], f"line {no}")
        if n < 3:
            raise _Bad(f"line {no}: a face needs at least 3 vertices, got {n}")
        if len(toks) < n + 1:
            raise _Bad(f"line {no}: the face declares {n} vertices and lists {len(toks) - 1}")
        try:
            ints = list(map(int, toks[1:n + 1]))
        except ValueError:
            ints = [_int(t, f"line {no}") for t in toks[1:n + 1]]
        if min(ints) < 0 or max(ints) >= nv:
            i = next(i for i in ints if not 0 <= i < nv)
            raise _Bad(f"line {no}: vertex index {i} outside [0, {nv})")
        for t in toks[n + 1:]:  # a face colour
            _float(t, f"line {no}")
        tris += n - 2
    return MeshFileInfo(nv, tris)


# --------------------------------------------------------------------------- PLY

_PLY_TYPES = {
    b"char": "i1", b"int8": "i1", b"uchar": "u1", b"uint8": "u1", b"short": "i2", b"int16": "i2",
    b"ushort": "u2", b"uint16": "u2", b"int": "i4", b"int32": "i4", b"uint": "u4", b"uint32": "u4",
    b"float": "f4", b"float32": "f4", b"double": "f8", b"float64": "f8",
}


def _ply(data: bytes) -> MeshFileInfo:
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise _Bad("no PLY header (ply ... end_header)")
    nl = data.find(b"\n", end)
    if nl < 0:
        raise _Bad("nothing after end_header")
    body = data[nl + 1:]
    fmt = None
    elements: list[list] = []  # [name, count, [(prop, dtype, count_dtype or None)]]
    for no, raw in enumerate(data[:end].split(b"\n"), 1):
        toks = raw.strip().split()
        if not toks or toks[0] in (b"ply", b"comment", b"obj_info"):
            continue
        if toks[0] == b"format":
            if len(toks) < 2 or toks[1] not in (b"ascii", b"binary_little_endian", b"binary_big_endian"):
                raise _Bad(f"header line {no}: unknown format {raw.strip()[:60]!r}")
            fmt = toks[1]
        elif toks[0] == b"element":
            if len(toks) != 3:
                raise _Bad(f"header line {no}: expected 'element NAME COUNT'")
            count = _int(toks[2], f"header line {no}")
            if count < 0:
                raise _Bad(f"header line {no}: negative count {count}")
            elements.append([toks[1], count, []])
        elif toks[0] == b"property":
            if not elements:
                raise _Bad(f"header line {no}: property before any element")
            if len(toks) == 5 and toks[1] == b"list":
                if toks[2] not in _PLY_TYPES or toks[3] not in _PLY_TYPES or _PLY_TYPES[toks[2]][0] == "f":
                    raise _Bad(f"header line {no}: bad list property {raw.strip()[:60]!r}")
                if toks[4] in (b"vertex_indices", b"vertex_index") and _PLY_TYPES[toks[3]][0] == "f":
                    raise _Bad(f"header line {no}: face indices must be integers")
                elements[-1][2].append((toks[4], _PLY_TYPES[toks[3]], _PLY_TYPES[toks[2]]))
            elif len(toks) == 3 and toks[1] in _PLY_TYPES:
                elements[-1][2].append((toks[2], _PLY_TYPES[toks[1]], None))
            else:
                raise _Bad(f"header line {no}: bad property {raw.strip()[:60]!r}")
        else:
            raise _Bad(f"header line {no}: unknown header line {raw.strip()[:60]!r}")
    if fmt is None:
        raise _Bad("the header has no format line")
    names = [e[0] for e in elements]
    if b"vertex" not in names:
        raise _Bad("no vertex element")
    vert = elements[names.index(b"vertex")]
    vprops = [p[0] for p in vert[2]]
    for axis in (b"x", b"y", b"z"):
        if axis not in vprops:
            raise _Bad(f"the vertex element has no {axis.decode()} property")
        if vert[2][vprops.index(axis)][2] is not None:
            raise _Bad(f"vertex property {axis.decode()} is a list")
    nv = vert[1]
    # every element takes at least one byte (binary) or one line (ASCII): a header declaring
    # more than the file can hold is refused before anything is allocated
    declared = sum(e[1] for e in elements)
    if declared > len(body) + 1:
        raise _Bad(f"the header declares {declared} elements, more than the {len(body)} bytes of data can hold")
    if fmt == b"ascii":
        return _ply_ascii(body, elements, nv)
    return _ply_binary(body, elements, nv, "<" if fmt == b"binary_little_endian" else ">")


def _ply_ascii(body: bytes, elements: list, nv: int) -> MeshFileInfo:
    lines = [ln for ln in body.split(b"\n") if ln.strip()]
    pos = 0
    tris = 0
    for name, count, props in elements:
        for k in range(count):
            if pos >= len(lines):
                raise _Bad(f"element {name.decode(errors='replace')} {k}: the file ends early")
            toks = lines[pos].split()
            pos += 1
            j = 0
            for prop, dtype, count_dtype in props:
                where = f"element {name.decode(errors='replace')} {k}"
                if count_dtype is None:
                    if j >= len(toks):
                        raise _Bad(f"{where}: missing property {prop.decode(errors='replace')}")
                    if dtype[0] == "f":
                        _float(toks[j], where)
                    else:
                        _int(toks[j], where)
                    j += 1
                    continue
                if j >= len(toks):
                    raise _Bad(f"{where}: missing list {prop.decode(errors='replace')}")
                n = _int(toks[j], where)
                j += 1
                if n < 0 or j + n > len(toks):
                    raise _Bad(f"{where}: list of {n} items, {len(toks) - j} given")
                items = toks[j:j + n]
                j += n
                if name == b"face" and prop in (b"vertex_indices", b"vertex_index"):
                    if n < 3:
                        raise _Bad(f"{where}: a face needs at least 3 vertices, got {n}")
                    for t in items:
                        i = _int(t, where)
                        if not 0 <= i < nv:
                            raise _Bad(f"{where}: vertex index {i} outside [0, {nv})")
                    tris += n - 2
                else:
                    for t in items:
                        _float(t, where)
    return MeshFileInfo(nv, tris)


def _ply_binary(body: bytes, elements: list, nv: int, order: str) -> MeshFileInfo:
    pos = 0
    tris = 0
    for name, count, props in elements:
        label = name.decode(errors="replace")
        if all(p[2] is None for p in props):  # fixed-size records: one view of the bytes
            dt = np.dtype([(f"p{i}", order + p[1]) for i, p in enumerate(props)])
            size = dt.itemsize * count
            if pos + size > len(body):
                raise _Bad(f"element {label}: {count} records need {size} bytes, {len(body) - pos} remain")
            rec = np.frombuffer(body, dt, count, pos)
            pos += size
            if name == b"vertex":
                for i, p in enumerate(props):
                    if p[0] in (b"x", b"y", b"z"):
                        bad = ~np.isfinite(rec[f"p{i}"].astype(np.float64))
                        if bad.any():
                            raise _Bad(f"vertex {int(np.argmax(bad))}: coordinate {p[0].decode()} is not finite")
            continue
        if name == b"vertex":
            raise _Bad("list properties on vertices are not supported")
        # records with lists: fast path for the usual face record (one list, all triangles)
        face_list = [i for i, p in enumerate(props) if p[2] is not None and p[0] in (b"vertex_indices",
                                                                                     b"vertex_index")]
        if (name == b"face" and len(props) == 1 and face_list == [0]):
            cdt, idt = np.dtype(order + props[0][2]), np.dtype(order + props[0][1])
            tri = np.dtype([("n", cdt), ("i", idt, (3,))])
            size = tri.itemsize * count
            if pos + size <= len(body):
                rec = np.frombuffer(body, tri, count, pos)
                if count == 0 or (rec["n"] == 3).all():
                    idx = rec["i"].astype(np.int64)
                    if count and (idx.min() < 0 or idx.max() >= nv):
                        k = int(np.argmax(((idx < 0) | (idx >= nv)).any(axis=1)))
                        raise _Bad(f"face {k}: vertex index outside [0, {nv})")
                    pos += size
                    tris += count
                    continue
        for k in range(count):
            for prop, dtype, count_dtype in props:
                where = f"element {label} {k}"
                if count_dtype is None:
                    dt = np.dtype(order + dtype)
                    if pos + dt.itemsize > len(body):
                        raise _Bad(f"{where}: the file ends early")
                    pos += dt.itemsize
                    continue
                cdt, idt = np.dtype(order + count_dtype), np.dtype(order + dtype)
                if pos + cdt.itemsize > len(body):
                    raise _Bad(f"{where}: the file ends early")
                n = int(np.frombuffer(body, cdt, 1, pos)[0])
                pos += cdt.itemsize
                if n < 0 or pos + n * idt.itemsize > len(body):
                    raise _Bad(f"{where}: a list of {n} items runs past the end of the file")
                items = np.frombuffer(body, idt, n, pos)
                pos += n * idt.itemsize
                if name == b"face" and prop in (b"vertex_indices", b"vertex_index"):
                    if n < 3:
                        raise _Bad(f"{where}: a face needs at least 3 vertices, got {n}")
                    if items.min() < 0 or items.max() >= nv:
                        raise _Bad(f"{where}: vertex index outside [0, {nv})")
                    tris += n - 2
    return MeshFileInfo(nv, tris)


# --------------------------------------------------------------------------- STL


def _stl(data: bytes) -> MeshFileInfo:
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * n:  # binary (the loader decides the same way)
            rec = np.frombuffer(data, np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")]), n, 84)
            bad = ~np.isfinite(rec["v"]).reshape(n, 9).all(axis=1)
            if bad.any():
                raise _Bad(f"facet {int(np.argmax(bad))}: a vertex is not finite")
            return MeshFileInfo(3 * n, n)
    if not data.lstrip().startswith(b"solid"):
        raise _Bad(f"neither binary STL ({len(data)} bytes is not 84 + 50 x facets) nor ASCII STL ('solid ...')")
    if b"\x00" in data:
        raise _Bad("NUL byte in an ASCII STL file")
    facets = vertices = 0
    in_facet = 0
    for no, toks in _tokens_by_line(data):
        kw = toks[0]
        if kw == b"facet":
            in_facet, facets = 0, facets + 1
            for t in toks[2:5]:
                _float(t, f"line {no}")
        elif kw == b"vertex":
            if len(toks) != 4:
                raise _Bad(f"line {no}: a vertex needs three coordinates")
            for t in toks[1:]:
                _float(t, f"line {no}")
            in_facet += 1
            vertices += 1
        elif kw == b"endfacet":
            if in_facet != 3:
                raise _Bad(f"line {no}: a facet has {in_facet} vertices, not 3")
    return MeshFileInfo(vertices, facets)
