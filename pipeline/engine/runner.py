"""Run an experiment's stages in order, recomputing only what is stale.

The engine knows no stages and no experiment files: its caller (the ``pipeline`` command, a test)
hands it an experiment — anything with a ``name`` and ``params`` (stage name → params instance),
such as ``pipeline.experiment.Experiment`` — and the stage list (``stages=``, or the experiment's
own ``stages``).

A stage's cache key is the sha256 of its name, version, canonical params, the content hashes of
its inputs (by input name), the hashes of the data files it declares, the source code it runs
(``source``: every ``.py`` file of the library and of the package defining its run function), the
package versions (``hashing.PACKAGES``) and, for sink stages, the experiment (their files live in
the experiment's report directory). A stage is fresh when its key has an intact index entry whose
artefact is intact, of the declared output type and, for a sink, whose listed report files still
have their recorded sha256. Otherwise it is stale, for reasons named in this order:

    never run · params changed (a.b 30→40) · stage version changed (1→2) · code changed (files) ·
    input <name> changed · input <name> stale · file <name> changed · package versions changed
    (numpy 2.1→2.2) · artefact missing · index entry corrupt: <why> · artefact corrupt: <why> ·
    index entry points at another artefact: <why> · report file <f> missing · report file <f>
    modified · forced

"Which param changed" comes from ``index/last-<experiment>-<stage>.json``, the record of what the
stage last ran with in that experiment. A rerun stage whose output hash is unchanged leaves its
downstream stages cached (their keys only see the hash). ``run`` drops whatever is damaged (the
entry; the object too when its bytes are bad), says why, and recomputes.

Concurrency (``locks``): a run holds the cache's runs lock shared; it computes a stage while
holding that stage key's lock (a sink: its report directory's lock), and looks the key up again
once it has the lock, so a second run of the same experiment waits and then finds the result
cached. ``clean`` holds the runs lock exclusively.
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
from typing import Any, Iterator, Mapping, Protocol, Sequence

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn,
                           TimeElapsedColumn)
from rich.table import Table
from rich.text import Text

from pipeline.engine import hashing, source
from pipeline.engine.atomic import write_bytes_atomically
from pipeline.engine.locks import holding, shared
from pipeline.engine.stage import FileManifest, Stage
from pipeline.engine.store import ArtefactStore, IndexEntry, WrongArtefactType, repo_root, utc_now
from pipeline.errors import CacheCorruption, PipelineError, StageFailure, UnknownNameError

REPORTS_ENV = "PIPELINE_REPORTS_DIR"


class ExperimentLike(Protocol):
    """What the engine needs of an experiment: its name and each stage's params."""

    name: str
    params: Mapping[str, Any]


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


@dataclass(frozen=True)
class _Assessment:
    """A status, what is damaged (to drop before recomputing), and the cached output if fresh."""

    status: StageStatus
    drop_entry: bool = False
    drop_object: str | None = None
    value: Any = None
    duration_s: float | None = None


# --- public API ---------------------------------------------------------------------------------

def plan(experiment: ExperimentLike, stages: Sequence[Stage] | None = None, *,
         until: str | None = None, force: Sequence[str] = (),
         store: ArtefactStore | None = None) -> tuple[StageStatus, ...]:
    """What ``run`` would do: each stage's status up to ``until``, with ``force`` applied.

    Nothing is written. Artefacts are read to verify their hashes and types.
    """
    stages, exp, store = _prepare(experiment, stages, store)
    selected = _select(stages, until, force)
    known: dict[str, str | None] = {}
    out = []
    with shared(store.locks.runs()):
        for stage in selected:
            st = _assess(stage, exp, known, store, forced=stage.name in force).status
            known[stage.name] = st.artefact if st.fresh else None
            out.append(st)
    return tuple(out)


def status(experiment: ExperimentLike, stages: Sequence[Stage] | None = None, *,
           store: ArtefactStore | None = None) -> tuple[StageStatus, ...]:
    """Every stage's status (fresh, or stale with its reasons)."""
    return plan(experiment, stages, store=store)


