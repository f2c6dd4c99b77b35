"""Run an experiment's stages in order, recomputing only what is stale.

A stage's cache key is the sha256 of its name, version, canonical params, the content hashes of
its inputs (by input name), the package versions (``hashing.PACKAGES``) and, for sink stages, the
experiment (their files live in the experiment's report directory). A stage is fresh when its
key has an index entry whose artefact is intact and, for a sink, whose listed report files still
have their recorded sha256. Otherwise it is stale, for reasons named in this order:

    never run · params changed (a.b 30→40) · stage version changed (1→2) · input <name> changed ·
    input <name> stale · package versions changed (numpy 2.1→2.2) · artefact missing ·
    artefact corrupt · report file <f> missing · report file <f> modified · forced

"Which param changed" comes from ``index/last-<experiment>-<stage>.json``, the record of what the
stage last ran with in that experiment. A rerun stage whose output hash is unchanged leaves its
downstream stages cached (their keys only see the hash).
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn,
                           TimeElapsedColumn)
from rich.table import Table
from rich.text import Text

from pipeline.engine import hashing
from pipeline.engine.stage import FileManifest, Stage
from pipeline.engine.store import ArtefactStore, IndexEntry, repo_root, utc_now
from pipeline.errors import CacheCorruption, PipelineError, StageFailure, UnknownNameError
from pipeline.experiment import Experiment, load_experiment

REPORTS_ENV = "PIPELINE_REPORTS_DIR"


def reports_root() -> Path:
    """``$PIPELINE_REPORTS_DIR`` if set, else ``<repo>/reports``; each experiment gets a subdirectory."""
    env = os.environ.get(REPORTS_ENV)
    return Path(env).expanduser().resolve() if env else repo_root() / "reports"


def report_dir(experiment: str) -> Path:
    """``<reports root>/<experiment>/``."""
    return reports_root() / experiment


@dataclass(frozen=True)
class StageStatus:
    """Whether a stage is fresh, and if not, why.

    Attributes:
        stage: the stage's name.
        fresh: True when its cached artefact can be used as is.
        reasons: why it is stale, in the module docstring's order (empty when fresh).
        cache_key: its key, or None while an input is stale (the key depends on the input's hash).
        artefact: content hash of the cached output, when there is an intact one.
    """

    stage: str
    fresh: bool
    reasons: tuple = ()
    cache_key: str | None = None
    artefact: str | None = None


@dataclass(frozen=True)
class RunResult:
    """What ``run`` did.

    Attributes:
        experiment: the experiment's name.
        statuses: each considered stage's status as decided during the run.
        recomputed: names of the stages that ran.
        artefacts: stage name → content hash of its output.
        wall_time_s: the whole run's wall time [s].
    """

    experiment: str
    statuses: tuple
    recomputed: tuple
    artefacts: dict
    wall_time_s: float
    _outputs: dict = field(default_factory=dict, repr=False, compare=False)
    _types: dict = field(default_factory=dict, repr=False, compare=False)
    _store: ArtefactStore | None = field(default=None, repr=False, compare=False)

    def output(self, stage: str) -> Any:
        """A stage's output (from memory if it ran or was loaded, else from the store)."""
        if stage not in self.artefacts:
            raise UnknownNameError("stage output", stage, list(self.artefacts))
        if stage not in self._outputs:
            self._outputs[stage] = self._store.get(self.artefacts[stage], self._types[stage])
        return self._outputs[stage]


# --- public API ---------------------------------------------------------------------------------

def plan(experiment: Experiment | str, stages: Sequence[Stage] | None = None, *,
         until: str | None = None, force: Sequence[str] = (),
         store: ArtefactStore | None = None) -> tuple[StageStatus, ...]:
    """What ``run`` would do: each stage's status up to ``until``, with ``force`` applied.

    Nothing is written. Artefacts are read to verify their hashes.
    """
    stages, exp, store = _prepare(experiment, stages, store)
    selected = _select(stages, until, force)
    known: dict[str, str | None] = {}
    out = []
    for stage in selected:
        st = _assess(stage, exp, known, store, forced=stage.name in force)
        known[stage.name] = st.artefact if st.fresh else None
        out.append(st)
    return tuple(out)


def status(experiment: Experiment | str, stages: Sequence[Stage] | None = None, *,
           store: ArtefactStore | None = None) -> tuple[StageStatus, ...]:
    """Every stage's status (fresh, or stale with its reasons)."""
    return plan(experiment, stages, store=store)


def run(experiment: Experiment | str, until: str | None = None, force: Sequence[str] = (), *,
        stages: Sequence[Stage] | None = None, store: ArtefactStore | None = None,
        console: Console | None = None) -> RunResult:
    """Bring the stages up to ``until`` (default: all) up to date, rerunning ``force`` regardless.

    A stage that raises caches nothing: its failure is printed, written to
    ``<report dir>/failure.json``, and raised as ``StageFailure``; upstream artefacts stay cached.
    """
    t_start = time.perf_counter()
    stages, exp, store = _prepare(experiment, stages, store)
    force = tuple(force)
    selected = _select(stages, until, force)
    console = console or Console()
    rdir = report_dir(exp.name)
    rdir.mkdir(parents=True, exist_ok=True)
    (rdir / "failure.json").unlink(missing_ok=True)
    ctx_log = _RunLog(rdir / "run.log", console)
    ctx_log.write(f"=== run {exp.name} ({utc_now()})")
    width = max(len(s.name) for s in selected)

    known: dict[str, str] = {}
    outputs: dict[str, Any] = {}
    statuses, recomputed = [], []
    for stage in selected:
        st = _assess(stage, exp, known, store, forced=stage.name in force)
        if "artefact corrupt" in st.reasons:
            entry = store.read_entry(st.cache_key)
            artefact = entry.artefact if entry else "?"
            ctx_log.warn(f"artefact {artefact[:12]} for stage {stage.name} is corrupt: dropped, recomputing")
            store.drop_entry(st.cache_key)
            if entry:
                store.drop_object(entry.artefact)
        name = f"{stage.name:<{width}}"
        params = _params_of(exp, stage)
        if st.fresh:
            ctx_log.line(f"[green]✓[/] {name}  cached (key {st.cache_key[:6]}…)")
            known[stage.name] = st.artefact
            store.write_last(exp.name, stage.name, _record(stage, exp, params, known, st.cache_key, st.artefact))
            statuses.append(st)
            continue
        ctx_log.line(f"[cyan]▶[/] {name}  running: {escape('; '.join(st.reasons))}")
        inputs = {n: outputs[n] if n in outputs else store.get(known[n], _stage(stages, n).output)
                  for n in stage.inputs}
        t0 = time.perf_counter()
        ctx = _Context(exp.name, rdir, console, ctx_log, stage.name)
        try:
            value = stage.run(params, inputs, ctx)
            _check_output(stage, value, rdir)
            artefact = store.put(value)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # any failure: nothing is cached for this stage
            failure = _as_failure(stage, exc)
            _report_failure(stage, exp, failure, rdir, time.perf_counter() - t0, ctx_log, exc)
            raise failure from (None if exc is failure else exc)
        duration = time.perf_counter() - t0
        store.write_entry(IndexEntry(cache_key=st.cache_key, artefact=artefact, stage=stage.name,
                                     created=utc_now(), duration_s=round(duration, 6)))
        known[stage.name] = artefact
        outputs[stage.name] = value
        store.write_last(exp.name, stage.name, _record(stage, exp, params, known, st.cache_key, artefact))
        ctx_log.line(f"  {name}  done in {_seconds(duration)} (key {st.cache_key[:6]}…)")
        statuses.append(dataclasses.replace(st, artefact=artefact))
        recomputed.append(stage.name)

    wall = time.perf_counter() - t_start
    if not recomputed:
        ctx_log.line(f"nothing to recompute: all {len(selected)} stages cached")
    else:
        ctx_log.line(f"recomputed {len(recomputed)} of {len(selected)} stages in {_seconds(wall)}")
    return RunResult(experiment=exp.name, statuses=tuple(statuses), recomputed=tuple(recomputed),
                     artefacts=dict(known), wall_time_s=wall, _outputs=outputs,
                     _types={s.name: s.output for s in selected}, _store=store)


def cache_key(stage: Stage, params: Any, input_hashes: Mapping[str, str],
              packages: Mapping[str, str], experiment: str | None = None,
              files: Mapping[str, str] | None = None) -> str:
    """sha256 hex of the stage's name, version, params, input hashes, packages, the content hashes
    of the data files it declares (and the experiment for sinks)."""
    doc = {"stage": stage.name, "version": stage.version,
           "params": hashing.canonical(params, f"{stage.name} params"),
           "inputs": {n: input_hashes[n] for n in stage.inputs}, "packages": dict(packages)}
    if files:
        doc["files"] = dict(files)
    if stage.sink:
        doc["experiment"] = experiment
    return hashing.fingerprint(doc)


def file_hashes(stage: Stage, params: Any) -> dict[str, str]:
    """{name: sha256 of the file's bytes} for the data files ``stage.files(params)`` declares."""
    if stage.files is None:
        return {}
    out = {}
    for name, path in sorted(stage.files(params).items()):
        try:
            out[name] = hashing.file_sha256(path)
        except OSError as exc:
            raise PipelineError(f"stage {stage.name}: cannot read its data file {name} ({path}): {exc}") from None
    return out


def stage_names(stages: Sequence[Stage] | None = None) -> tuple[str, ...]:
    """The stages' names in order (default: the default pipeline's)."""
    return tuple(s.name for s in (registry() if stages is None else stages))


# --- assessment ---------------------------------------------------------------------------------

def _assess(stage: Stage, exp: Experiment, known: Mapping[str, str | None], store: ArtefactStore,
            forced: bool) -> StageStatus:
    params = _params_of(exp, stage)
    packages = hashing.package_versions()
    last = store.read_last(exp.name, stage.name)
    pending = [n for n in stage.inputs if known.get(n) is None]
    inputs = {n: known[n] for n in stage.inputs if n not in pending}
    files = file_hashes(stage, params)
    current = {"version": stage.version, "params": hashing.canonical(params, f"{stage.name} params"),
               "inputs": inputs, "packages": packages, "files": files}
    reasons = _diff_reasons(last, current, stage, pending)
    if pending:
        return StageStatus(stage.name, False, tuple(reasons + (["forced"] if forced else [])))
    key = cache_key(stage, params, inputs, packages, exp.name, files)
    entry = store.read_entry(key)
    artefact = None
    if entry is None:
        reasons = reasons or ["artefact missing"]
    else:
        reasons = []  # an entry under this exact key: earlier differences do not matter
        try:
            store.verify(entry.artefact)
            artefact = entry.artefact
        except FileNotFoundError:
            reasons.append("artefact missing")
        except CacheCorruption:
            reasons.append("artefact corrupt")
        if artefact is not None and stage.sink:
            try:
                manifest = store.get(artefact, stage.output)
            except CacheCorruption:
                reasons.append("artefact corrupt")
                artefact = None
            else:
                reasons.extend(_report_file_reasons(manifest, report_dir(exp.name)))
    if forced:
        reasons.append("forced")
    return StageStatus(stage.name, not reasons, tuple(reasons), key, artefact)


def _diff_reasons(last: dict | None, current: dict, stage: Stage, pending: list[str]) -> list[str]:
    stale_inputs = [f"input {n} stale" for n in pending]
    if last is None:
        return ["never run"] + stale_inputs
    reasons = []
    changes = _dict_changes(last.get("params"), current["params"])
    if changes:
        reasons.append(f"params changed ({_summarise(changes)})")
    if last.get("version") != current["version"]:
        reasons.append(f"stage version changed ({last.get('version')}→{current['version']})")
    last_inputs = last.get("inputs") or {}
    for n in stage.inputs:
        if n in pending:
            reasons.append(f"input {n} stale")
        elif last_inputs.get(n) != current["inputs"][n]:
            reasons.append(f"input {n} changed")
    last_files = last.get("files") or {}
    for n in sorted(set(last_files) | set(current["files"])):
        if last_files.get(n) != current["files"].get(n):
            reasons.append(f"file {n} changed")
    pkg = _dict_changes(last.get("packages"), current["packages"])
    if pkg:
        reasons.append(f"package versions changed ({_summarise(pkg)})")
    return reasons


def _dict_changes(old: Any, new: Any, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """(dotted key, old, new) for every leaf that differs; ``...`` marks an absent side."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in list(old) + [k for k in new if k not in old]:
            key = f"{prefix}.{k}" if prefix else str(k)
            if k not in new:
                out.append((key, old[k], ...))
            elif k not in old:
                out.append((key, ..., new[k]))
            else:
                out.extend(_dict_changes(old[k], new[k], key))
        return out
    return [] if old == new else [(prefix or "(all)", old, new)]


def _summarise(changes: list[tuple[str, Any, Any]], limit: int = 3) -> str:
    def show(v: Any) -> str:
        return "(absent)" if v is ... else json.dumps(v, ensure_ascii=False)

    parts = [f"{k} {show(a)}→{show(b)}" for k, a, b in changes[:limit]]
    if len(changes) > limit:
        parts.append(f"+{len(changes) - limit} more")
    return ", ".join(parts)


def _report_file_reasons(manifest: FileManifest, rdir: Path) -> list[str]:
    reasons = []
    for name, digest in sorted(manifest.files.items()):
        path = rdir / name
        if not path.is_file():
            reasons.append(f"report file {name} missing")
        elif hashing.file_sha256(path) != digest:
            reasons.append(f"report file {name} modified")
    return reasons


# --- helpers ------------------------------------------------------------------------------------

def registry(pipeline: str | None = None) -> tuple[Stage, ...]:
    """The stages of pipeline ``pipeline`` (``stages.PIPELINES``; default ``stages.DEFAULT``)."""
    try:
        import stages as package

        table, default = package.PIPELINES, package.DEFAULT
    except (ImportError, AttributeError) as exc:
        raise PipelineError(f"the stage registry stages.PIPELINES cannot be loaded: {exc}") from None
    name = default if pipeline is None else pipeline
    if name not in table:
        raise UnknownNameError("pipeline", name, list(table))
    return tuple(table[name])


def pipeline_names() -> tuple[str, ...]:
    """The names of the stage chains experiments can choose (``pipeline = "…"``)."""
    import stages as package

    return tuple(package.PIPELINES)


def _prepare(experiment: Experiment | str, stages: Sequence[Stage] | None,
             store: ArtefactStore | None) -> tuple[tuple[Stage, ...], Experiment, ArtefactStore]:
    if stages is not None:
        stages = tuple(stages)
        exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment, stages)
    else:
        exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
        stages = registry(exp.pipeline)
    _check_graph(stages)
    return stages, exp, store or ArtefactStore()


def _check_graph(stages: tuple[Stage, ...]) -> None:
    seen: set[str] = set()
    for s in stages:
        if s.name in seen:
            raise PipelineError(f"two stages are named {s.name!r}")
        for n in s.inputs:
            if n not in seen:
                raise PipelineError(f"stage {s.name!r} takes input {n!r}, which is not an earlier stage; "
                                    f"earlier stages: {', '.join(seen) or '(none)'}")
        seen.add(s.name)


def _select(stages: tuple[Stage, ...], until: str | None, force: Sequence[str]) -> tuple[Stage, ...]:
    names = [s.name for s in stages]
    for n in ([until] if until is not None else []) + list(force):
        if n not in names:
            raise UnknownNameError("stage", n, names)
    return stages if until is None else stages[: names.index(until) + 1]


def _stage(stages: Sequence[Stage], name: str) -> Stage:
    return next(s for s in stages if s.name == name)


def _params_of(exp: Experiment, stage: Stage) -> Any:
    p = exp.params.get(stage.name)
    return p if p is not None else stage.params()


def _record(stage: Stage, exp: Experiment, params: Any, known: Mapping[str, str], key: str,
            artefact: str) -> dict:
    return {"stage": stage.name, "experiment": exp.name, "version": stage.version,
            "params": hashing.canonical(params, f"{stage.name} params"),
            "inputs": {n: known[n] for n in stage.inputs}, "packages": hashing.package_versions(),
            "files": file_hashes(stage, params),
            "cache_key": key, "artefact": artefact, "time": utc_now()}


def _check_output(stage: Stage, value: Any, rdir: Path) -> None:
    if not isinstance(value, stage.output):
        raise StageFailure(f"stage {stage.name} returned a {type(value).__qualname__}, "
                           f"but declares {stage.output.__qualname__}")
    if stage.sink:
        if not isinstance(value, FileManifest):
            raise StageFailure(f"sink stage {stage.name} must return a FileManifest")
        bad = _report_file_reasons(value, rdir)
        if bad:
            raise StageFailure(f"sink stage {stage.name} returned a manifest that does not match "
                               f"its files", {"problems": bad})


def _as_failure(stage: Stage, exc: BaseException) -> StageFailure:
    if isinstance(exc, StageFailure):
        return exc
    tb = traceback.extract_tb(exc.__traceback__)
    where = f"{Path(tb[-1].filename).name}:{tb[-1].lineno} in {tb[-1].name}" if tb else "?"
    message = str(exc) if isinstance(exc, PipelineError) else f"{type(exc).__name__}: {exc}"
    return StageFailure(message, {"exception": type(exc).__name__, "raised at": where})


def _report_failure(stage: Stage, exp: Experiment, failure: StageFailure, rdir: Path,
                    duration: float, log: "_RunLog", exc: BaseException) -> None:
    log.line(f"[red]✗[/] {stage.name}  failed after {_seconds(duration)}: {escape(str(failure))}")
    if failure.details:
        table = Table(title=f"{stage.name}: failure details", show_header=True, header_style="bold")
        table.add_column("what")
        table.add_column("value")
        for k, v in failure.details.items():
            table.add_row(escape(str(k)), escape(_pretty(v)))
        log.console.print(table)
    log.write("".join(traceback.format_exception(exc)).rstrip())
    doc = {"experiment": exp.name, "stage": stage.name, "message": str(failure),
           "details": failure.details, "time": utc_now(), "duration_s": round(duration, 6)}
    (rdir / "failure.json").write_text(json.dumps(doc, indent=2, default=_jsonable, ensure_ascii=False))


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return dataclasses.asdict(v)
    if isinstance(v, (set, frozenset, tuple)):
        return list(v)
    return repr(v)


def _pretty(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (str, int)):
        return str(v)
    return json.dumps(v, default=_jsonable, ensure_ascii=False)


def _seconds(s: float) -> str:
    return f"{s * 1000:.0f} ms" if s < 1 else f"{s:.2f} s"


# --- the context given to stages ----------------------------------------------------------------

class _RunLog:
    """Console lines, mirrored as plain text into ``run.log``."""

    def __init__(self, path: Path, console: Console):
        self.path, self.console = path, console

    def write(self, text: str) -> None:
        with self.path.open("a", encoding="utf-8") as f:
            f.write(text + "\n")

    def line(self, markup: str) -> None:
        self.console.print(markup, highlight=False)
        self.write(Text.from_markup(markup).plain)

    def warn(self, text: str) -> None:
        self.console.print(f"[yellow]warning:[/] {escape(text)}", highlight=False)
        self.write(f"warning: {text}")


class _Bar:
    def __init__(self, progress: Progress, task: Any):
        self._progress, self._task = progress, task

    def advance(self, steps: int = 1, **fields: Any) -> None:
        info = "  ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in fields.items())
        self._progress.update(self._task, advance=steps, info=info)


@dataclass
class _Context:
    """The ``StageContext`` the runner gives a stage."""

    experiment: str
    report_dir: Path
    _console: Console
    _log: _RunLog
    _stage: str

    @contextmanager
    def progress(self, description: str, total: int | None) -> Iterator[_Bar]:
        with Progress(SpinnerColumn(), TextColumn("  {task.description}"), BarColumn(),
                      MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.fields[info]}"),
                      console=self._console) as bar:
            yield _Bar(bar, bar.add_task(description, total=total, info=""))

    def log(self, message: str) -> None:
        self._console.print(f"    {escape(message)}", highlight=False)
        self._log.write(f"[{self._stage}] {message}")
