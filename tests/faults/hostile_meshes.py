"""Hostile mesh files by class, generated (never committed): each is a small valid mesh with
one defect a native reader could trust."""

from __future__ import annotations

import struct

import numpy as np

V = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def _obj(verts=V, faces=None, extra=b"", face_lines=None) -> bytes:
    out = [b"v %r %r %r" % v for v in verts]
    if face_lines is None:
        face_lines = [b"f %d %d %d" % tuple(i + 1 for i in f) for f in (faces or F)]
    return b"\n".join(out + face_lines) + b"\n" + extra


def _off(header=b"OFF\n4 4 0\n", verts=V, faces=F, face_lines=None) -> bytes:
    lines = [b"%r %r %r" % v for v in verts]
    lines += face_lines if face_lines is not None else [b"3 %d %d %d" % f for f in faces]
    return header + b"\n".join(lines) + b"\n"


def _ply_binary(nv=4, nf=4, verts=V, faces=F, index_type="int", truncate=0) -> bytes:
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {nf}\nproperty list uchar {index_type} vertex_indices\nend_header\n")
    body = np.asarray(verts, "<f4").tobytes()
    code = {"int": "<i4", "uint": "<u4", "short": "<i2"}[index_type]
    for f in faces:
        body += bytes([len(f)]) + np.asarray(f, code).tobytes()
    data = head.encode() + body
    return data[:len(data) - truncate] if truncate else data


def _ply_ascii(nv=4, nf=4, verts=V, faces=F) -> bytes:
    head = (f"ply\nformat ascii 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {nf}\nproperty list uchar int vertex_indices\nend_header\n")
    lines = [" ".join(repr(c) for c in v) for v in verts] + [f"{len(f)} " + " ".join(map(str, f)) for f in faces]
    return (head + "\n".join(lines) + "\n").encode()