def run(experiment: ExperimentLike, until: str | None = None, force: Sequence[str] = (), *,
        stages: Sequence[Stage] | None = None, store: ArtefactStore | None = None,
        console: Console | None = None) -> RunResult:
    """Bring the stages up to ``until`` (default: all) up to date, rerunning ``force`` regardless.

    A stage that raises caches nothing: its failure is printed, written to
    ``<report dir>/failure.json``, and raised as ``StageFailure``; upstream artefacts stay cached.
    A ``force`` stage after ``until`` is refused (it would not run).
    """
    t_start = time.perf_counter()
    stages, exp, store = _prepare(experiment, stages, store)
    force = tuple(force)
    selected = _select(stages, until, force)
    console = console or Console()
    rdir = report_dir(exp.name)
    rdir.mkdir(parents=True, exist_ok=True)
    (rdir / "failure.json").unlink(missing_ok=True)
    log = _RunLog(rdir / "run.log", console)
    log.write(f"=== run {exp.name} ({utc_now()})")
    width = max(len(s.name) for s in selected)

    known: dict[str, str] = {}
    outputs: dict[str, Any] = {}
    seconds: dict[str, float] = {}
    statuses, recomputed = [], []
    with shared(store.locks.runs(), lambda: log.line("waiting for a running `pipeline clean` to finish")):
        for stage in selected:
            name = f"{stage.name:<{width}}"
            forced = stage.name in force
            a = _assess(stage, exp, known, store, forced)
            if not a.status.fresh:
                lock = store.locks.report(rdir) if stage.sink else store.locks.stage(a.status.cache_key)
                with holding(lock, lambda: log.line(f"[cyan]…[/] {name}  waiting: another run is computing it")):
                    a = _assess(stage, exp, known, store, forced)  # it may have been stored meanwhile
                    if not a.status.fresh:
                        st, value, seconds[stage.name] = _compute(stage, exp, a, known, outputs, store, stages,
                                                                  rdir, log, name, seconds)
                        recomputed.append(stage.name)
            if a.status.fresh:
                st, value = a.status, a.value
                seconds[stage.name] = a.duration_s
                log.line(f"[green]✓[/] {name}  cached (key {st.cache_key[:6]}…)")
            known[stage.name] = st.artefact
            outputs[stage.name] = value
            params = _params_of(exp, stage)
            store.write_last(exp.name, stage.name, _record(stage, exp, params, known, st.cache_key, st.artefact))
            statuses.append(st)

    wall = time.perf_counter() - t_start
    if not recomputed:
        log.line(f"nothing to recompute: all {len(selected)} stages cached")
    else:
        log.line(f"recomputed {len(recomputed)} of {len(selected)} stages in {_seconds(wall)}")
    return RunResult(experiment=exp.name, statuses=tuple(statuses), recomputed=tuple(recomputed),
                     artefacts=dict(known), wall_time_s=wall, _outputs=outputs,
                     _types={s.name: s.output for s in selected}, _store=store)


def clean_reports(root: Path | None = None, store: ArtefactStore | None = None) -> int:
    """Remove the temp files killed report writers left in every report directory under ``root``
    (default ``reports_root()``), each under its report lock; returns how many were removed."""
    root = Path(root) if root is not None else reports_root()
    store = store or ArtefactStore()
    removed = 0
    if root.is_dir():
        for rdir in sorted(p for p in root.iterdir() if p.is_dir()):
            with holding(store.locks.report(rdir)):
                removed += _remove_report_leftovers(rdir)
    return removed


def cache_key(stage: Stage, params: Any, input_hashes: Mapping[str, str],
              packages: Mapping[str, str], experiment: str | None = None,
              files: Mapping[str, str] | None = None, code: str | None = None) -> str:
    """sha256 hex of the stage's name, version, params, input hashes, packages, the content hashes
    of the data files it declares, the digest of its source code (and the experiment for sinks)."""
    doc = {"stage": stage.name, "version": stage.version,
           "params": hashing.canonical(params, f"{stage.name} params"),
           "inputs": {n: input_hashes[n] for n in stage.inputs}, "packages": dict(packages)}
    if files:
        doc["files"] = dict(files)
    if code is not None:
        doc["code"] = code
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


def stage_names(stages: Sequence[Stage]) -> tuple[str, ...]:
    """The stages' names in order."""
    return tuple(s.name for s in stages)


# --- computing one stage ------------------------------------------------------------------------

