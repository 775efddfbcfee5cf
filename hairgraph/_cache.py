"""The content-addressed cache: objects, per-key entries, locks (contracts.md, Cache).

Layout of a cache folder::

    objects/ab/<hash>      serialised output values, named by the xxh3-128 of their bytes
    entries/ab/<key>.json  per cache key: output port -> object hash and value content hash
    locks/ab/<key>.lock    one lock per key, so concurrent runs never compute a key twice
    files/<hash>.json      the stat-keyed memo of file content hashes
    tmp/                   files being written (temporary name, then os.replace)

    runs/<time>-<pid>.json the cache keys each recent run used (``gc --keep-runs``)

Every write goes to ``tmp/`` first and is renamed into place, so a reader (or a run killed
with SIGKILL) never sees a partial object or entry. Objects are verified against their
name on every read: a mismatch (a corrupted or truncated file) deletes the object and is a
miss, so the node is recomputed; never a wrong result. An entry's modification time is its
last use, which ``gc`` evicts by (least recently used first).

Objects of at least :data:`COMPRESS_MIN` bytes are stored compressed with Zstandard at
level :data:`COMPRESS_LEVEL` (``benchmarks/bench_engine.py --codecs`` measured it against
other levels and LZ4: mostly empty voxel grids shrink 8-16x, and decompressing costs
about what copying the raw bytes does), when that at least halves them. An object is still
named by the xxh3-128 of its *uncompressed* bytes, which are verified on every read, so
identical values are one object however they were stored.
"""

from __future__ import annotations

import itertools
import json
import os
import pathlib
import re
import shutil
import sys
import threading
import time
import uuid
from typing import Any

import filelock
import platformdirs
import xxhash
import zstandard

from ._errors import HairgraphError
from ._porttypes import FORMAT_VERSION

__all__ = ["Cache", "KeyLock", "default_cache_dir", "atomic_write", "parse_size", "CACHE_FORMAT", "CACHE_ENV"]

CACHE_ENV = "HAIRGRAPH_CACHE"
COMPRESS_ENV = "HAIRGRAPH_CACHE_COMPRESS"  # "0": store objects uncompressed (a compressing file system)
# Bumped when the layout, the key recipe or the entry format changes; part of every key
# (2: code digests in keys, port type schemas in entries, compressed objects).
CACHE_LAYOUT = 2
CACHE_FORMAT = f"hairgraph.cache/{CACHE_LAYOUT}.{FORMAT_VERSION}"

try:
    import fcntl

    _HAVE_FLOCK = sys.platform != "win32"
except ImportError:  # Windows
    _HAVE_FLOCK = False

# entries are read through a descriptor, in one read of up to _ENTRY_READ bytes, and
# marked used through it where the platform can (POSIX); written with one encoder
# (json.dumps with options makes a new one per call)
_READ_FLAGS = os.O_RDONLY | getattr(os, "O_BINARY", 0)
_ENTRY_READ = 1 << 16
_UTIME_FD = os.utime in os.supports_fd
_COMPACT = json.JSONEncoder(separators=(",", ":"))


_TMP_RE = re.compile(r"^(\d+)-[0-9a-f]+")

# compressed objects: this magic, then one Zstandard frame (with its content size)
_ZSTD_MAGIC = b"HGZSTD1\0"
COMPRESS_MIN = 64 * 1024
COMPRESS_LEVEL = 1
# kept only if it at least halves the object: marginal gains (PNG-filled Files, mesh arrays:
# 1.3x) would cost every later read a decompression for a few megabytes
COMPRESS_RATIO = 0.5
_codec = threading.local()  # zstandard (de)compressors are not thread-safe: one per thread
RUNS_KEPT = 64  # run records kept in runs/ (the oldest go at the next record)


def _compressor() -> zstandard.ZstdCompressor:
    c = getattr(_codec, "c", None)
    if c is None:
        c = _codec.c = zstandard.ZstdCompressor(level=COMPRESS_LEVEL, write_content_size=True)
    return c


def _decompressor() -> zstandard.ZstdDecompressor:
    d = getattr(_codec, "d", None)
    if d is None:
        d = _codec.d = zstandard.ZstdDecompressor()
    return d


