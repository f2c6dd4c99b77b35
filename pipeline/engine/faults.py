"""Fault injection for the reliability tests: end the process at a chosen atomic rename.

``PIPELINE_FAULT=kill-before-rename:N`` makes the N-th atomic rename of this process (counting from
1, in the order they happen: artefacts, index entries, run records, report files, the recording)
end the process with ``os._exit(KILL_EXIT)`` just before the rename, as a ``kill -9`` at that
instant would: the temp file is written and fsynced, nothing is flushed or cleaned up after it.
``PIPELINE_FAULT=trace-renames`` prints one line per rename to stderr
(``fault-trace: rename <n> <file name>``), which is how the tests count the renames of a run.
Unset (the normal case) it costs one environment lookup per rename.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

FAULT_ENV = "PIPELINE_FAULT"
KILL_EXIT = 137
"""The exit status of a process killed by injection (128 + SIGKILL, as a shell reports ``kill -9``)."""

_renames = 0


def before_rename(target: Path) -> None:
    """Called by every atomic write just before its ``os.replace`` onto ``target``."""
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    global _renames
    _renames += 1
    kind, _, arg = spec.partition(":")
    if kind == "trace-renames":
        sys.stderr.write(f"fault-trace: rename {_renames} {Path(target).name}\n")
        sys.stderr.flush()
    elif kind == "kill-before-rename" and arg.isdigit() and _renames == int(arg):
        sys.stderr.write(f"fault injection: killed before rename {_renames} onto {Path(target).name}\n")
        sys.stderr.flush()
        os._exit(KILL_EXIT)
