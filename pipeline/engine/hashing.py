"""Canonical fingerprints of parameters and arrays, and the package versions that enter cache keys.

A fingerprint is the sha256 of a canonical JSON text: dataclasses become objects of their fields,
object keys are sorted, floats are written by ``repr`` (so ``0.1`` stays ``0.1`` and ``-0.0`` differs
from ``0.0``), tuples and lists become arrays, and numpy arrays become their dtype, shape and the
sha256 of their C-contiguous bytes. Anything else is refused with a ``TypeError`` naming where it is.
"""
from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import math
from functools import lru_cache
from importlib import metadata
from pathlib import PurePath
from typing import Any, Mapping

import numpy as np

PACKAGES = ("numpy", "pin", "proxsuite", "pybullet", "scipy", "rerun-sdk")
"""Distributions whose versions enter every cache key (a new solver build may change results)."""


def array_digest(array: np.ndarray) -> str:
    """sha256 hex of an array's dtype, shape and C-contiguous bytes.

    Two arrays share a digest only if they have the same dtype (including byte order), the same
    shape and the same bytes; a float32 and a float64 copy of the same numbers differ.
    """
    a = c_contiguous(array)
    if a.dtype.hasobject:
        raise TypeError(f"array of dtype {a.dtype} holds Python objects and has no canonical bytes")
    h = hashlib.sha256()
    update_with_array(h, a)
    return h.hexdigest()


def update_with_array(h: "hashlib._Hash", array: np.ndarray) -> None:
    """Feed an array's dtype, shape and bytes into a running hash, each part length-delimited."""
    a = c_contiguous(array)
    header = json.dumps({"dtype": a.dtype.str if a.dtype.fields is None else str(a.dtype.descr),
                         "shape": list(a.shape)}, sort_keys=True).encode()
    h.update(len(header).to_bytes(8, "little"))
    h.update(header)
    data = a.tobytes()
    h.update(len(data).to_bytes(8, "little"))
    h.update(data)


def c_contiguous(array: np.ndarray) -> np.ndarray:
    """The array itself if C-contiguous, else a C-ordered copy (0-d arrays stay 0-d)."""
    a = np.asarray(array)
    return a if a.flags.c_contiguous else a.copy(order="C")


NOT_SCALAR = object()
"""Returned by ``canonical_scalar`` for anything that is not a scalar."""


def canonical_scalar(value: Any) -> Any:
    """The JSON form of None, bool, str, int or float (NumPy's included; a non-finite float as
    ``{"__float__": "nan"}``), or ``NOT_SCALAR``. Shared by hashing and the artefact codec."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else {"__float__": repr(x)}
    return NOT_SCALAR


def canonical(value: Any, where: str = "value") -> Any:
    """The JSON-ready canonical form of ``value``; ``where`` names it in errors (``solver.tol``)."""
    scalar = canonical_scalar(value)
    if scalar is not NOT_SCALAR:
        return scalar
    if isinstance(value, np.ndarray):
        try:
            digest = array_digest(value)
        except TypeError as exc:
            raise TypeError(f"cannot fingerprint {where}: {exc}") from None
        return {"__ndarray__": {"dtype": value.dtype.str, "shape": list(value.shape), "sha256": digest}}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: canonical(getattr(value, f.name), f"{where}.{f.name}")
                for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"cannot fingerprint {where}: key {k!r} is a {type(k).__name__}, not a str")
            out[k] = canonical(v, f"{where}.{k}")
        return out
    if isinstance(value, (tuple, list)):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, (set, frozenset)):
        items = [canonical(v, f"{where}{{}}") for v in value]
        return sorted(items, key=lambda c: json.dumps(c, sort_keys=True))
    if isinstance(value, enum.Enum):
        return canonical(value.value, where)
    if isinstance(value, PurePath):
        return value.as_posix()
    raise TypeError(f"cannot fingerprint {where}: a {type(value).__module__}.{type(value).__qualname__} "
                    f"has no canonical form (use numbers, strings, tuples, dicts, arrays or dataclasses)")


def canonical_json(value: Any, where: str = "value") -> str:
    """Canonical JSON text of ``value``: sorted keys, no whitespace, floats by ``repr``."""
    return json.dumps(canonical(value, where), sort_keys=True, separators=(",", ":"),
                      ensure_ascii=False, allow_nan=False)


def fingerprint(value: Any, where: str = "value") -> str:
    """sha256 hex of ``canonical_json(value)``."""
    return hashlib.sha256(canonical_json(value, where).encode()).hexdigest()


def package_versions() -> dict[str, str]:
    """Installed versions of ``PACKAGES`` (``"not installed"`` for a missing one)."""
    return dict(_installed_versions())


@lru_cache(maxsize=1)
def _installed_versions() -> tuple[tuple[str, str], ...]:
    versions = []
    for name in PACKAGES:
        try:
            versions.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            versions.append((name, "not installed"))
    return tuple(versions)


def file_sha256(path) -> str:
    """sha256 hex digest of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
