"""What the fault-injection suite and ``benchmarks/fault_injection.py`` run: a toy chain whose sink
writes its report through the real ``publish`` (validation files, recording, Markdown), the real
``import`` → ``reduce`` stages of ``tapdance-small-quick``, and the helpers that run them in forked
children, hold a stage at a gate, flip bytes and compare results with a clean reference.

Gates: with ``$TOY_GATE_DIR`` set, a toy stage ``<s>`` (and the report's recording writer, gate
``recording``) writes ``<dir>/<s>.started`` and waits while ``<dir>/<s>.hold`` exists. With
``$TOY_CALLS`` set, every toy stage call appends its name to that file (calls across processes).
"""
from __future__ import annotations

import io
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
from rich.console import Console

from pipeline.engine import codec, faults, runner
from pipeline.engine.stage import FileManifest, Stage
from pipeline.engine.store import ArtefactStore
from pipeline.experiment import Experiment, load_experiment
from pipeline.report.criteria import Criterion
from pipeline.report.publish import publish
from pipeline.report.validation_files import atomic_write

QUICK = "tapdance-small-quick"
GATE_ENV = "TOY_GATE_DIR"
CALLS_ENV = "TOY_CALLS"


@dataclass(frozen=True)
class Series:
    x: np.ndarray
    label: str


@dataclass(frozen=True)
class MakeParams:
    n: int = 2000


@dataclass(frozen=True)
class ScaleParams:
    gain: float = 2.0


@dataclass(frozen=True)
class ReportParams:
    limit: float = 1e9


def gate(name: str) -> None:
    """Record the call; if a gate directory is set, announce and wait while ``<name>.hold`` exists."""
    calls = os.environ.get(CALLS_ENV)
    if calls:
        with open(calls, "a") as f:
            f.write(name + "\n")
    d = os.environ.get(GATE_ENV)
    if not d:
        return
    Path(d, f"{name}.started").touch()
    deadline = time.monotonic() + 60
    while Path(d, f"{name}.hold").exists() and time.monotonic() < deadline:
        time.sleep(0.01)


def run_make(params: MakeParams, inputs, ctx) -> Series:
    gate("make")
    return Series(np.arange(params.n, dtype=np.float64), "make")


def run_scale(params: ScaleParams, inputs, ctx) -> Series:
    gate("scale")
    return Series(inputs["make"].x * params.gain, "scale")


def _recording(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:  # written in two parts, as a streaming recorder would
        f.write(data[: len(data) // 2])
        f.flush()
        gate("recording")
        f.write(data[len(data) // 2:])


RECORDING = b"toy recording " * 4096


def run_report(params: ReportParams, inputs, ctx) -> FileManifest:
    gate("report")
    top = float(inputs["scale"].x.max())
    criteria = [Criterion("toy.max", "largest value", top, params.limit, "<=", "", top <= params.limit, "toy"),
                Criterion("toy.baseline", "a control that fails", 1.0, 0.0, "<=", "", False, "baseline",
                          gating=False)]
    return publish(ctx.report_dir, ctx.experiment, "2000-01-01T00:00:00Z", criteria, [], {"max": top},
                   lambda path: _recording(path, RECORDING),
                   lambda path: atomic_write(path, f"# toy\n\nmax {top}\n".encode()))


TOY = (Stage("make", 1, MakeParams, (), Series, run_make),
       Stage("scale", 1, ScaleParams, ("make",), Series, run_scale),
       Stage("report", 1, ReportParams, ("scale",), FileManifest, run_report, sink=True))


def toy_experiment(name: str = "toy") -> Experiment:
    return Experiment(name=name, description="toy", path=Path(f"{name}.toml"), params={}, stages=TOY)


def quick_experiment() -> Experiment:
    """``tapdance-small-quick`` with its first two stages only (the real import and reduce)."""
    exp = load_experiment(QUICK)
    names = ("import", "reduce")
    return Experiment(name=exp.name, description=exp.description, path=exp.path,
                      params={n: exp.params[n] for n in names}, stages=exp.stages[:2])


def quiet_run(exp: Experiment, **kwargs) -> runner.RunResult:
    return runner.run(exp, console=Console(file=io.StringIO(), width=200), **kwargs)


def use_dirs(root: Path) -> ArtefactStore:
    """Point the cache and the reports at ``root/cache`` and ``root/reports`` (this process)."""
    os.environ["PIPELINE_CACHE_DIR"] = str(root / "cache")
    os.environ["PIPELINE_REPORTS_DIR"] = str(root / "reports")
    return ArtefactStore()


def in_child(body: Callable[[], Any], env: dict | None = None) -> int:
    """Run ``body`` in a forked child (with ``env`` added) and return its exit status: 0 when it
    returned, 1 when it raised (traceback on stderr), or what ``os._exit`` gave (a kill: 137)."""
    return finish(start_child(body, env))


def start_child(body: Callable[[], Any], env: dict | None = None) -> int:
    """Fork ``body`` without waiting; returns the pid (``finish`` collects its exit status)."""
    pid = os.fork()
    if pid == 0:  # the child: never returns into the caller's frames
        code = 1
        try:
            os.environ.update(env or {})
            faults._renames = 0
            body()
            code = 0
        except BaseException:  # noqa: BLE001
            traceback.print_exc()
        finally:
            os._exit(code)
    return pid


def finish(pid: int, timeout_s: float = 60.0) -> int:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.01)
    os.kill(pid, 9)
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


def alive(pid: int) -> bool:
    done, _ = os.waitpid(pid, os.WNOHANG)
    return done == 0


def wait_for(path: Path, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path.name} did not appear in {timeout_s} s")
        time.sleep(0.005)


def rename_targets(exp: Experiment, root: Path) -> list[str]:
    """The file names a run from an empty cache renames onto, in order (one per atomic write)."""
    names: list[str] = []
    real = faults.before_rename
    faults.before_rename = lambda target: names.append(Path(target).name)
    try:
        use_dirs(root)
        quiet_run(exp)
    finally:
        faults.before_rename = real
    return names


def flip(path: Path, offset: int, mask: int) -> bytes:
    """XOR one byte of ``path`` with ``mask`` (1…255); returns the original bytes."""
    data = path.read_bytes()
    damaged = bytearray(data)
    damaged[offset] ^= mask
    path.write_bytes(bytes(damaged))
    return data


def check_artefact_read(store: ArtefactStore, artefact: str, output_type: type) -> str:
    """Read an artefact as a run does: "detected" (CacheCorruption), "intact" (the value with the
    right content hash), "wrong" (a value with another hash); any other exception propagates."""
    from pipeline.errors import CacheCorruption

    try:
        value = store.get(artefact, output_type)
    except CacheCorruption:
        return "detected"
    return "intact" if codec.content_hash(value) == artefact else "wrong"
