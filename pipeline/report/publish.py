"""What every report stage does once its numbers are in: log the verdict, write the validation
files, the Rerun recording and the Markdown report into the report directory, drop figures an
earlier run left behind, and return the manifest of every file (name → sha256) for the engine."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, Sequence

from pipeline.engine.atomic import fsync_file, replace
from pipeline.engine.hashing import file_sha256
from pipeline.engine.stage import FileManifest
from pipeline.report.criteria import Criterion, all_gating_passed
from pipeline.report.markdown import FIGURES_DIR
from pipeline.report.validation_files import write_validation_json, write_validation_xml

REPORT_FILES = ("report.md", "validation.json", "validation.xml", "run.rrd")


def log_verdict(stage: str, criteria: Sequence[Criterion], log: Callable[[str], None]) -> None:
    """One line with the gating count and verdict, then one per criterion not met."""
    gating = [c for c in criteria if c.gating]
    log(f"{stage}: {sum(c.passed for c in gating)}/{len(gating)} gating criteria met"
        f" ({'PASS' if all_gating_passed(criteria) else 'FAIL'})")
    for c in criteria:
        if not c.passed:
            kind = "failed" if c.gating else "informational, not met"
            log(f"{stage}: {kind} {c.id} = {c.value!r} (required {c.comparison} {c.threshold!r})")


def publish(out: Path, experiment: str, created: str, criteria: Sequence[Criterion],
            figure_list: Sequence[tuple[str, str]], key_figures: dict,
            write_recording: Callable[[Path], object], write_markdown: Callable[[Path], object]) -> FileManifest:
    """Write validation.json/.xml, run.rrd (through a temp file of its own) and report.md into
    ``out``; remove PNGs in ``out/figures`` that are not in ``figure_list``; return the manifest.
    Every file is written atomically through a temp name starting with ``.``."""
    out = Path(out)
    produced = {name for name, _ in figure_list}
    for stale in (out / FIGURES_DIR).glob("*.png"):
        if stale.name not in produced:
            stale.unlink()
    write_validation_json(out / "validation.json", experiment, criteria, key_figures, created)
    write_validation_xml(out / "validation.xml", experiment, criteria)
    write_recording_atomically(out / "run.rrd", write_recording)
    write_markdown(out / "report.md")
    names = list(REPORT_FILES) + [f"{FIGURES_DIR}/{name}" for name, _ in figure_list]
    return FileManifest(files={name: file_sha256(out / name) for name in names})


def write_recording_atomically(path: Path, write_recording: Callable[[Path], object]) -> None:
    """Let ``write_recording`` write a unique temp file ``.<name>.<random>.tmp`` beside ``path``,
    fsync it and rename it onto ``path`` (two writers never share a temp name)."""
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    tmp = Path(name)
    os.close(fd)
    try:
        write_recording(tmp)
        tmp.chmod(0o644)
        fsync_file(tmp)
        replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
