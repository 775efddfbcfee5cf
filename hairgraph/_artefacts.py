"""File artefacts: files a node produces, which the engine writes into the output folder."""

from __future__ import annotations

import dataclasses
import os
import pathlib
import posixpath
from typing import Iterable, Mapping

from ._errors import HairgraphError
from ._porttypes import port_type

__all__ = ["Files", "check_relative_path", "write_files", "check_out_dir", "recover_outputs"]


def check_relative_path(name: str) -> str:
    """Return ``name`` normalised if it is a relative POSIX path that stays inside its folder."""
    if not isinstance(name, str) or not name:
        raise HairgraphError(f"artefact path {name!r} must be a non-empty string")
    if "\\" in name or name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        raise HairgraphError(f"artefact path {name!r} must be relative (POSIX, no drive)")
    norm = posixpath.normpath(name)
    if norm == "." or norm.startswith("../") or norm == "..":
        raise HairgraphError(f"artefact path {name!r} leaves the output folder")
    return norm


@port_type("Files")
@dataclasses.dataclass(frozen=True)
class Files:
    """Files a node produced: relative paths and their bytes.

    The engine writes the files of every graph output of this type into ``--out``
    atomically, and writes them again from the cache when they are missing.

    Examples
    --------
    >>> f = Files.from_mapping({"layers/a.txt": b"hello"})
    >>> f.names
    ('layers/a.txt',)
    """

    names: tuple[str, ...]
    blobs: tuple[bytes, ...]

    def __post_init__(self) -> None:
        if len(self.names) != len(self.blobs):
            raise HairgraphError("Files: names and blobs differ in length")
        normed = tuple(check_relative_path(n) for n in self.names)
        if len(set(normed)) != len(normed):
            raise HairgraphError(f"Files: duplicate paths in {normed}")
        object.__setattr__(self, "names", normed)

    @classmethod
    def from_mapping(cls, files: Mapping[str, bytes]) -> "Files":
        items = sorted(files.items())
        return cls(tuple(k for k, _ in items), tuple(bytes(v) for _, v in items))

    @classmethod
    def from_dir(cls, root: os.PathLike | str) -> "Files":
        """Every file below ``root``, named relative to it (sorted, so deterministic)."""
        root = pathlib.Path(root)
        files = {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
        return cls.from_mapping(files)

    def merged(self, others: Iterable["Files"]) -> "Files":
        files = dict(zip(self.names, self.blobs))
        for o in others:
            files.update(zip(o.names, o.blobs))
        return Files.from_mapping(files)

    def under(self, folder: str) -> "Files":
        """The same files, named below ``folder`` (a relative path; "" leaves them as they are)."""
        if not folder:
            return self
        folder = check_relative_path(folder)
        return Files(tuple(f"{folder}/{n}" for n in self.names), self.blobs)

    def __len__(self) -> int:
        return len(self.names)

    def items(self) -> Iterable[tuple[str, bytes]]:
        return zip(self.names, self.blobs)


def _inside(path: pathlib.Path, root: pathlib.Path) -> bool:
    return os.path.commonpath([str(path), str(root)]) == str(root)


def check_out_dir(out_dir: os.PathLike | str) -> pathlib.Path:
    """``out_dir`` as an absolute path if it is a folder or could be made one (checked
    before a run starts, without creating anything); :class:`HairgraphError` saying why
    not otherwise."""
    text = os.fspath(out_dir)
    if "\0" in os.fsdecode(text):
        raise HairgraphError(f"output folder {text!r}: a path cannot contain a NUL character")
    path = pathlib.Path(os.path.abspath(text))
    probe = path
    while True:
        if probe.is_symlink() and not probe.exists():
            raise HairgraphError(f"output folder {path}: {probe} is a dangling symbolic link")
        if probe.exists():
            if not probe.is_dir():
                what = "is a file" if probe == path else f"cannot be made: {probe} is a file"
                raise HairgraphError(f"output folder {path} {what}, not a folder")
            if not os.access(probe, os.W_OK | os.X_OK):
                raise HairgraphError(f"output folder {path}: {probe} is not writable")
            return path
        if probe.parent == probe:
            raise HairgraphError(f"output folder {path} cannot be made")
        probe = probe.parent


def _os_error(name: str, path: pathlib.Path, exc: OSError) -> HairgraphError:
    return HairgraphError(f"artefact {name!r}: cannot write {path}: {exc.strerror or exc}")


STAGING_PREFIX = ".hairgraph-staging-"
JOURNAL = ".hairgraph-commit.json"
MANIFEST = ".hairgraph-outputs.json"


class _FolderLock:
    """An exclusive lock on a folder itself (``flock`` on its descriptor; nothing is created
    in it). Where ``flock`` is missing, writers of one folder are not serialised."""

    def __init__(self, path: pathlib.Path) -> None:
        self.path = path
        self.fd: int | None = None

    def __enter__(self) -> "_FolderLock":
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return self
        self.fd = os.open(self.path, os.O_RDONLY)
        fcntl.flock(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.fd is not None:
            os.close(self.fd)  # releases the flock
            self.fd = None


def _target_parent(root: pathlib.Path, name: str, rel: str) -> pathlib.Path:
    """The folder ``rel`` goes into, checked (made if missing) inside ``root``."""
    parent = root
    for part in pathlib.PurePosixPath(rel).parts[:-1]:
        parent = parent / part
        if parent.is_symlink() and not parent.exists():
            raise HairgraphError(f"artefact {name!r}: {parent} is a dangling symbolic link, not a folder")
        if not parent.exists():
            try:
                parent.mkdir()
            except OSError as exc:
                raise _os_error(name, parent, exc) from None
        if not _inside(parent.resolve(), root):
            raise HairgraphError(f"artefact {name!r}: {parent} leads outside the output folder {root}")
        if not parent.is_dir():
            raise HairgraphError(f"artefact {name!r}: {parent} is a file, not a folder")
    return parent


def recover_outputs(out_dir: os.PathLike | str) -> int:
    """Finish or undo what a killed run left in an output folder (call with its lock held):
    a committed set whose renames were cut short is completed (the journal lists them); a
    staging folder of a run that died before committing is removed, as are stale ``.tmp-``
    files. Returns the number of files moved into place."""
    import json
    import shutil

    from ._cache import remove_stale_temps

    root = pathlib.Path(out_dir)
    moved = 0
    journal = root / JOURNAL
    if journal.is_file():
        try:
            doc = json.loads(journal.read_bytes())
            staging = root / doc["staging"]
            for rel in doc["files"]:
                src = staging / rel
                if src.is_file():
                    dst = root / rel
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, dst)
                    moved += 1
        except (OSError, ValueError, KeyError, TypeError):
            pass  # a journal that cannot be read was never complete: its rename is the commit
        journal.unlink(missing_ok=True)
    try:
        names = os.listdir(root)
    except OSError:
        return moved
    for name in names:
        if name.startswith(STAGING_PREFIX):  # with the folder's lock held, every one is stale
            shutil.rmtree(root / name, ignore_errors=True)
    remove_stale_temps(root, prefix=".tmp-")
    return moved


def write_files(files: Files, out_dir: os.PathLike | str) -> list[pathlib.Path]:
    """Write ``files`` below ``out_dir`` as one set: all of them or none.

    The files that differ from what is there are written into a staging folder inside
    ``out_dir``; then a journal naming them is renamed into place (the commit), they are
    renamed to their places, a manifest (``.hairgraph-outputs.json``: every file of the set
    with its content hash) replaces the previous one, and the journal goes. A run killed
    before the commit leaves the previous files untouched (its staging folder is removed by
    the next write); one killed after it is completed by the next write
    (:func:`recover_outputs`), which also runs first in every later write. Writers of the
    same folder take turns (a lock file). A file that already holds the same bytes is left
    alone. No write leaves ``out_dir``: names are relative and normalised, and a symbolic
    link inside ``out_dir`` that points outside it is refused. Returns the paths written or
    already up to date, in the order of ``files``.
    """
    import json
    import shutil

    import xxhash

    from ._cache import atomic_write, temp_name

    root = check_out_dir(out_dir)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HairgraphError(f"cannot make the output folder {root}: {exc.strerror or exc}") from None
    root = root.resolve()
    with _FolderLock(root):
        recover_outputs(root)
        paths: list[pathlib.Path] = []
        changed: list[tuple[str, bytes]] = []
        for name, blob in files.items():  # every check before anything is written
            rel = check_relative_path(name)
            target = _target_parent(root, name, rel) / pathlib.PurePosixPath(rel).name
            if target.is_dir() and not target.is_symlink():
                raise HairgraphError(f"artefact {name!r}: {target} is a folder")
            try:
                same = (not target.is_symlink() and target.is_file() and target.stat().st_size == len(blob)
                        and target.read_bytes() == blob)
            except OSError:
                same = False
            if not same:
                changed.append((rel, blob))
            paths.append(target)
        manifest = json.dumps({"format": "hairgraph.outputs/1", "files": {
            check_relative_path(n): xxhash.xxh3_128_hexdigest(b) for n, b in files.items()}}, indent=1,
            sort_keys=True).encode()
        try:
            if (root / MANIFEST).read_bytes() == manifest and not changed:
                return paths
        except OSError:
            pass
        staging = root / f"{STAGING_PREFIX}{temp_name()}"
        rels = [rel for rel, _ in changed] + [MANIFEST]
        try:
            for rel, blob in changed + [(MANIFEST, manifest)]:
                dst = staging / rel
                dst.parent.mkdir(parents=True, exist_ok=True)
                with open(dst, "wb") as f:
                    f.write(blob)
            # the commit: from here on the set is complete, by this process or the next writer
            atomic_write(root / JOURNAL, json.dumps({"staging": staging.name, "files": rels}).encode())
        except OSError as exc:
            shutil.rmtree(staging, ignore_errors=True)
            raise HairgraphError(f"cannot write the outputs into {root}: {exc.strerror or exc}") from None
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        try:
            recover_outputs(root)  # moves the set into place, removes the journal and the staging folder
        except OSError as exc:
            raise HairgraphError(f"cannot move the outputs into {root}: {exc.strerror or exc} (the next "
                                 f"write completes them)") from None
        return paths
