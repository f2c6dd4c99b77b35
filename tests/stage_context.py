"""A minimal, silent ``StageContext`` for calling a stage's run function in a test: a report
directory, the experiment's name, the log kept as lines, a progress bar that does nothing, and the
stages' wall times the report stage reads."""
from __future__ import annotations

import contextlib
from pathlib import Path


class Context:
    """A minimal StageContext (module docstring)."""

    def __init__(self, report_dir: Path, experiment: str = "synthetic", stage_seconds: dict | None = None):
        self.experiment, self.report_dir, self.lines = experiment, report_dir, []
        self.stage_seconds = dict(stage_seconds or {})

    @contextlib.contextmanager
    def progress(self, description, total):
        class Bar:
            def advance(self, steps=1, **fields):
                pass
        yield Bar()

    def log(self, message):
        self.lines.append(message)
