"""Hostile image files, generated: a small PNG (a decompression bomb) whose pixels need far
more memory than the file's size suggests."""

from __future__ import annotations

import struct
import zlib


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_bomb(width: int, height: int, channels: int = 1) -> bytes:
    """A complete, valid 8-bit PNG of ``width`` x ``height`` black pixels: zlib squeezes
    them about 1000 to 1 (30000 x 30000 grey: 0.9 MB of file, 900 MB of pixels, 3.6 GB as
    float32)."""
    colour = {1: 0, 3: 2, 4: 6}[channels]
    ihdr = struct.pack(">IIBBBBB", width, height, 8, colour, 0, 0, 0)
    z = zlib.compressobj(9)
    row = b"\0" * (1 + width * channels)
    block = row * max(1, (1 << 22) // len(row))
    rows_per_block = len(block) // len(row)
    parts = []
    done = 0
    while done < height:
        n = min(rows_per_block, height - done)
        parts.append(z.compress(block if n == rows_per_block else row * n))
        done += n
    parts.append(z.flush())
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", b"".join(parts))
            + _chunk(b"IEND", b""))
