"""Atomic file writes: a temp file in the target's directory, flushed and fsynced, renamed onto the
target, then the directory fsynced. A reader sees the old file or the new one, never a part; a
process killed mid-write leaves only its temp file, whose name says it is one."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import IO, Callable

from pipeline.engine import faults


def write_atomically(path: Path | str, write: Callable[[IO[bytes]], None], *, prefix: str | None = None,
                     suffix: str = ".tmp") -> None:
    """Write ``path`` through ``write(file)`` on a temp file ``<prefix><random><suffix>`` beside it
    (default prefix ``.<name>.``); the file ends readable by everyone (mode 0644)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=prefix if prefix is not None else f".{path.name}.", suffix=suffix,
                               dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it owner-only
        replace(Path(tmp), path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes_atomically(path: Path | str, data: bytes) -> None:
    """``write_atomically`` with fixed content."""
    write_atomically(path, lambda f: f.write(data))


def replace(tmp: Path, path: Path) -> None:
    """Rename a finished temp file onto ``path`` and fsync the directory (the fault-injection point)."""
    faults.before_rename(path)
    os.replace(tmp, path)
    fsync_dir(Path(path).parent)


def fsync_file(path: Path) -> None:
    """Flush a file written by someone else (a library's writer) to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(directory: Path) -> None:
    """fsync a directory so that a rename in it survives a power cut (a no-op where unsupported)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
