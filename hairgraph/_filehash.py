"""Content hashes of the files and folders nodes read, with a stat-keyed memo.

A file is hashed by its bytes (xxh3-128), never by its path. The memo maps (path, size,
mtime_ns, inode, device) to the hash, in memory and (with a cache) on disk, so an unchanged
file is not read again; a touched but unchanged file is read again and hashes the same.
A file modified within the last two seconds is not memoised (its mtime could still change
within the clock's resolution without the stat changing: git's "racy" case).
"""

from __future__ import annotations

import json
import os
import pathlib
import threading
import time

import xxhash

from ._errors import HairgraphError

__all__ = ["FileHasher"]

_CHUNK = 8 << 20
_RACY_SECONDS = 2.0


class FileHasher:
    """Hashes files and folders; ``memo_dir`` (optional) persists the memo between runs."""

    def __init__(self, memo_dir: os.PathLike | str | None = None) -> None:
        self.memo_dir = pathlib.Path(memo_dir) if memo_dir is not None else None
        self._memo: dict[str, tuple[tuple[int, int, int, int], str]] = {}
        self._lock = threading.Lock()
        self.bytes_read = 0

    def file_hash(self, path: os.PathLike | str) -> str:
        """The content hash (32 hex digits) of a file's bytes."""
        path = os.path.abspath(os.fspath(path))
        try:
            st = os.stat(path)
        except OSError as exc:
            raise HairgraphError(f"cannot read {path}: {exc.strerror}") from None
        if not os.path.isfile(path):
            raise HairgraphError(f"{path} is not a file")
        stat_key = (st.st_size, st.st_mtime_ns, st.st_ino, st.st_dev)
        with self._lock:
            hit = self._memo.get(path)
        if hit is not None and hit[0] == stat_key:
            return hit[1]
        stored = self._read_memo(path)
        if stored is not None and stored[0] == stat_key:
            with self._lock:
                self._memo[path] = stored
            return stored[1]
        h = xxhash.xxh3_128()
        try:
            with open(path, "rb") as f:
                while chunk := f.read(_CHUNK):
                    h.update(chunk)
                    self.bytes_read += len(chunk)
        except OSError as exc:
            raise HairgraphError(f"cannot read {path}: {exc.strerror}") from None
        digest = h.hexdigest()
        if time.time() - st.st_mtime_ns / 1e9 > _RACY_SECONDS:
            with self._lock:
                self._memo[path] = (stat_key, digest)
            self._write_memo(path, stat_key, digest)
        return digest

    def folder_hash(self, path: os.PathLike | str) -> str:
        """The hash of every file below a folder: relative POSIX names and contents."""
        root = pathlib.Path(os.path.abspath(os.fspath(path)))
        if not root.is_dir():
            raise HairgraphError(f"{root} is not a folder")
        h = xxhash.xxh3_128()
        for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
            dirnames.sort()
            for name in sorted(filenames):
                full = pathlib.Path(dirpath, name)
                if not full.is_file():
                    continue
                rel = full.relative_to(root).as_posix().encode()
                h.update(len(rel).to_bytes(8, "little"))
                h.update(rel)
                h.update(bytes.fromhex(self.file_hash(full)))
        return h.hexdigest()

    # memo on disk: one small JSON per path, named by a hash of the path
    def _memo_file(self, path: str) -> pathlib.Path | None:
        if self.memo_dir is None:
            return None
        return self.memo_dir / f"{xxhash.xxh3_64_hexdigest(path.encode('utf-8', 'surrogateescape'))}.json"

    def _read_memo(self, path: str) -> tuple[tuple[int, int, int, int], str] | None:
        f = self._memo_file(path)
        if f is None:
            return None
        try:
            d = json.loads(f.read_bytes())
            if d["path"] != path:
                return None
            return (tuple(d["stat"]), d["hash"])  # type: ignore[return-value]
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def _write_memo(self, path: str, stat_key: tuple[int, int, int, int], digest: str) -> None:
        f = self._memo_file(path)
        if f is None:
            return
        from ._cache import atomic_write

        try:
            atomic_write(f, json.dumps({"path": path, "stat": list(stat_key), "hash": digest}).encode())
        except OSError:
            pass  # the memo is an optimisation only