def _compute(stage: Stage, exp: ExperimentLike, a: _Assessment, known: Mapping[str, str],
             outputs: Mapping[str, Any], store: ArtefactStore, stages: Sequence[Stage], rdir: Path,
             log: "_RunLog", name: str, seconds: Mapping[str, float]) -> tuple[StageStatus, Any, float]:
    """Drop what is damaged, run the stage, store its output and index it (under its lock);
    returns its status, its output and its wall time [s]."""
    st = a.status
    damaged = [r for r in st.reasons if r.startswith(("index entry", "artefact corrupt"))]
    if a.drop_entry:
        store.drop_entry(st.cache_key)
    if a.drop_object:
        store.drop_object(a.drop_object)
    for reason in damaged:
        log.warn(f"stage {stage.name}: {reason}: dropped, recomputing")
    if stage.sink:
        leftovers = _remove_report_leftovers(rdir)
        if leftovers:
            log.line(f"  {name}  removed {leftovers} temp file(s) an interrupted report left")
    log.line(f"[cyan]▶[/] {name}  running: {escape('; '.join(st.reasons))}")
    params = _params_of(exp, stage)
    inputs = {n: outputs[n] if n in outputs else store.get(known[n], _stage(stages, n).output)
              for n in stage.inputs}
    t0 = time.perf_counter()
    ctx = _Context(exp.name, rdir, log.console, log, stage.name, dict(seconds))
    try:
        value = stage.run(params, inputs, ctx)
        _check_output(stage, value, rdir)
        artefact = store.put(value)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # any failure: nothing is cached for this stage
        failure = _as_failure(stage, exc)
        _report_failure(stage, exp, failure, rdir, time.perf_counter() - t0, log, exc)
        raise failure from (None if exc is failure else exc)
    duration = time.perf_counter() - t0
    store.write_entry(IndexEntry(cache_key=st.cache_key, artefact=artefact, stage=stage.name,
                                 created=utc_now(), duration_s=round(duration, 6)))
    log.line(f"  {name}  done in {_seconds(duration)} (key {st.cache_key[:6]}…)")
    # Downstream stages get the stored artefact, not the object the stage returned: what they
    # compute must not depend on whether their inputs were just computed or read from the cache
    # (an in-memory value can differ from its encoding, e.g. in array layout, and a chaotic
    # simulation turns a last-bit difference into a different run).
    return dataclasses.replace(st, artefact=artefact), store.get(artefact, stage.output), round(duration, 6)


def _remove_report_leftovers(rdir: Path) -> int:
    """Delete the temp files (names starting with ``.``) in a report directory tree."""
    removed = 0
    if rdir.is_dir():
        for p in rdir.rglob(".*"):
            if p.is_file():
                p.unlink(missing_ok=True)
                removed += 1
    return removed


# --- assessment ---------------------------------------------------------------------------------

def _assess(stage: Stage, exp: ExperimentLike, known: Mapping[str, str | None], store: ArtefactStore,
            forced: bool) -> _Assessment:
    params = _params_of(exp, stage)
    packages = hashing.package_versions()
    last = _sanitised(store.read_last(exp.name, stage.name))
    pending = [n for n in stage.inputs if known.get(n) is None]
    inputs = {n: known[n] for n in stage.inputs if n not in pending}
    files = file_hashes(stage, params)
    code = source.code_files(stage.run)
    current = {"version": stage.version, "params": hashing.canonical(params, f"{stage.name} params"),
               "inputs": inputs, "packages": packages, "files": files, "code": code}
    reasons = _diff_reasons(last, current, stage, pending)
    if pending:
        return _Assessment(StageStatus(stage.name, False, tuple(reasons + (["forced"] if forced else []))))
    key = cache_key(stage, params, inputs, packages, exp.name, files, source.code_digest(code))
    artefact, value, drop_entry, drop_object = None, None, False, None
    try:
        entry = store.read_entry(key)
    except CacheCorruption as exc:
        entry, reasons, drop_entry = None, [f"index entry corrupt: {exc}"], True
    if entry is None:
        reasons = reasons or ["artefact missing"]
    else:
        reasons = []  # an entry under this exact key: earlier differences do not matter
        try:
            if entry.stage != stage.name:
                raise WrongArtefactType(f"index entry {key[:12]} was written for stage {entry.stage!r}")
            value = store.get(entry.artefact, stage.output)
            artefact = entry.artefact
        except FileNotFoundError:
            reasons.append("artefact missing")
        except WrongArtefactType as exc:
            reasons.append(f"index entry points at another artefact: {exc}")
            drop_entry = True
        except CacheCorruption as exc:
            reasons.append(f"artefact corrupt: {exc}")
            drop_entry, drop_object = True, entry.artefact
        if artefact is not None and stage.sink:
            reasons.extend(_report_file_reasons(value, report_dir(exp.name)))
    if forced:
        reasons.append("forced")
    st = StageStatus(stage.name, not reasons, tuple(reasons), key, artefact)
    return _Assessment(st, drop_entry, drop_object, value if st.fresh else None,
                       entry.duration_s if st.fresh else None)


