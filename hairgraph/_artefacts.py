"""File artefacts: files a node produces, which the engine writes into the output folder."""

from __future__ import annotations

import dataclasses
import os
import pathlib
import posixpath
from typing import Iterable, Mapping

from ._errors import HairgraphError
from ._porttypes import port_type

__all__ = ["Files", "check_relative_path"]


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

    def __len__(self) -> int:
        return len(self.names)

    def items(self) -> Iterable[tuple[str, bytes]]:
        return zip(self.names, self.blobs)
