"""Code digests: the part of a cache key that follows a node's implementation.

A node's result depends on its code as much as on its inputs and parameters. Its
``version`` says so when its author remembers to bump it; the *code digest* says so
always. It is the xxh3-128 hash over

* the source of the module defining the node and of every module of the same library
  that it imports, directly or through others (``import`` statements anywhere in a file,
  those inside functions included, found by scanning the source, not by importing), and
* the kernel files (``*.cl``, ``*.cu``, ``*.glsl``, ``*.wgsl``, ``*.metal``) in the
  folders of those modules, which nodes read at run time.

The *library* of a module is its top-level package (``mystudio_hair``), or, for node
libraries installed in the engine's namespace, ``hairgraph.<name>`` (``hairgraph.nodes``).
Modules outside it (NumPy, the engine) are not followed: their versions are in the run
report. The digest is conservative: editing any module a node imports, even a part it
does not call, re-runs it; editing a module it does not import never does.

Finding a module's file imports nothing (``_find_spec``): a digest never runs a module
that its node imports only when called. Python sources are read once per process (the
process runs the code it imported, so the source digested is the one loaded; a module
re-imported with :func:`importlib.reload` re-registers its nodes and is read again).
Kernel files are read at run time, so their digest follows the files: each run
re-checks their size and modification time, once per folder and file in a run
(``run_memo``; a memo keyed by ``stat`` avoids re-reading unchanged files).
"""

from __future__ import annotations

import importlib.util
import os
import re
import sys
import threading
from typing import Any

import xxhash

__all__ = ["code_digest", "library_root", "module_closure", "forget_module", "KERNEL_SUFFIXES"]

KERNEL_SUFFIXES = (".cl", ".cu", ".glsl", ".wgsl", ".metal")

_lock = threading.Lock()
_source_digest: dict[str, tuple[str, str | None]] = {}  # module -> (digest of its source, file)
_imports: dict[str, tuple[str, ...]] = {}  # module -> library modules it imports
_kernel_memo: dict[str, tuple[tuple[int, int, int], str]] = {}  # path -> (stat, digest)


def library_root(module: str) -> str:
    """The library a module belongs to: its top-level package, or ``hairgraph.<name>``
    for a library in the engine's namespace (``hairgraph.nodes.strands`` -> ``hairgraph.nodes``)."""
    parts = module.split(".")
    if parts[0] == "hairgraph" and len(parts) > 1:
        return ".".join(parts[:2])
    return parts[0]


def _in_library(name: str, root: str) -> bool:
    return name == root or name.startswith(root + ".")


def _find_spec(name: str) -> Any:
    """The spec the import system would find for ``name``, without importing anything.

    ``importlib.util.find_spec("a.b.c")`` imports ``a.b`` first: a digest would run every
    module a node imports only inside a function (and the heavy dependencies those import)
    at its first run in a process. This asks the same finders (``sys.meta_path``) with the
    parent's ``__path__``, or, for a parent not imported yet, its spec's search locations.
    """
    parent, _, _ = name.rpartition(".")
    if not parent:
        return importlib.util.find_spec(name)  # a top-level name imports nothing
    mod = sys.modules.get(parent)
    if mod is not None:
        path = getattr(mod, "__path__", None)
    else:
        pspec = _find_spec(parent)
        path = pspec.submodule_search_locations if pspec is not None else None
    if path is None:  # the parent is a module, not a package: `name` is one of its attributes
        return None
    for finder in sys.meta_path:
        find = getattr(finder, "find_spec", None)
        if find is not None:
            spec = find(name, path)
            if spec is not None:
                return spec
    return None


def _module_file(name: str) -> str | None:
    mod = sys.modules.get(name)
    path = getattr(mod, "__file__", None) if mod is not None else None
    if path is None:
        try:
            spec = _find_spec(name)
        except (ImportError, ValueError, AttributeError, TypeError):
            return None
        path = spec.origin if spec is not None and spec.has_location else None
    if path is None or not path.endswith(".py"):
        return None
    return path


def _is_package(name: str, path: str) -> bool:
    return os.path.basename(path) == "__init__.py"


def _read_source(name: str) -> tuple[str, str | None, bytes | None]:
    path = _module_file(name)
    if path is None:
        return xxhash.xxh3_128_hexdigest(f"no source: {name}".encode()), None, None
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return xxhash.xxh3_128_hexdigest(f"unreadable: {name}".encode()), path, None
    return xxhash.xxh3_128_hexdigest(data), path, data


_IMPORT_RE = re.compile(
    rb"^[ \t]*(?:from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#;]*)|import[ \t]+([^\n#;]*))", re.MULTILINE)