def _sanitised(last: Any) -> dict | None:
    """A run record fit to compare with, or None: damaged parts are treated as absent."""
    if not isinstance(last, dict):
        return None
    out = dict(last)
    for k in ("inputs", "files", "packages", "code"):
        if not isinstance(out.get(k), dict):
            out[k] = {}
    return out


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
    code_changes = sorted(n for n in set(last["code"]) | set(current["code"])
                          if last["code"].get(n) != current["code"].get(n))
    if code_changes and last["code"]:
        more = f" +{len(code_changes) - 3} more" if len(code_changes) > 3 else ""
        reasons.append(f"code changed ({', '.join(code_changes[:3])}{more})")
    last_inputs = last["inputs"]
    for n in stage.inputs:
        if n in pending:
            reasons.append(f"input {n} stale")
        elif last_inputs.get(n) != current["inputs"][n]:
            reasons.append(f"input {n} changed")
    last_files = last["files"]
    for n in sorted(set(last_files) | set(current["files"])):
        if last_files.get(n) != current["files"].get(n):
            reasons.append(f"file {n} changed")
    pkg = _dict_changes(last["packages"], current["packages"])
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
        try:
            same = hashing.file_sha256(path) == digest
        except OSError:
            reasons.append(f"report file {name} missing")
            continue
        if not same:
            reasons.append(f"report file {name} modified")
    return reasons


# --- helpers ------------------------------------------------------------------------------------

def _prepare(experiment: ExperimentLike, stages: Sequence[Stage] | None,
             store: ArtefactStore | None) -> tuple[tuple[Stage, ...], ExperimentLike, ArtefactStore]:
    if isinstance(experiment, (str, Path)):
        raise TypeError(f"the engine runs a loaded experiment, not the name {str(experiment)!r}: "
                        f"pipeline.experiment.load_experiment({str(experiment)!r}) loads it with its stages")
    if stages is None:
        stages = getattr(experiment, "stages", None)
    if not stages:
        raise PipelineError(f"experiment {experiment.name!r}: no stages to run (the engine has none of "
                            f"its own; pass stages=…)")
    stages = tuple(stages)
    _check_graph(stages)
    return stages, experiment, store or ArtefactStore()


def _check_graph(stages: tuple[Stage, ...]) -> None:
    seen: dict[str, Stage] = {}
    for s in stages:
        if s.name in seen:
            raise PipelineError(f"two stages are named {s.name!r}")
        for n in s.inputs:
            if n not in seen:
                raise PipelineError(f"stage {s.name!r} takes input {n!r}, which is not an earlier stage; "
                                    f"earlier stages: {', '.join(seen) or '(none)'}")
        for n, expected in s.input_types:
            produced = seen[n].output
            if isinstance(expected, type) and isinstance(produced, type) and not issubclass(produced, expected):
                raise PipelineError(f"stage {s.name!r} takes input {n!r} as a {expected.__qualname__}, but "
                                    f"stage {n!r} outputs a {produced.__qualname__}")
        seen[s.name] = s


def _select(stages: tuple[Stage, ...], until: str | None, force: Sequence[str]) -> tuple[Stage, ...]:
    names = [s.name for s in stages]
    for n in ([until] if until is not None else []) + list(force):
        if n not in names:
            raise UnknownNameError("stage", n, names)
    if until is None:
        return stages
    last = names.index(until)
    late = [n for n in force if names.index(n) > last]
    if late:
        raise PipelineError(f"--force {late[0]} has no effect with --until {until}: {late[0]} runs after "
                            f"{until}; drop --force {late[0]} or run --until {late[0]}")
    return stages[: last + 1]


def _stage(stages: Sequence[Stage], name: str) -> Stage:
    return next(s for s in stages if s.name == name)


def _params_of(exp: ExperimentLike, stage: Stage) -> Any:
    p = exp.params.get(stage.name)
    return p if p is not None else stage.params()


def _record(stage: Stage, exp: ExperimentLike, params: Any, known: Mapping[str, str], key: str,
            artefact: str) -> dict:
    return {"stage": stage.name, "experiment": exp.name, "version": stage.version,
            "params": hashing.canonical(params, f"{stage.name} params"),
            "inputs": {n: known[n] for n in stage.inputs}, "packages": hashing.package_versions(),
            "files": file_hashes(stage, params), "code": source.code_files(stage.run),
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


def _report_failure(stage: Stage, exp: ExperimentLike, failure: StageFailure, rdir: Path,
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
    write_bytes_atomically(rdir / "failure.json",
                           json.dumps(doc, indent=2, default=_jsonable, ensure_ascii=False).encode())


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
    stage_seconds: dict = field(default_factory=dict)

    @contextmanager
    def progress(self, description: str, total: int | None) -> Iterator[_Bar]:
        with Progress(SpinnerColumn(), TextColumn("  {task.description}"), BarColumn(),
                      MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.fields[info]}"),
                      console=self._console) as bar:
            yield _Bar(bar, bar.add_task(description, total=total, info=""))

    def log(self, message: str) -> None:
        self._console.print(f"    {escape(message)}", highlight=False)
        self._log.write(f"[{self._stage}] {message}")
