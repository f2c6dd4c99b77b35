"""One artefact ↔ one ``.npz`` file, and the artefact's content hash.

An output dataclass is split in two: every ``np.ndarray`` becomes an npz member under its dotted
path (``optimised.history.cost``, ``hybrid_check.0.x``), and everything else becomes one canonical
JSON document, the ``__meta__`` member, where each array is replaced by ``{"__array__": key}``.
The JSON tags what JSON alone would lose — ``{"__tuple__": [...]}``, ``{"__dict__": {...}}``,
``{"__dataclass__": "module:Qualname", "fields": {...}}``, ``{"__float__": "nan"}`` — so decoding
rebuilds the value exactly (tuples stay tuples; numpy scalars come back as Python scalars).

The content hash is the sha256 of the canonical encoding: the meta JSON, then each array in
sorted key order as its key, dtype, shape and C-contiguous bytes. It does not depend on dict
insertion order or on the zip container, and it changes with any dtype, shape or value.

The file itself is byte-identical for equal content: members in sorted name order, each stored
(no compression) with the fixed date ``ZIP_DATE`` and fixed attributes, so two runs that compute
the same artefact write the same bytes. Reading never trusts the file: any failure of the zip
reader, the ``.npy`` header parser or the JSON parser — whatever exception it raises — becomes a
``DecodeError`` that says what was wrong, and an ``.npy`` header is checked against the member's
size before anything is allocated.
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import sys
import typing
import zipfile
from dataclasses import dataclass
from typing import IO, Any
from urllib.parse import quote

import numpy as np

from pipeline.engine import hashing

from pipeline.engine.hashing import c_contiguous, update_with_array

FORMAT = 1
"""Version of the encoding below; part of the meta document."""

META = "__meta__"
"""Name of the JSON member in the npz file."""


class DecodeError(ValueError):
    """An encoding that cannot be turned back into the declared output type."""


@dataclass(frozen=True)
class Encoded:
    """An artefact in canonical form: arrays by dotted key, and the meta JSON text (UTF-8)."""

    arrays: dict
    meta: str

    def content_hash(self) -> str:
        """sha256 hex over the meta JSON and the arrays in sorted key order."""
        h = hashlib.sha256()
        meta = self.meta.encode()
        h.update(b"meta" + len(meta).to_bytes(8, "little") + meta)
        for key in sorted(self.arrays):
            k = key.encode()
            h.update(b"array" + len(k).to_bytes(8, "little") + k)
            update_with_array(h, self.arrays[key])
        return h.hexdigest()


def encode(value: Any) -> Encoded:
    """Split ``value`` into arrays and canonical meta JSON; ``TypeError`` names an unencodable field."""
    arrays: dict[str, np.ndarray] = {}
    root = _encode(value, "", arrays)
    meta = json.dumps({"format": FORMAT, "root": root}, sort_keys=True, separators=(",", ":"),
                      ensure_ascii=False, allow_nan=False)
    return Encoded(arrays=arrays, meta=meta)


def content_hash(value: Any) -> str:
    """The content hash of an artefact value (see the module docstring)."""
    return encode(value).content_hash()


def decode(encoded: Encoded, output_type: type) -> Any:
    """Rebuild the value from its encoding; ``output_type`` is the stage's declared output type.

    Dataclass tags are resolved against the dataclasses reachable from ``output_type``'s field
    annotations first (which also finds classes defined inside functions), then by import.
    """
    try:
        doc = json.loads(encoded.meta)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise DecodeError(f"meta JSON is unreadable: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or "root" not in doc:
        raise DecodeError(f"meta JSON is not format {FORMAT}")
    root = doc["root"]
    if dataclasses.is_dataclass(output_type):
        tag = root.get("__dataclass__") if isinstance(root, dict) else None
        if tag != _type_name(output_type):
            raise DecodeError(f"artefact holds {tag or type(root).__name__}, "
                              f"but the stage declares {_type_name(output_type)}")
    try:
        value = _decode(root, encoded.arrays, _reachable_dataclasses(output_type), "")
    except DecodeError:
        raise
    except Exception as exc:  # noqa: BLE001 - a constructor or a malformed node, whatever it raises
        raise DecodeError(f"cannot rebuild the artefact: {type(exc).__name__}: {exc}") from None
    if isinstance(output_type, type) and not isinstance(value, output_type):
        raise DecodeError(f"artefact decodes as a {type(value).__qualname__}, "
                          f"but the stage declares {_type_name(output_type)}")
    return value


ZIP_DATE = (1980, 1, 1, 0, 0, 0)
"""The date every zip member carries (the earliest a zip can hold), so equal content → equal bytes."""


def _member(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
    info.compress_type = zipfile.ZIP_STORED
    info.create_system = 3  # Unix, whatever the platform
    info.external_attr = 0o644 << 16
    return info


def write(encoded: Encoded, file: IO[bytes]) -> None:
    """Write the encoding as an npz: an uncompressed zip of ``<key>.npy`` members and ``__meta__``,
    in sorted member order with fixed dates (byte-identical for equal content)."""
    members = {key + ".npy": key for key in encoded.arrays}
    members[META] = None
    with zipfile.ZipFile(file, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name in sorted(members):
            key = members[name]
            if key is None:
                zf.writestr(_member(name), encoded.meta.encode())
                continue
            with zf.open(_member(name), "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(encoded.arrays[key]), allow_pickle=False)


def read(file: IO[bytes] | str) -> Encoded:
    """Read an npz written by ``write``. Any malformed content raises ``DecodeError`` with the reason
    (a missing file raises ``FileNotFoundError``)."""
    arrays: dict[str, np.ndarray] = {}
    meta = None
    try:
        with zipfile.ZipFile(file, "r") as zf:
            for info in zf.infolist():
                name = info.filename
                with zf.open(info) as member:
                    if name == META:
                        meta = member.read().decode()
                    elif name.endswith(".npy"):
                        arrays[name[:-4]] = _read_npy(member, info)
                    else:
                        raise DecodeError(f"unexpected member {name!r}")
    except DecodeError:
        raise
    except FileNotFoundError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip, npy and text readers raise many kinds on bad bytes
        raise DecodeError(f"{type(exc).__name__}: {exc}") from None
    if meta is None:
        raise DecodeError(f"no {META} member")
    return Encoded(arrays=arrays, meta=meta)


def _read_npy(member: IO[bytes], info: zipfile.ZipInfo) -> np.ndarray:
    """One ``.npy`` member; its header must describe exactly the bytes the member holds."""
    version = np.lib.format.read_magic(member)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(member)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(member)
    else:
        raise DecodeError(f"member {info.filename!r}: .npy version {version} is not written here")
    if dtype.hasobject:
        raise DecodeError(f"member {info.filename!r}: dtype {dtype} holds Python objects")
    header = member.tell()
    count = 1
    for n in shape:
        count *= int(n)
    if count * dtype.itemsize != info.file_size - header:
        raise DecodeError(f"member {info.filename!r}: header says {shape} of {dtype} "
                          f"({count * dtype.itemsize} bytes), the member holds {info.file_size - header}")
    data = member.read(count * dtype.itemsize)
    if len(data) != count * dtype.itemsize:
        raise DecodeError(f"member {info.filename!r} is truncated")
    array = np.frombuffer(data, dtype=dtype)
    return (array.reshape(shape[::-1]).T if fortran else array.reshape(shape)).copy()


# --- encoding -----------------------------------------------------------------------------------

def _join(path: str, part: str) -> str:
    return f"{path}.{part}" if path else part


def _encode(value: Any, path: str, arrays: dict) -> Any:
    where = path or "the artefact"
    scalar = hashing.canonical_scalar(value)
    if scalar is not hashing.NOT_SCALAR:
        return scalar
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise TypeError(f"cannot encode {where}: array of dtype {value.dtype} holds Python objects")
        key = path or "_"
        arrays[key] = c_contiguous(value)
        return {"__array__": key}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"__dataclass__": _type_name(type(value)),
                "fields": {f.name: _encode(getattr(value, f.name), _join(path, f.name), arrays)
                           for f in dataclasses.fields(value)}}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v, _join(path, str(i)), arrays) for i, v in enumerate(value)]}
    if isinstance(value, list):
        return [_encode(v, _join(path, str(i)), arrays) for i, v in enumerate(value)]
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"cannot encode {where}: dict key {k!r} is a {type(k).__name__}, not a str")
            out[k] = _encode(v, _join(path, _escape(k)), arrays)
        return {"__dict__": out}
    raise TypeError(f"cannot encode {where}: a {type(value).__module__}.{type(value).__qualname__} "
                    f"is not an array, number, str, bool, None, tuple, list, dict or dataclass")


def _escape(key: str) -> str:
    """A dict key as one dotted-path part: ``%``, ``.``, ``/`` and the like percent-encoded."""
    return quote(key, safe="").replace(".", "%2E")


def _type_name(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


# --- decoding -----------------------------------------------------------------------------------

def _decode(node: Any, arrays: dict, known: dict, path: str) -> Any:
    if node is None or isinstance(node, (bool, int, float, str)):
        return node
    if isinstance(node, list):
        return [_decode(v, arrays, known, _join(path, str(i))) for i, v in enumerate(node)]
    if not isinstance(node, dict) or len(node) not in (1, 2):
        raise DecodeError(f"malformed node at {path or 'root'}")
    if "__array__" in node:
        key = node["__array__"]
        if key not in arrays:
            raise DecodeError(f"array member {key!r} is missing")
        return arrays[key]
    if "__float__" in node:
        return float(node["__float__"])
    if "__tuple__" in node:
        return tuple(_decode(v, arrays, known, _join(path, str(i))) for i, v in enumerate(node["__tuple__"]))
    if "__dict__" in node:
        return {k: _decode(v, arrays, known, _join(path, k)) for k, v in node["__dict__"].items()}
    if "__dataclass__" in node:
        cls = _resolve(node["__dataclass__"], known)
        values = {name: _decode(v, arrays, known, _join(path, name)) for name, v in node["fields"].items()}
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if set(values) != set(fields):
            raise DecodeError(f"{node['__dataclass__']} at {path or 'root'} has fields {sorted(fields)}, "
                              f"the artefact has {sorted(values)}")
        obj = cls(**{k: v for k, v in values.items() if fields[k].init})
        for k, v in values.items():
            if not fields[k].init:
                object.__setattr__(obj, k, v)
        return obj
    raise DecodeError(f"unknown tag {sorted(node)} at {path or 'root'}")


def _resolve(name: str, known: dict) -> type:
    if name in known:
        return known[name]
    module_name, _, qualname = name.partition(":")
    try:
        obj: Any = sys.modules.get(module_name) or importlib.import_module(module_name)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        raise DecodeError(f"dataclass {name} cannot be found") from None
    if not dataclasses.is_dataclass(obj):
        raise DecodeError(f"{name} is not a dataclass")
    return obj


def _reachable_dataclasses(root: Any) -> dict[str, type]:
    """Every dataclass named in ``root``'s field annotations, transitively, by ``module:qualname``."""
    found: dict[str, type] = {}
    stack = [root]
    while stack:
        t = stack.pop()
        if isinstance(t, type) and dataclasses.is_dataclass(t):
            name = _type_name(t)
            if name in found:
                continue
            found[name] = t
            try:
                hints = typing.get_type_hints(t)
            except Exception:  # unresolvable annotations: fall back to import by name
                hints = {}
            stack.extend(hints.values())
        else:
            stack.extend(a for a in typing.get_args(t) if a is not Ellipsis)
    return found