def _parse_imports(name: str, path: str | None, data: bytes | None, root: str) -> tuple[str, ...]:
    """The library modules that the source of ``name`` imports (anywhere in the file).

    A line scan, not a parse (parsing a node library's every module took a third of a
    second): an ``import`` in a string or comment can only add a module to the digest,
    which makes it more conservative, never stale."""
    if data is None or path is None:
        return ()
    package = name if _is_package(name, path) else name.rpartition(".")[0]
    found: set[str] = set()
    for m in _IMPORT_RE.finditer(data):
        source, names, plain = m.group(1), m.group(2), m.group(3)
        if plain is not None:
            for item in plain.decode(errors="replace").split(","):
                item = item.split(" as ")[0].strip()
                if item:
                    found.add(item)
            continue
        mod = source.decode(errors="replace")
        level = len(mod) - len(mod.lstrip("."))
        mod = mod[level:]
        if level:
            base_parts = package.split(".")
            if level > 1:
                base_parts = base_parts[: len(base_parts) - (level - 1)]
            base = ".".join(base_parts)
            target = f"{base}.{mod}" if mod else base
        else:
            target = mod
        found.add(target)
        for item in names.decode(errors="replace").strip("()").replace("\\", " ").split(","):
            item = item.split(" as ")[0].strip()
            if item.isidentifier():  # `from . import _grow`: a submodule, if there is one
                found.add(f"{target}.{item}")
    out = set()
    for mod in found:
        if not _in_library(mod, root):
            continue
        # an imported name that is not a module (a function) has no file: dropped here
        if _module_file(mod) is not None:
            out.add(mod)
        # importing a.b.c runs the packages a.b too
        parts = mod.split(".")
        for i in range(len(root.split(".")), len(parts)):
            parent = ".".join(parts[:i])
            if _module_file(parent) is not None:
                out.add(parent)
    out.discard(name)
    return tuple(sorted(out))


def _ensure(name: str, root: str) -> None:
    if name in _source_digest:
        return
    digest, path, data = _read_source(name)
    _source_digest[name] = (digest, path)
    _imports[name] = _parse_imports(name, path, data, root)


def forget_module(name: str) -> None:
    """Read ``name``'s source again at its next digest (called when a module registers
    its nodes, so that a reloaded module is digested as reloaded)."""
    with _lock:
        _source_digest.pop(name, None)
        _imports.pop(name, None)


def module_closure(module: str) -> list[str]:
    """``module`` and every module of its library that it imports, directly or not (sorted)."""
    root = library_root(module)
    with _lock:
        seen = {module}
        todo = [module]
        while todo:
            m = todo.pop()
            _ensure(m, root)
            for dep in _imports[m]:
                if dep not in seen:
                    seen.add(dep)
                    todo.append(dep)
    return sorted(seen)


def _kernel_digest(path: str) -> str | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    stat = (st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    memo = _kernel_memo.get(path)
    if memo is not None and memo[0] == stat:
        return memo[1]
    try:
        with open(path, "rb") as f:
            digest = xxhash.xxh3_128_hexdigest(f.read())
    except OSError:
        return None
    _kernel_memo[path] = (stat, digest)
    return digest


def _kernel_files(folders: set[str], memo: dict[str, Any] | None = None) -> list[str]:
    files = []
    for folder in sorted(folders):
        listed = memo.get(folder) if memo is not None else None
        if listed is None:
            try:
                names = os.listdir(folder)
            except OSError:
                names = []
            listed = [os.path.join(folder, n) for n in sorted(names) if n.endswith(KERNEL_SUFFIXES)]
            if memo is not None:
                memo[folder] = listed
        files += listed
    return files


def code_digest(module: str, *, details: bool = False, run_memo: dict[str, Any] | None = None) -> Any:
    """The code digest of the nodes defined in ``module`` (32 hex digits).

    Parameters
    ----------
    module : str
        The module that defines the node (``NodeSpec.module``).
    details : bool
        Return ``(digest, {name: digest})`` instead: what went into it, by module name
        and by kernel file (``package/file.cl``: the same on every machine, whatever the
        install path).
    run_memo : dict, optional
        Shared by the digests of one run (an empty dict at its start): each folder is
        listed and each kernel file checked once per run, not once per node module (the
        modules of one library share most of their folders). The next run, with a new
        memo, sees files edited meanwhile.

    Returns
    -------
    str or tuple
    """
    mods = module_closure(module)
    h = xxhash.xxh3_128()
    parts: dict[str, str] = {}
    folders: dict[str, str] = {}  # folder -> the package it is (kernel files are named by it, not by path)
    with _lock:
        sources = [(m, *_source_digest[m]) for m in mods]
    for m, digest, path in sources:
        parts[m] = digest
        if path is not None:
            folders.setdefault(os.path.dirname(path), m if _is_package(m, path) else m.rpartition(".")[0] or m)
    listings = run_memo.setdefault("folders", {}) if run_memo is not None else None
    kernels = run_memo.setdefault("kernels", {}) if run_memo is not None else None
    with _lock:
        for path in _kernel_files(set(folders), listings):
            if kernels is None:
                digest = _kernel_digest(path)
            elif path in kernels:
                digest = kernels[path]
            else:
                digest = kernels[path] = _kernel_digest(path)
            if digest is not None:
                parts[f"{folders[os.path.dirname(path)]}/{os.path.basename(path)}"] = digest
    for name in sorted(parts):
        h.update(name.encode() + b"\0" + parts[name].encode() + b"\n")
    digest = h.hexdigest()
    return (digest, parts) if details else digest
