"""Bit-identical reruns, every stage: runs an experiment's chain (default `tapdance-small-quick`)
up to the stage before its report, twice, each from an empty cache, and compares each stage's
`.npz` bytes. `tests/test_determinism.py` does the same for the stages up to `optimise` on every
test run; this script adds the long ones (`fit_core_field`, `validate_field`, `hybrid_basin`, `track`).

    .venv/bin/python benchmarks/determinism.py [--experiment tapdance-small-quick]
"""
from __future__ import annotations

import argparse
import io
import os
import tempfile
import time
from pathlib import Path

from rich.console import Console

from pipeline.engine import runner
from pipeline.engine.store import ArtefactStore
from pipeline.experiment import load_experiment


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="tapdance-small-quick")
    args = ap.parse_args()
    exp = load_experiment(args.experiment)
    until = [s.name for s in exp.stages if not s.sink][-1]
    runs = []
    with tempfile.TemporaryDirectory(prefix="determinism-") as tmp:
        for i in range(2):
            root = Path(tmp) / f"run{i}"
            os.environ["PIPELINE_CACHE_DIR"] = str(root / "cache")
            os.environ["PIPELINE_REPORTS_DIR"] = str(root / "reports")
            t0 = time.perf_counter()
            result = runner.run(exp, until=until, console=Console(file=io.StringIO()))
            runs.append((ArtefactStore(root / "cache"), result, time.perf_counter() - t0))
        print(f"{args.experiment}, stages up to {until}, two runs from empty caches "
              f"({runs[0][2]:.0f} s and {runs[1][2]:.0f} s):")
        print("| stage | bytes | identical |\n|---|---|---|")
        for stage in runs[0][1].artefacts:
            a, b = (store.object_path(r.artefacts[stage]).read_bytes() for store, r, _ in runs)
            print(f"| {stage} | {len(a)} | {'yes' if a == b else 'NO'} |")


if __name__ == "__main__":
    main()