def encode_object(data: bytes | memoryview, *, compress: bool = True) -> bytes | memoryview:
    """What an object's file holds: ``data`` compressed (see the module docstring), or
    ``data`` itself when it is small, compresses to more than half, or ``compress`` is False."""
    if not compress or len(data) < COMPRESS_MIN:
        return data
    packed = _compressor().compress(data)
    if len(packed) + len(_ZSTD_MAGIC) > COMPRESS_RATIO * len(data):
        return data
    return _ZSTD_MAGIC + packed


def decode_object(blob: bytes) -> bytes | None:
    """The bytes an object file stands for (decompressed); None if it cannot be decoded."""
    if blob[: len(_ZSTD_MAGIC)] != _ZSTD_MAGIC:
        return blob
    try:
        return _decompressor().decompress(memoryview(blob)[len(_ZSTD_MAGIC):])
    except zstandard.ZstdError:
        return None


def default_cache_dir() -> pathlib.Path:
    """``$HAIRGRAPH_CACHE``, else the user cache directory (``platformdirs``) ``hairgraph``."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return pathlib.Path(env).expanduser()
    return pathlib.Path(platformdirs.user_cache_dir("hairgraph", appauthor=False))


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# temporary names: the process id, a random token drawn once per process and a counter
# (a uuid4 per name cost a cold run of small nodes more than writing the file did)
_temp_names: tuple[int, str, Any] = (-1, "", None)


def temp_name() -> str:
    """A unique temporary file name that says which process wrote it (``<pid>-<hex>``)."""
    global _temp_names
    pid, token, counter = _temp_names
    if pid != os.getpid():  # the first name of this process (a forked child included)
        pid, token, counter = _temp_names = (os.getpid(), uuid.uuid4().hex[:16], itertools.count())
    return f"{pid}-{token}{next(counter):x}"  # a fixed-length token, then the count: no two alike


_WRITE_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_BINARY", 0)


def _write_new(path: str, data: bytes | memoryview) -> None:
    """Create (or truncate) ``path`` holding ``data``: a descriptor, not a buffered file
    object (cache writes are many and mostly small)."""
    fd = os.open(path, _WRITE_FLAGS, 0o666)
    try:
        view = memoryview(data)
        if view.ndim != 1 or view.itemsize != 1:
            view = view.cast("B")
        while view:
            view = view[os.write(fd, view):]
    finally:
        os.close(fd)


def atomic_write(path: os.PathLike | str, data: bytes | memoryview, *, tmp_dir: os.PathLike | str | None = None) -> None:
    """Write ``data`` to ``path`` through a temporary file and :func:`os.replace`."""
    path = os.fspath(path)
    tmp_parent = os.fspath(tmp_dir) if tmp_dir is not None else os.path.dirname(path)
    tmp = os.path.join(tmp_parent, f".tmp-{temp_name()}" if tmp_dir is None else temp_name())
    try:
        try:
            _write_new(tmp, data)
        except FileNotFoundError:
            os.makedirs(tmp_parent, exist_ok=True)
            _write_new(tmp, data)
        try:
            os.replace(tmp, path)
        except FileNotFoundError:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def remove_stale_temps(folder: pathlib.Path, *, prefix: str = "") -> int:
    """Delete temporary files in ``folder`` left by processes that no longer run."""
    removed = 0
    try:
        names = os.listdir(folder)
    except OSError:
        return 0
    for name in names:
        if not name.startswith(prefix):
            continue
        m = _TMP_RE.match(name[len(prefix):])
        if m and not _pid_alive(int(m.group(1))):
            try:
                os.unlink(folder / name)
                removed += 1
            except OSError:
                pass
    return removed


def object_hash(data: bytes | memoryview) -> str:
    return xxhash.xxh3_128_hexdigest(data)


_SIZE_RE = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*([kmgtp]?)(i?b?)\s*$", re.IGNORECASE)


def parse_size(text: str | int) -> int:
    """Bytes from ``"500M"``, ``"2G"``, ``"1.5GiB"``, ``"100kB"`` or a plain number
    (binary multiples: 1K = 1024)."""
    if isinstance(text, int):
        return text
    m = _SIZE_RE.match(text)
    if not m:
        raise ValueError(f"{text!r} is not a size (e.g. 500M, 2G)")
    exp = " kmgtp".index(m.group(2).lower() or " ")
    return int(float(m.group(1)) * 1024**exp)


def format_size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


class KeyLock:
    """An exclusive inter-process lock on a file (``flock`` on POSIX, :mod:`filelock`
    elsewhere). Separate instances exclude each other, also between threads."""

    def __init__(self, path: os.PathLike | str) -> None:
        self.path = os.fspath(path)
        self._fd: int | None = None
        self._fallback = None if _HAVE_FLOCK else filelock.FileLock(self.path, thread_local=False)

    def acquire(self, timeout: float = -1) -> None:
        """Wait for the lock; :class:`TimeoutError` after ``timeout`` seconds (< 0: forever)."""
        if self._fallback is not None:
            try:
                self._fallback.acquire(timeout=timeout)
            except filelock.Timeout:
                raise TimeoutError(self.path) from None
            return
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        except FileNotFoundError:
            os.makedirs(os.path.dirname(self.path), exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        deadline = None if timeout < 0 else time.monotonic() + timeout
        delay = 0.001
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                self._fd = fd
                return
            except BlockingIOError:
                if deadline is not None and time.monotonic() >= deadline:
                    os.close(fd)
                    raise TimeoutError(self.path) from None
                time.sleep(delay)
                delay = min(delay * 2, 0.05)

    def release(self) -> None:
        if self._fallback is not None:
            self._fallback.release()
        elif self._fd is not None:
            fd, self._fd = self._fd, None
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def __enter__(self) -> "KeyLock":
        self.acquire()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


class Cache:
    """A cache folder shared by any number of runs and processes."""

    def __init__(self, root: os.PathLike | str | None = None, *, compress: bool | None = None) -> None:
        """A cache folder (default :func:`default_cache_dir`); ``compress`` (default: unless
        ``$HAIRGRAPH_CACHE_COMPRESS`` is ``0``) stores large objects compressed. Either way
        it reads both kinds."""
        self.root = pathlib.Path(root).expanduser() if root is not None else default_cache_dir()
        self.compress = compress if compress is not None else os.environ.get(COMPRESS_ENV, "1").strip() != "0"
        self.objects = self.root / "objects"
        self.entries = self.root / "entries"
        self.locks = self.root / "locks"
        self.tmp = self.root / "tmp"
        self.files = self.root / "files"
        self.runs = self.root / "runs"
        try:
            for d in (self.objects, self.entries, self.locks, self.tmp, self.files, self.runs):
                d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise HairgraphError(f"cannot use cache folder {self.root}: {exc.strerror}") from None
        remove_stale_temps(self.tmp)
        self._objects, self._entries, self._locks = str(self.objects), str(self.entries), str(self.locks)

    def __repr__(self) -> str:
        return f"Cache({str(self.root)!r})"

    # ------------------------------------------------------------------ paths
    # paths joined by hand (names are hex digits: nothing to normalise); every cache hit
    # and every stored output asks for some, and os.path.join costs more than the lookup
    def _object_path(self, oid: str) -> str:
        return f"{self._objects}{os.sep}{oid[:2]}{os.sep}{oid}"

    def _entry_path(self, key: str) -> str:
        return f"{self._entries}{os.sep}{key[:2]}{os.sep}{key}.json"

    # ------------------------------------------------------------------ objects
    def put_object(self, data: bytes | memoryview) -> str:
        """Store bytes (compressed if large, see the module docstring); returns their hash
        (the object's name). Idempotent."""
        oid = object_hash(data)
        path = self._object_path(oid)
        if not self._object_sound(path, oid, len(data)):  # absent, or corrupt: (re)written, never trusted
            atomic_write(path, encode_object(data, compress=self.compress), tmp_dir=self.tmp)
        return oid

    @staticmethod
    def _object_sound(path: str, oid: str, size: int) -> bool:
        """Whether the object file exists and holds the right bytes (a corrupt one left in
        place would otherwise be kept by every later store of the same bytes)."""
        try:
            with open(path, "rb") as f:
                blob = f.read()
        except OSError:
            return False
        data = decode_object(blob)
        return data is not None and len(data) == size and object_hash(data) == oid

    def get_object(self, oid: str) -> bytes | None:
        """The object's bytes (decompressed), verified; None if missing or corrupted
        (then deleted)."""
        path = self._object_path(oid)
        try:
            with open(path, "rb") as f:
                data = decode_object(f.read())
        except OSError:
            return None
        if data is None or object_hash(data) != oid:
            try:
                os.unlink(path)
            except OSError:
                pass
            return None
        return data

    def has_object(self, oid: str) -> bool:
        return os.path.isfile(self._object_path(oid))

    # ------------------------------------------------------------------ entries
    def get_entry(self, key: str) -> dict[str, Any] | None:
        """The entry of a key (marking it used now), or None."""
        # one descriptor for the read and the use mark (no second path lookup, no buffered
        # file object): a fully cached re-run is mostly this, once per node
        path = self._entry_path(key)
        try:
            fd = os.open(path, _READ_FLAGS)
        except OSError:
            return None
        try:
            data = chunk = os.read(fd, _ENTRY_READ)
            while len(chunk) == _ENTRY_READ:  # a large entry (a short read is its end: entries are small)
                chunk = os.read(fd, _ENTRY_READ)
                data += chunk
            # a partial read could only make invalid JSON (a miss), never another entry
            entry = json.loads(data.decode())
            if not isinstance(entry, dict) or entry.get("format") != CACHE_FORMAT or entry.get("key") != key:
                return None
            try:
                os.utime(fd if _UTIME_FD else path)  # its last use (gc evicts the least recent)
            except OSError:
                pass
            return entry
        except (OSError, ValueError):  # ValueError: also bytes that are not UTF-8
            return None
        finally:
            os.close(fd)

    def put_entry(self, key: str, entry: dict[str, Any]) -> None:
        entry = {"format": CACHE_FORMAT, "key": key, **entry}
        atomic_write(self._entry_path(key), _COMPACT.encode(entry).encode(), tmp_dir=self.tmp)

    def lock(self, key: str) -> KeyLock:
        """The inter-process lock of a key (acquire before computing it)."""
        return KeyLock(f"{self._locks}{os.sep}{key[:2]}{os.sep}{key}.lock")

    # ------------------------------------------------------------------ runs
    def record_run(self, keys: list[str], *, graph: str | None = None) -> None:
        """Record the cache keys a run used (hits and computed), for ``gc(keep_runs=N)``.
        The oldest records beyond :data:`RUNS_KEPT` are removed."""
        doc = {"time": time.time(), "pid": os.getpid(), "graph": graph, "keys": sorted(set(keys))}
        name = f"{time.time_ns():020d}-{os.getpid()}-{uuid.uuid4().hex[:8]}.json"
        atomic_write(self.runs / name, json.dumps(doc, separators=(",", ":")).encode(), tmp_dir=self.tmp)
        try:
            names = sorted(n for n in os.listdir(self.runs) if n.endswith(".json"))
        except OSError:
            return
        for old in names[:-RUNS_KEPT]:
            try:
                os.unlink(self.runs / old)
            except OSError:
                pass

    def recent_runs(self, n: int) -> list[dict[str, Any]]:
        """The latest ``n`` run records (newest first): ``time``, ``graph``, ``keys``."""
        if n <= 0:
            return []
        try:
            names = sorted((x for x in os.listdir(self.runs) if x.endswith(".json")), reverse=True)
        except OSError:
            return []
        out = []
        for name in names:
            try:
                doc = json.loads((self.runs / name).read_bytes())
                if isinstance(doc, dict) and isinstance(doc.get("keys"), list):
                    out.append(doc)
            except (OSError, ValueError):
                continue
            if len(out) == n:
                break
        return out

    # ------------------------------------------------------------------ maintenance
    def _scan(self) -> tuple[list[tuple[float, pathlib.Path, list[str], str]], dict[str, int]]:
        """Entries as ``(last use, path, object ids, node type)`` and object sizes on disk."""
        entries = []
        for p in self.entries.glob("*/*.json"):
            try:
                mtime = p.stat().st_mtime
                d = json.loads(p.read_bytes())
                oids = [o["object"] for o in d.get("outputs", {}).values() if o.get("object") is not None]
                node = str(d.get("node") or "?")
            except (OSError, ValueError, KeyError, TypeError, AttributeError):
                mtime, oids, node = 0.0, [], "?"
            entries.append((mtime, p, oids, node))
        objects = {}
        for p in self.objects.glob("*/*"):
            try:
                objects[p.name] = p.stat().st_size
            except OSError:
                pass
        return entries, objects

    def info(self, *, by_node: bool = False) -> dict[str, Any]:
        """Location, counts and sizes (bytes on disk, compressed objects as stored).

        Parameters
        ----------
        by_node : bool
            Add ``"by_node"``: per node type its entries and the bytes of the objects they
            use (an object several node types use counts for each, so these may add up to
            more than ``bytes``), largest first.
        """
        entries, objects = self._scan()
        out: dict[str, Any] = {"path": str(self.root), "format": CACHE_FORMAT, "entries": len(entries),
                               "objects": len(objects), "bytes": sum(objects.values())}
        if by_node:
            per: dict[str, dict[str, Any]] = {}
            seen: dict[str, set[str]] = {}
            for _mtime, _path, oids, node in entries:
                row = per.setdefault(node, {"entries": 0, "objects": 0, "bytes": 0})
                row["entries"] += 1
                mine = seen.setdefault(node, set())
                for oid in oids:
                    if oid in objects and oid not in mine:
                        mine.add(oid)
                        row["objects"] += 1
                        row["bytes"] += objects[oid]
            out["by_node"] = dict(sorted(per.items(), key=lambda kv: (-kv[1]["bytes"], kv[0])))
        return out

    def clear(self) -> dict[str, Any]:
        """Remove every entry, object and memo."""
        before = self.info()
        for d in (self.entries, self.objects, self.files, self.locks, self.runs):
            shutil.rmtree(d, ignore_errors=True)
            d.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(self.tmp)
        return {"removed_entries": before["entries"], "removed_objects": before["objects"],
                "freed_bytes": before["bytes"]}

    def gc(self, max_size: int | None = None, *, keep_runs: int = 0) -> dict[str, Any]:
        """Evict entries; delete objects no remaining entry uses.

        Parameters
        ----------
        max_size : int, optional
            Evict least recently used entries until the objects the remaining entries use
            total at most this many bytes (on disk). None: no size limit, only
            ``keep_runs`` decides.
        keep_runs : int
            Never evict what the latest ``keep_runs`` runs used (their records in
            ``runs/``), even over ``max_size``; with ``max_size`` None, evict everything
            else.

        Returns
        -------
        dict
            ``removed_entries``, ``removed_objects``, ``freed_bytes``, ``bytes`` and
            ``entries`` kept, ``kept_for_runs`` (entries kept because a recent run used them),
            ``removed_memo_files``.
        """
        if max_size is None and keep_runs <= 0:
            raise HairgraphError("cache gc needs a size (--max-size) or runs to keep (--keep-runs)")
        entries, objects = self._scan()
        protected: set[str] = set()
        for run in self.recent_runs(keep_runs):
            protected.update(str(k) for k in run["keys"])
        # what recent runs used first, then most recently used first
        entries.sort(key=lambda e: (e[1].stem in protected, e[0]), reverse=True)
        budget = max_size if max_size is not None else -1
        keep: set[str] = set()
        total = 0
        removed_entries = 0
        kept_for_runs = 0
        for _mtime, path, oids, _node in entries:
            new = [o for o in set(oids) if o not in keep and o in objects]
            add = sum(objects[o] for o in new)
            complete = len(new) == len(set(oids) - keep)
            if path.stem in protected and complete:
                keep.update(new)
                total += add
                kept_for_runs += 1
                continue
            if total + add <= budget and complete:
                keep.update(new)
                total += add
                continue
            try:
                os.unlink(path)
                removed_entries += 1
                # its lock too (a run holding it meanwhile can at worst compute the key twice)
                os.unlink(os.path.join(self._locks, path.name[:2], path.name[: -len(".json")] + ".lock"))
            except OSError:
                pass
        freed = 0
        removed_objects = 0
        for oid, size in objects.items():
            if oid not in keep:
                try:
                    os.unlink(self._object_path(oid))
                    freed += size
                    removed_objects += 1
                except OSError:
                    pass
        remove_stale_temps(self.tmp)
        memo = self._gc_memo()
        return {"removed_entries": removed_entries, "removed_objects": removed_objects,
                "freed_bytes": freed, "bytes": total, "entries": len(entries) - removed_entries,
                "kept_for_runs": kept_for_runs, "removed_memo_files": memo}

    def _gc_memo(self) -> int:
        """Drop stat-memo files (``files/``) whose file is gone or changed: they can only
        cause a re-read, never a wrong hash, and would otherwise pile up."""
        import json

        removed = 0
        try:
            it = os.scandir(self.files)
        except OSError:
            return 0
        with it:
            for entry in it:
                try:
                    d = json.loads(pathlib.Path(entry.path).read_bytes())
                    st = os.stat(d["path"])
                    stat = [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev]
                    if list(d["stat"]) == stat:
                        continue
                except (OSError, ValueError, KeyError, TypeError):
                    pass
                try:
                    os.unlink(entry.path)
                    removed += 1
                except OSError:
                    pass
        return removed
