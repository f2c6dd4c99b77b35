"""Run an experiment's chain up to a stage in a cache and reports folder of its own (under
``root``), silently, and leave the environment as it was: what the tests that need a real
optimised motion share."""
from __future__ import annotations

import io
import os
from pathlib import Path


def run_until(root: Path, experiment: str = "tapdance-small-quick", until: str = "optimise",
              chain: str | None = None):
    """``pipeline.engine.runner.run`` of ``experiment`` (on ``chain``, default its own) up to
    ``until`` with ``PIPELINE_CACHE_DIR`` and ``PIPELINE_REPORTS_DIR`` under ``root``; returns the
    ``RunResult``."""
    from rich.console import Console

    from pipeline.engine import runner
    from pipeline.experiment import load_experiment
    from stages import PIPELINES
    saved = {k: os.environ.get(k) for k in ("PIPELINE_CACHE_DIR", "PIPELINE_REPORTS_DIR")}
    try:
        os.environ["PIPELINE_CACHE_DIR"] = str(Path(root) / "cache")
        os.environ["PIPELINE_REPORTS_DIR"] = str(Path(root) / "reports")
        exp = load_experiment(experiment, PIPELINES[chain]) if chain else load_experiment(experiment)
        return runner.run(exp, until=until, console=Console(file=io.StringIO()))
    finally:
        for k, v in saved.items():
            os.environ.pop(k, None) if v is None else os.environ.__setitem__(k, v)
