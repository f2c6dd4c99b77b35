"""The source code a stage runs, as file hashes: part of every cache key.

A stage's code is every ``.py`` file of the library (the ``pipeline`` package, engine included)
and every ``.py`` file of the top-level package that defines its run function (``stages/`` for the
application's stages; the module file alone for a run function defined outside a package). Any
edit to one of those files changes the key of the stages that run it, so a change that forgets to
bump the stage's ``version`` cannot leave a stale artefact. The files are hashed once per process
per directory; the digest is ``code_digest``, and ``code_files`` keeps the per-file hashes so that
``status`` can name the files that changed.
"""
from __future__ import annotations

import hashlib
import inspect
import sys
from functools import lru_cache
from pathlib import Path
from typing import Callable, Mapping

LIBRARY = Path(__file__).resolve().parents[1]
"""The ``pipeline`` package directory."""


def code_files(function: Callable) -> dict[str, str]:
    """{path relative to its package's parent (``pipeline/engine/runner.py``): sha256} of the code
    ``function`` runs (module docstring)."""
    files = dict(_tree(LIBRARY))
    root = _defining_root(function)
    if root is not None:
        files.update(_tree(root) if root.is_dir() else _single(root))
    return files


def code_digest(files: Mapping[str, str]) -> str:
    """sha256 hex of the sorted (path, file hash) pairs."""
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(f"{name}\0{files[name]}\n".encode())
    return h.hexdigest()


def _defining_root(function: Callable) -> Path | None:
    """The directory of the top-level package defining ``function``, or its module file, or None."""
    function = inspect.unwrap(function)
    module = sys.modules.get(getattr(function, "__module__", None) or "")
    if module is None:
        return None
    top = sys.modules.get(module.__name__.partition(".")[0])
    paths = list(getattr(top, "__path__", []) or [])
    if paths:
        return Path(paths[0]).resolve()
    file = getattr(module, "__file__", None)
    return Path(file).resolve() if file else None


@lru_cache(maxsize=None)
def _tree(directory: Path) -> tuple[tuple[str, str], ...]:
    base = directory.parent
    out = []
    for p in sorted(directory.rglob("*.py")):
        if "__pycache__" in p.parts:
            continue
        out.append((p.relative_to(base).as_posix(), hashlib.sha256(p.read_bytes()).hexdigest()))
    return tuple(out)


@lru_cache(maxsize=None)
def _single(file: Path) -> tuple[tuple[str, str], ...]:
    return ((file.name, hashlib.sha256(file.read_bytes()).hexdigest()),)
