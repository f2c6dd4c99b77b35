"""The cache's locks (``filelock``), files under ``<cache root>/locks/``:

- ``runs.db`` — a reader/writer lock. Every ``run`` and ``status`` holds it shared for as long as it
  reads or writes the cache; ``clean`` holds it exclusively, so it never deletes a temp file being
  written or an artefact stored but not yet indexed, and waits for running runs to finish.
- ``stage-<cache key>.lock`` — held while one process computes and stores the stage result with that
  key. A second run that needs the same key waits, then finds the result cached instead of
  computing it again.
- ``report-<experiment>-<path hash>.lock`` — held while a sink stage writes into a report
  directory (any key), and by ``clean`` while it removes that directory's temp leftovers.

Locks are advisory OS locks (``flock`` / SQLite's): a killed process releases them, so nothing can be
left locked.
"""
from __future__ import annotations

import hashlib
import re
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from filelock import FileLock, ReadWriteLock, Timeout

LOCKS_DIR = "locks"


class CacheLocks:
    """The locks of one cache root."""

    def __init__(self, cache_root: Path):
        self.dir = Path(cache_root) / LOCKS_DIR

    def _path(self, name: str) -> Path:
        self.dir.mkdir(parents=True, exist_ok=True)
        return self.dir / name

    def runs(self) -> ReadWriteLock:
        """Shared by runs, exclusive for ``clean``."""
        return ReadWriteLock(self._path("runs.db"), is_singleton=False)

    def stage(self, cache_key: str) -> FileLock:
        """The lock of one stage result (by its cache key)."""
        return FileLock(self._path(f"stage-{cache_key}.lock"))

    def report(self, report_dir: Path) -> FileLock:
        """The lock of one report directory."""
        resolved = str(Path(report_dir).resolve())
        tag = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(resolved).name)
        digest = hashlib.sha256(resolved.encode()).hexdigest()[:12]
        return FileLock(self._path(f"report-{tag}-{digest}.lock"))

    def stage_lock_files(self) -> list[Path]:
        """Every per-stage lock file (``clean`` removes them while it holds ``runs`` exclusively)."""
        return sorted(self.dir.glob("stage-*.lock")) if self.dir.is_dir() else []


@contextmanager
def holding(lock: FileLock, waiting: Callable[[], None] | None = None) -> Iterator[None]:
    """Hold ``lock``; if another process has it, call ``waiting()`` (to say so) and wait for it."""
    try:
        lock.acquire(blocking=False)
    except Timeout:
        if waiting is not None:
            waiting()
        lock.acquire()
    try:
        yield
    finally:
        lock.release()


@contextmanager
def shared(lock: ReadWriteLock, waiting: Callable[[], None] | None = None) -> Iterator[None]:
    """Hold ``lock`` shared (runs); ``waiting()`` is called first if a ``clean`` holds it."""
    try:
        lock.acquire_read(blocking=False)
    except Timeout:
        if waiting is not None:
            waiting()
        lock.acquire_read()
    try:
        yield
    finally:
        lock.release()


@contextmanager
def exclusive(lock: ReadWriteLock, waiting: Callable[[], None] | None = None) -> Iterator[None]:
    """Hold ``lock`` exclusively (``clean``); ``waiting()`` is called first if runs hold it."""
    try:
        lock.acquire_write(blocking=False)
    except Timeout:
        if waiting is not None:
            waiting()
        lock.acquire_write()
    try:
        yield
    finally:
        lock.release()
