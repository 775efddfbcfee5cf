"""Content hashes of the files and folders nodes read, with a stat-keyed memo.

A file is hashed by its bytes (xxh3-128), never by its path. The memo maps (path, size,
mtime_ns, ctime_ns, inode, device) to the hash, in memory and (with a cache) on disk, so an
unchanged file is not read again; a touched but unchanged file is read again and hashes the
same. The inode change time catches an edit whose size and mtime were put back (``touch -d``
cannot set it). A file changed within two seconds of the memo's write, or while it was
being read, is not memoised (it could still change without its stat changing: git's
"racy clean" case).

Folders are hashed by what lies inside them: symbolic links leading out are refused, so a
folder's hash, and any check made on its files, cannot be about content elsewhere.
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
#: folders nested deeper than this below a Folder parameter are an error
MAX_DEPTH = 64
#: files below a Folder parameter beyond this are an error
MAX_FILES = 200_000


def _checked_path(path: os.PathLike | str) -> str:
    """``path`` as a string; a NUL byte (which no file name holds) is an error, not a ValueError."""
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if "\0" in text:
        raise HairgraphError(f"{text!r}: a path cannot contain a NUL character")
    return text
#: timestamps closer than this to the memo's write are not trusted (coarsest common
#: filesystem granularity: FAT's 2 s; ext4, XFS, APFS, NTFS are far finer)
_RACY_NS = 2_000_000_000


def _stat_key(st: os.stat_result) -> tuple[int, ...]:
    """What says a file is unchanged: size, modification and inode-change times in ns
    (the change time moves on every write and on ``touch``, and cannot be set back),
    inode and device."""
    return (st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev)


class FileHasher:
    """Hashes files and folders; ``memo_dir`` (optional) persists the memo between runs."""

    def __init__(self, memo_dir: os.PathLike | str | None = None) -> None:
        self.memo_dir = pathlib.Path(memo_dir) if memo_dir is not None else None
        self._memo: dict[str, tuple[tuple[int, ...], str]] = {}
        self._lock = threading.Lock()
        self.bytes_read = 0

    def file_hash(self, path: os.PathLike | str) -> str:
        """The content hash (32 hex digits) of a file's bytes."""
        path = os.path.abspath(_checked_path(path))
        try:
            st = os.stat(path)
        except OSError as exc:
            raise HairgraphError(f"cannot read {path}: {exc.strerror}") from None
        if not os.path.isfile(path):
            raise HairgraphError(f"{path} is not a file")
        stat_key = _stat_key(st)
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
            after = os.stat(path)
        except OSError as exc:
            raise HairgraphError(f"cannot read {path}: {exc.strerror}") from None
        digest = h.hexdigest()
        # git's racy-clean rule: a file changed within the timestamp granularity of now (the
        # memo's write) could change again without its stat changing; such a file, and one
        # that changed while it was read, is hashed again next time instead of memoised
        changed = max(st.st_mtime_ns, st.st_ctime_ns)
        if _stat_key(after) == stat_key and time.time_ns() - changed > _RACY_NS:
            with self._lock:
                self._memo[path] = (stat_key, digest)
            self._write_memo(path, stat_key, digest)
        return digest

    def folder_hash(self, path: os.PathLike | str) -> str:
        """The hash of every file below a folder: relative POSIX names and contents.

        Symbolic links are not followed out of the folder: a link to a file inside it is
        hashed as that file's content under the link's name, a link to a folder inside it
        as the link's target (its files are hashed where they are), and a link leading
        outside the folder is an error, as is a link loop, a folder nested deeper than
        :data:`MAX_DEPTH` levels or holding more than :data:`MAX_FILES` files. Special files
        (FIFOs, sockets, devices) are skipped: nothing is read from them.
        """
        root = pathlib.Path(os.path.abspath(_checked_path(path)))
        if not root.is_dir():
            raise HairgraphError(f"{root} is not a folder")
        real_root = os.path.realpath(root)
        h = xxhash.xxh3_128()
        n_files = 0

        def add(rel: str, kind: bytes, payload: bytes) -> None:
            name = rel.encode("utf-8", "surrogateescape")
            h.update(len(name).to_bytes(8, "little"))
            h.update(name)
            h.update(kind)
            h.update(payload)

        # an explicit stack, depth-first in sorted order (no recursion: any depth is an error, never a crash)
        stack: list[tuple[str, int]] = [("", 0)]
        while stack:
            rel_dir, depth = stack.pop()
            if depth > MAX_DEPTH:
                raise HairgraphError(f"{root}: {rel_dir} is nested more than {MAX_DEPTH} folders deep")
            try:
                with os.scandir(os.path.join(root, rel_dir)) as it:
                    entries = sorted(it, key=lambda e: e.name)
            except OSError as exc:
                raise HairgraphError(f"cannot read folder {os.path.join(root, rel_dir)}: {exc.strerror}") from None
            subdirs = []
            for entry in entries:
                rel = f"{rel_dir}/{entry.name}" if rel_dir else entry.name
                if entry.is_symlink():
                    target = os.path.realpath(entry.path)
                    if target != real_root and not target.startswith(real_root.rstrip(os.sep) + os.sep):
                        if not os.path.lexists(target) or not os.path.exists(entry.path):
                            add(rel, b"L", os.readlink(entry.path).encode("utf-8", "surrogateescape"))
                            continue  # a dangling link: nothing to read
                        raise HairgraphError(f"{root}: {rel} is a symbolic link leading outside the folder "
                                             f"(to {target}); a folder's content must lie inside it")
                    if os.path.isdir(target):
                        add(rel, b"D", os.path.relpath(target, real_root).encode("utf-8", "surrogateescape"))
                        continue
                    if not os.path.isfile(target):
                        continue
                    digest = self.file_hash(target)
                elif entry.is_dir(follow_symlinks=False):
                    subdirs.append((rel, depth + 1))
                    continue
                elif entry.is_file(follow_symlinks=False):
                    digest = self.file_hash(entry.path)
                else:
                    continue
                n_files += 1
                if n_files > MAX_FILES:
                    raise HairgraphError(f"{root}: more than {MAX_FILES} files below the folder")
                add(rel, b"F", bytes.fromhex(digest))
            stack.extend(reversed(subdirs))
        return h.hexdigest()

    # memo on disk: one small JSON per path, named by a hash of the path
    def _memo_file(self, path: str) -> pathlib.Path | None:
        if self.memo_dir is None:
            return None
        return self.memo_dir / f"{xxhash.xxh3_64_hexdigest(path.encode('utf-8', 'surrogateescape'))}.json"

    def _read_memo(self, path: str) -> tuple[tuple[int, ...], str] | None:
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

    def _write_memo(self, path: str, stat_key: tuple[int, ...], digest: str) -> None:
        f = self._memo_file(path)
        if f is None:
            return
        from ._cache import atomic_write

        try:
            atomic_write(f, json.dumps({"path": path, "stat": list(stat_key), "hash": digest}).encode())
        except OSError:
            pass  # the memo is an optimisation only