def _stl(n_declared=None, coords=None, extra=b"") -> bytes:
    tris = np.asarray(V, np.float32)[np.asarray(F)]
    if coords is not None:
        tris = tris.copy()
        tris[0, 0] = coords
    rec = np.zeros(len(tris), dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tris
    return b"\0" * 80 + struct.pack("<I", len(tris) if n_declared is None else n_declared) + rec.tobytes() + extra


def hostile_meshes() -> dict[str, bytes]:
    """``{file name: bytes}``: every file must be refused with an error (none loads)."""
    nan, inf = float("nan"), float("inf")
    m = {
        # OBJ: indices
        "obj-index-past-end.obj": _obj(face_lines=[b"f 1 2 100000000"]),
        "obj-index-int32-max.obj": _obj(face_lines=[b"f 1 2 2147483647"]),
        "obj-index-int32-overflow.obj": _obj(face_lines=[b"f 1 2 2147483648"]),
        "obj-index-int64-overflow.obj": _obj(face_lines=[b"f 1 2 99999999999999999999"]),
        "obj-index-zero.obj": _obj(face_lines=[b"f 0 1 2"]),
        "obj-negative-past-start.obj": _obj(face_lines=[b"f -1 -2 -7"]),
        "obj-negative-int32-underflow.obj": _obj(face_lines=[b"f 1 2 -2147483649"]),
        "obj-negative-huge.obj": _obj(face_lines=[b"f 1 2 -100000000"]),
        "obj-forward-only-vertex.obj": b"f 1 2 3\nv 0 0 0\n",
        "obj-texcoord-past-end.obj": _obj(face_lines=[b"f 1/1 2/5 3/9"]),
        "obj-normal-past-end.obj": _obj(face_lines=[b"f 1//7 2//7 3//7"]),
        "obj-texcoord-negative.obj": _obj(extra=b"", face_lines=[b"vt 0 0", b"f 1/-5 2/1 3/1"]),
        "obj-normal-huge.obj": _obj(face_lines=[b"vn 0 0 1", b"f 1//100000000 2//1 3//1"]),
        "obj-two-corner-face.obj": _obj(face_lines=[b"f 1 2"]),
        "obj-one-corner-face.obj": _obj(face_lines=[b"f 1"]),
        "obj-empty-face.obj": _obj(face_lines=[b"f"]),
        "obj-non-integer-index.obj": _obj(face_lines=[b"f 1 2 3.5"]),
        "obj-text-index.obj": _obj(face_lines=[b"f 1 2 three"]),
        "obj-four-slashes.obj": _obj(face_lines=[b"f 1/1/1/1 2 3"]),
        "obj-empty-vertex-part.obj": _obj(face_lines=[b"f /1 2 3"]),
        "obj-line-index-past-end.obj": _obj(face_lines=[b"f 1 2 3", b"l 1 99999999"]),
        # OBJ: coordinates
        "obj-nan-vertex.obj": _obj(verts=[V[0], (nan, 0.0, 0.0), V[2], V[3]]),
        "obj-inf-vertex.obj": _obj(verts=[V[0], (inf, 0.0, 0.0), V[2], V[3]]),
        "obj-minus-inf-vertex.obj": _obj(verts=[V[0], (0.0, -inf, 0.0), V[2], V[3]]),
        "obj-overflowing-vertex.obj": _obj(face_lines=[b"v 1e999 0 0", b"f 1 2 3"]),
        "obj-short-vertex.obj": _obj(face_lines=[b"v 1 2", b"f 1 2 3"]),
        "obj-text-vertex.obj": _obj(face_lines=[b"v a b c", b"f 1 2 3"]),
        "obj-nan-texcoord.obj": _obj(face_lines=[b"vt nan 0", b"f 1/1 2/1 3/1"]),
        # OBJ: not text
        "obj-nul-bytes.obj": b"garbage\x00\x01",
        "obj-binary-noise.obj": bytes(range(256)) * 4,
        "obj-no-faces.obj": b"v 0 0 0\nv 1 0 0\n",
        "obj-empty.obj": b"",
        # OFF
        "off-index-past-end.off": _off(face_lines=[b"3 0 1 100000000"] * 4),
        "off-negative-index.off": _off(face_lines=[b"3 0 1 -1"] * 4),
        "off-huge-counts.off": _off(header=b"OFF\n1000000000 1000000000 0\n"),
        "off-more-faces-than-given.off": _off(header=b"OFF\n4 40 0\n"),
        "off-more-vertices-than-given.off": _off(header=b"OFF\n40 4 0\n"),
        "off-negative-counts.off": _off(header=b"OFF\n-4 4 0\n"),
        "off-face-count-lies.off": _off(face_lines=[b"9 0 1 2"] * 4),
        "off-two-corner-face.off": _off(face_lines=[b"2 0 1"] * 4),
        "off-nan-vertex.off": _off(verts=[V[0], (nan, 0.0, 0.0), V[2], V[3]]),
        "off-inf-vertex.off": _off(verts=[V[0], (inf, 0.0, 0.0), V[2], V[3]]),
        "off-bad-header.off": b"ON\n4 4 0\n" + _off()[8:],
        "off-no-counts.off": b"OFF\n",
        "off-binary.off": b"OFF BINARY\n" + b"\0" * 64,
        # PLY
        "ply-index-past-end.ply": _ply_binary(faces=[(0, 1, 100000000)] * 4),
        "ply-negative-index.ply": _ply_binary(faces=[(0, 1, -1)] * 4),
        "ply-uint-index-wraps.ply": _ply_binary(faces=[(0, 1, 4294967295)] * 4, index_type="uint"),
        "ply-huge-vertex-count.ply": _ply_binary(nv=1000000000),
        "ply-huge-face-count.ply": _ply_binary(nf=1000000000),
        "ply-truncated.ply": _ply_binary(truncate=7),
        "ply-list-runs-past-end.ply": _ply_binary(faces=[(0, 1, 2), (0, 1, 2), (0, 1, 2), (0, 1, 2, 3, 0, 1)],
                                                  truncate=0)[:-12],
        "ply-two-corner-face.ply": _ply_binary(faces=[(0, 1)] * 4),
        "ply-nan-vertex.ply": _ply_binary(verts=[V[0], (nan, 0.0, 0.0), V[2], V[3]]),
        "ply-inf-vertex.ply": _ply_binary(verts=[V[0], (0.0, inf, 0.0), V[2], V[3]]),
        "ply-ascii-index-past-end.ply": _ply_ascii(faces=[(0, 1, 100000000)] * 4),
        "ply-ascii-nan.ply": _ply_ascii(verts=[V[0], (nan, 0.0, 0.0), V[2], V[3]]),
        "ply-ascii-huge-count.ply": _ply_ascii(nv=2000000000),
        "ply-no-header-end.ply": b"ply\nformat ascii 1.0\nelement vertex 4\n",
        "ply-no-vertex-z.ply": _ply_binary().replace(b"property float z\n", b"property float w\n"),
        "ply-unknown-format.ply": _ply_binary().replace(b"binary_little_endian", b"binary_middle_endian"),
        "ply-float-list-count.ply": _ply_binary().replace(b"list uchar int", b"list float int"),
        # STL
        "stl-count-lies.stl": _stl(n_declared=100000000)[:-1],
        "stl-nan-vertex.stl": _stl(coords=float("nan")),
        "stl-inf-vertex.stl": _stl(coords=float("inf")),
        "stl-not-stl.stl": b"\x01" * 200,
        "stl-ascii-nan.stl": b"solid x\nfacet normal 0 0 1\nouter loop\nvertex nan 0 0\nvertex 1 0 0\n"
                             b"vertex 0 1 0\nendloop\nendfacet\nendsolid x\n",
        "stl-ascii-two-vertices.stl": b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                      b"endloop\nendfacet\nendsolid x\n",
    }
    return m


def good_meshes() -> dict[str, bytes]:
    """Files that must load (the validation must not refuse what is sound)."""
    return {
        "good.obj": _obj(),
        "good-negative.obj": _obj(face_lines=[b"f -4 -2 -3", b"f -4 -3 -1"]),
        "good-slashes.obj": _obj(face_lines=[b"vt 0 0", b"vn 0 0 1", b"f 1/1/1 3/1/1 2/1/1", b"f 1//1 2//1 4//1"]),
        "good-quad-and-comments.obj": b"# c\no thing\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ns off\ng g\nusemtl m\nf 1 2 3 4\n",
        "good.off": _off(),
        "good-coff.off": b"COFF\n# comment\n4 4 0\n" + _off()[10:],
        "good.ply": _ply_binary(),
        "good-ascii.ply": _ply_ascii(),
        "good.stl": _stl(),
    }
