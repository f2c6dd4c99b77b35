"""Silence what native libraries print on the process's stdout (PyBullet's URDF warnings).

PyBullet writes parser warnings ("no axis element", "No inertial data") straight to file
descriptor 1 from C++, past Python's ``sys.stdout``; loading the DeepMimic humanoid prints dozens.
"""
from __future__ import annotations

import contextlib
import os
import sys


@contextlib.contextmanager
def native_stdout_silenced():
    """Redirect fd 1 to /dev/null for the duration (Python output is flushed first)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
