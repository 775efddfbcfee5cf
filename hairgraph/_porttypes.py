"""Port types: registered data types that hash themselves and serialise without pickle.

A port type is a frozen dataclass whose fields are numpy arrays, plain JSON values
(None, bool, int, float, str), other port types, or tuples / dicts (str keys) of these.
Registering it with :func:`port_type` gives it

* a stable name (what ``hairgraph nodes`` shows and graph validation compares) and a
  schema version (``port_type("Name", version=N)``; bump it when the meaning of the
  stored fields changes),
* a content hash (:func:`content_hash`): the type's name, schema version and field names,
  arrays by dtype, shape and bytes, the rest as canonical JSON, nested values
  recursively; never Python's ``hash()``,
* a cache format (:func:`dump` / :func:`load`): a JSON header (the value's structure,
  each port type with its schema version and field names, and per array its dtype, shape
  and offset) followed by the raw array bytes. A stored value whose version or field
  names differ from the class's (a field added or removed since) does not load
  (:class:`SchemaMismatch`): the cache treats it as a miss and the node runs again.

Plain Python values (``int``, ``float``, ``str``, ``bool``, ``dict``) are port types too,
registered under those names, so small results (a reprojection error, a report) can
travel between nodes.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import typing
from typing import Any, Callable, TypeVar

import numpy as np
import xxhash

from ._errors import HairgraphError

__all__ = [
    "port_type",
    "type_name",
    "lookup_type",
    "registered_types",
    "content_hash",
    "dump",
    "load",
    "canonical_json",
    "Hasher",
    "SchemaMismatch",
    "type_schema",
]

T = TypeVar("T")

_REGISTRY: dict[str, type] = {}
_NAMES: dict[type, str] = {}
_VERSIONS: dict[type, int] = {}
_SCHEMAS: dict[type, str] = {}
_SCHEMAS_BY_NAME: dict[str, str] = {}

# Bumped whenever the byte layout fed to the hasher or the dump format changes
# (2: port types' schema versions in hashes and headers).
FORMAT_VERSION = 2


class SchemaMismatch(HairgraphError):
    """A stored value of a port type whose schema (version, field names) has changed since."""


def port_type(name: str, *, version: int = 1) -> Callable[[type[T]], type[T]]:
    """Register a frozen dataclass as a port type called ``name``.

    Parameters
    ----------
    name : str
        The name graph files, ``hairgraph nodes`` and error messages use (``"Mesh"``).
        Third-party packages should prefix it (``"mystudio.Groom"``).
    version : int
        The schema version: bump it when stored values would mean something else (a
        field's units or layout change). Adding or removing a field needs no bump: the
        field names are part of the schema already. Values cached under another schema
        are misses, never objects with missing attributes.

    Examples
    --------
    >>> import dataclasses, numpy as np
    >>> @port_type("example.Points")
    ... @dataclasses.dataclass(frozen=True)
    ... class Points:
    ...     xyz: np.ndarray
    """

    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise HairgraphError(f"port type {name!r}: version must be a positive integer")

    def register(cls: type[T]) -> type[T]:
        if not (dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen):
            raise HairgraphError(f"port type {name!r}: {cls.__qualname__} must be a frozen dataclass")
        existing = _REGISTRY.get(name)
        if existing is not None and existing.__qualname__ != cls.__qualname__:
            raise HairgraphError(
                f"port type {name!r} is already registered by {existing.__module__}.{existing.__qualname__}"
            )
        _REGISTRY[name] = cls
        _NAMES[cls] = name
        _VERSIONS[cls] = version
        _SCHEMAS.pop(cls, None)
        _SCHEMAS_BY_NAME.pop(name, None)
        return cls

    return register


def _field_names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def schema_of(name: str) -> str | None:
    """The schema (:func:`type_schema`) of the port type registered as ``name``; None if
    none is."""
    schema = _SCHEMAS_BY_NAME.get(name)
    if schema is None:
        cls = _REGISTRY.get(name)
        if cls is None:
            return None
        schema = _SCHEMAS_BY_NAME[name] = type_schema(cls)
    return schema


def type_schema(cls: type) -> str:
    """A port type's schema as a short string, ``"Name/version:fields-digest"``: what the
    cache compares before it serves a stored value of that type."""
    schema = _SCHEMAS.get(cls)
    if schema is None:
        name = type_name(cls)
        if dataclasses.is_dataclass(cls):
            fields = xxhash.xxh3_64_hexdigest(",".join(_field_names(cls)).encode())
            schema = f"{name}/{_VERSIONS.get(cls, 1)}:{fields}"
        else:
            schema = name
        _SCHEMAS[cls] = schema
    return schema


def _register_builtin(name: str, cls: type) -> None:
    _REGISTRY[name] = cls
    _NAMES[cls] = name


for _builtin in (int, float, str, bool, dict, list):
    _register_builtin(_builtin.__name__, _builtin)
_register_builtin("ndarray", np.ndarray)


def type_name(cls: Any) -> str:
    """The registered name of a port type class (or ``repr`` of an unregistered one)."""
    origin = typing.get_origin(cls)
    if origin is not None and origin is not typing.Union:
        cls = origin
    return _NAMES.get(cls, getattr(cls, "__qualname__", repr(cls)))


def lookup_type(name: str) -> type:
    """The port type class registered as ``name``; :class:`KeyError` if none."""
    return _REGISTRY[name]


def is_registered(cls: Any) -> bool:
    return cls in _NAMES


def registered_types() -> dict[str, type]:
    """All registered port types by name."""
    return dict(_REGISTRY)


# --------------------------------------------------------------------------- canonical JSON


def _normalise(value: Any) -> Any:
    """Make a JSON-able value canonical: tuples become lists, integral floats become ints."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        if math.isfinite(f) and f == int(f) and abs(f) < 2**53:
            return int(f)
        if not math.isfinite(f):
            return repr(f)  # JSON has no inf/nan; keep them distinct and stable
        return f
    if isinstance(value, dict):
        return {str(k): _normalise(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_normalise(v) for v in value]
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return _normalise(value.item())
    raise TypeError(f"not a JSON value: {type(value).__name__}")


# one encoder for every call: json.dumps with options builds a new one each time (every
# cache key encodes its node's parameters)
_CANONICAL = json.JSONEncoder(sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def canonical_json(value: Any) -> str:
    """Sorted-key, compact JSON with numbers normalised (``1.0`` and ``1`` are the same)."""
    value = _normalise(value)
    # numbers directly, as the encoder writes them (normalised floats are finite): the
    # content hash of every scalar output is this
    if type(value) is float:
        return float.__repr__(value)
    if type(value) is int:
        return int.__repr__(value)
    return _CANONICAL.encode(value)


# --------------------------------------------------------------------------- hashing


class Hasher:
    """Incremental 128-bit xxh3 hash over a typed byte stream.

    Each item is framed by a tag and its length, so that different structures can never
    produce the same stream.
    """

    __slots__ = ("_h",)

    def __init__(self) -> None:
        self._h = xxhash.xxh3_128()

    def update_bytes(self, tag: bytes, data: bytes | memoryview) -> None:
        self._h.update(tag)
        self._h.update(len(data).to_bytes(8, "little"))
        self._h.update(data)

    def update_str(self, tag: bytes, text: str) -> None:
        self.update_bytes(tag, text.encode())

    def update_array(self, array: np.ndarray) -> None:
        shape = array.shape  # before ascontiguousarray, which makes 0-d arrays 1-d
        array = np.ascontiguousarray(array)
        if array.dtype.hasobject:
            raise HairgraphError("object arrays cannot be hashed or cached")
        self.update_str(b"A", f"{array.dtype.str}{shape}")
        # a flat byte view avoids a copy of large arrays (and, unlike memoryview.cast, works
        # for empty arrays of any shape)
        self.update_bytes(b"D", memoryview(array.reshape(-1).view(np.uint8)))

    def update_value(self, value: Any) -> None:
        """Hash any port-type value, nested values included."""
        if isinstance(value, np.ndarray):
            self.update_array(value)
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            self.update_str(b"T", type_name(type(value)))
            self.update_str(b"S", str(_VERSIONS.get(type(value), 1)))
            for field in dataclasses.fields(value):
                self.update_str(b"F", field.name)
                self.update_value(getattr(value, field.name))
        elif isinstance(value, (tuple, list)):
            self.update_str(b"L", str(len(value)))
            for item in value:
                self.update_value(item)
        elif isinstance(value, dict):
            self.update_str(b"M", str(len(value)))
            for key in sorted(value, key=str):
                self.update_str(b"K", str(key))
                self.update_value(value[key])
        elif isinstance(value, bytes):
            self.update_bytes(b"B", value)
        else:
            self.update_str(b"J", canonical_json(value))

    def hexdigest(self) -> str:
        return self._h.hexdigest()


def content_hash(value: Any) -> str:
    """The content hash of a port-type value (32 hex digits).

    Examples
    --------
    >>> content_hash(np.zeros(3)) == content_hash(np.zeros(3))
    True
    >>> content_hash(np.zeros(3)) == content_hash(np.zeros(3, np.float32))
    False
    """
    if type(value) in _SCALARS:  # the stream update_value gives, in one call (most outputs of small nodes)
        text = canonical_json(value).encode()
        return xxhash.xxh3_128_hexdigest(_VERSION_FRAME + b"J" + len(text).to_bytes(8, "little") + text)
    h = Hasher()
    h.update_str(b"V", str(FORMAT_VERSION))
    h.update_value(value)
    return h.hexdigest()


_SCALARS = frozenset({float, int, str, bool, type(None)})
_VERSION_FRAME = b"V" + len(str(FORMAT_VERSION).encode()).to_bytes(8, "little") + str(FORMAT_VERSION).encode()


# --------------------------------------------------------------------------- serialisation


def _encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise HairgraphError("object arrays cannot be cached")
        key = f"a{len(arrays)}"
        arrays[key] = value
        return {"$array": key}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        name = type_name(type(value))
        if name not in _REGISTRY:
            raise HairgraphError(f"{type(value).__qualname__} is not a registered port type")
        return {
            "$type": name,
            "v": _VERSIONS.get(type(value), 1),
            "fields": {f.name: _encode(getattr(value, f.name), arrays) for f in dataclasses.fields(value)},
        }
    if isinstance(value, tuple):
        return {"$tuple": [_encode(v, arrays) for v in value]}
    if isinstance(value, list):
        return [_encode(v, arrays) for v in value]
    if isinstance(value, dict):
        return {"$dict": [[str(k), _encode(v, arrays)] for k, v in value.items()]}
    if isinstance(value, bytes):
        key = f"a{len(arrays)}"
        arrays[key] = np.frombuffer(value, dtype=np.uint8)
        return {"$bytes": key}
    if isinstance(value, float) and not math.isfinite(value):
        return {"$float": repr(value)}
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    raise HairgraphError(f"cannot cache a value of type {type(value).__qualname__}")


def _decode(node: Any, arrays: Any) -> Any:
    if isinstance(node, list):
        return [_decode(v, arrays) for v in node]
    if not isinstance(node, dict):
        return node
    if "$array" in node:
        return arrays[node["$array"]]
    if "$bytes" in node:
        return arrays[node["$bytes"]].tobytes()
    if "$tuple" in node:
        return tuple(_decode(v, arrays) for v in node["$tuple"])
    if "$dict" in node:
        return {k: _decode(v, arrays) for k, v in node["$dict"]}
    if "$float" in node:
        return float(node["$float"])
    if "$type" in node:
        cls = _REGISTRY.get(node["$type"])
        if cls is None:
            raise HairgraphError(f"cached value has unknown port type {node['$type']!r}")
        stored_version = node.get("v", 1)
        expected = _field_names(cls)
        if stored_version != _VERSIONS.get(cls, 1) or sorted(node["fields"]) != sorted(expected):
            raise SchemaMismatch(
                f"cached {node['$type']} has schema version {stored_version} and fields "
                f"({', '.join(node['fields'])}); the class has version {_VERSIONS.get(cls, 1)} and fields "
                f"({', '.join(expected)})")
        fields = {k: _decode(v, arrays) for k, v in node["fields"].items()}
        obj = cls.__new__(cls)
        # bypass __init__/__post_init__ validation: the value was valid when stored, and
        # its fields are exactly the class's (checked above)
        for k, v in fields.items():
            object.__setattr__(obj, k, v)
        return obj
    raise HairgraphError(f"malformed cache document: {sorted(node)}")


_JSON_MAGIC = b"HGJSON\n"
_RAW_MAGIC = b"HGRAW1\n\0"
_ALIGN = 64


def _aligned(n: int) -> int:
    return (n + _ALIGN - 1) // _ALIGN * _ALIGN


def _descr_from_json(descr: Any) -> Any:
    """A dtype descr back from JSON, which turned its tuples into lists: a structured
    dtype is a list of (name, descr[, shape]) fields."""
    if not isinstance(descr, list):
        return descr
    fields = []
    for name, sub, *shape in descr:
        fields.append((name, _descr_from_json(sub), *(tuple(x) for x in shape)))
    return fields


def dump(value: Any) -> bytes:
    """Serialise a port-type value to bytes; no pickle anywhere.

    The layout: a magic line, the length of a JSON header, the header (the value's
    structure, and per array its dtype, shape and offset), then every array's raw bytes,
    each 64-byte aligned, so :func:`load` maps them without copying. A value without arrays
    is its JSON structure alone, after a short magic line. (Objects written by earlier
    versions as ``.npz`` still load.)
    """
    arrays: dict[str, np.ndarray] = {}
    structure = _encode(value, arrays)
    if not arrays:
        doc = json.dumps({"format": FORMAT_VERSION, "value": structure}, separators=(",", ":"))
        return _JSON_MAGIC + doc.encode()
    layout: dict[str, Any] = {}
    parts: list[Any] = []
    offset = 0
    for key, array in arrays.items():
        shape = list(array.shape)  # before ascontiguousarray, which makes 0-d arrays 1-d
        array = np.ascontiguousarray(array)
        layout[key] = {"descr": np.lib.format.dtype_to_descr(array.dtype), "shape": shape, "offset": offset}
        parts.append(array.reshape(-1).view(np.uint8))
        end = offset + array.nbytes
        offset = _aligned(end)
        parts.append(bytes(offset - end))
    header = json.dumps({"format": FORMAT_VERSION, "value": structure, "arrays": layout},
                        separators=(",", ":")).encode()
    head = _RAW_MAGIC + len(header).to_bytes(8, "little") + header
    # one copy of every array, straight into the result
    return b"".join([head, bytes(_aligned(len(head)) - len(head)), *parts])


def load(data: bytes) -> Any:
    """Inverse of :func:`dump`. Arrays come back read-only (views of ``data``)."""
    if data[: len(_JSON_MAGIC)] == _JSON_MAGIC:
        doc = json.loads(bytes(data[len(_JSON_MAGIC):]).decode())
        if doc.get("format") != FORMAT_VERSION:
            raise HairgraphError(f"cache format {doc.get('format')} is not {FORMAT_VERSION}")
        return _decode(doc["value"], {})
    if data[: len(_RAW_MAGIC)] == _RAW_MAGIC:
        size = int.from_bytes(data[8:16], "little")
        doc = json.loads(bytes(data[16:16 + size]).decode())
        if doc.get("format") != FORMAT_VERSION:
            raise HairgraphError(f"cache format {doc.get('format')} is not {FORMAT_VERSION}")
        start = _aligned(16 + size)
        arrays = {}
        for key, item in doc["arrays"].items():
            dtype = np.lib.format.descr_to_dtype(_descr_from_json(item["descr"]))
            shape = tuple(item["shape"])
            count = math.prod(shape)
            if count == 0:
                array = np.empty(shape, dtype)
            else:
                array = np.frombuffer(data, dtype, count=count, offset=start + item["offset"]).reshape(shape)
            array.setflags(write=False)
            arrays[key] = array
        return _decode(doc["value"], arrays)
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    doc = json.loads(arrays.pop("__structure__").tobytes().decode())
    if doc.get("format") != FORMAT_VERSION:
        raise HairgraphError(f"cache format {doc.get('format')} is not {FORMAT_VERSION}")
    for a in arrays.values():
        a.setflags(write=False)
    return _decode(doc["value"], arrays)
