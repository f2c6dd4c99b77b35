"""Closed-loop trials in parallel: a local process pool by default, a Ray cluster when one is named.

A sweep is a list of independent tasks, each a call ``fn(task)`` of a module-level function on a
picklable task (a robot name, a field, starts, settings); the results come back in task order,
whichever backend ran them, so a sweep's figures do not depend on where it ran. Backends:

- ``"process"`` (default): ``concurrent.futures.ProcessPoolExecutor`` with ``workers`` processes
  started by ``spawn`` (no state inherited from the parent: no PyBullet client, no open files),
  each ended when the process that started it ends (``die_with_parent``: on Linux; before, a run
  killed with SIGTERM or SIGKILL left its workers computing their tasks for minutes);
- ``"serial"``: in this process, one task after the other (what ``workers = 1`` also gives);
- ``"ray"``: ``ray.remote`` tasks on the cluster at ``ray_address`` ("auto": the running one;
  empty: a local instance started for the sweep and shut down after it). Ray is an optional
  extra (``pip install -e '.[ray]'``).

Hybrid-model starts are handed out in chunks (``chunks``): each chunk runs as one lockstep batch
(``batch_hybrid``), which is where most of the speed comes from; the pool spreads chunks on cores.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, Callable, Sequence

BACKENDS = ("process", "serial", "ray")
PR_SET_PDEATHSIG = 1
"""Linux's prctl option: the signal a process gets when its parent ends."""


@dataclass(frozen=True)
class SweepBackend:
    """Where a sweep runs: ``kind`` one of ``BACKENDS``; ``workers`` processes (0: one per core);
    ``ray_address`` for ``kind = "ray"`` ("" starts a local instance)."""

    kind: str = "process"
    workers: int = 0
    ray_address: str = ""

    def __post_init__(self) -> None:
        if self.kind not in BACKENDS:
            raise ValueError(f"sweep backend {self.kind!r} unknown; valid choices: {', '.join(BACKENDS)}")
        if self.workers < 0:
            raise ValueError(f"sweep workers = {self.workers}: must be ≥ 0 (0: one per core)")

    @property
    def processes(self) -> int:
        """Worker processes of the local pool."""
        return self.workers or max(1, os.cpu_count() or 1)


def chunks(items: Sequence, count: int) -> list[list]:
    """``items`` split into ≤ ``count`` contiguous, near-equal, non-empty lists (order kept)."""
    count = max(1, min(count, len(items)))
    size, extra = divmod(len(items), count)
    out, start = [], 0
    for i in range(count):
        end = start + size + (1 if i < extra else 0)
        out.append(list(items[start:end]))
        start = end
    return [c for c in out if c]


def die_with_parent(parent_pid: int) -> None:
    """Ask the kernel to end this process with SIGTERM when its parent (``parent_pid``) ends
    (Linux's ``PR_SET_PDEATHSIG``; elsewhere nothing): a pool worker's initializer."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent_pid:          # the parent ended before the request: end now
        os._exit(1)


def run_tasks(fn: Callable[[Any], Any], tasks: Sequence[Any], backend: SweepBackend,
              on_result: Callable[[int, Any], None] | None = None) -> list:
    """[fn(t) for t in tasks], computed on ``backend``; ``on_result(i, result)`` as each finishes."""
    tasks = list(tasks)
    if not tasks:
        return []
    if backend.kind == "ray":
        return _run_ray(fn, tasks, backend, on_result)
    if backend.kind == "serial" or backend.processes == 1 or len(tasks) == 1:
        out = []
        for i, t in enumerate(tasks):
            out.append(fn(t))
            if on_result:
                on_result(i, out[-1])
        return out
    results: list = [None] * len(tasks)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(backend.processes, len(tasks)), mp_context=ctx,
                             initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
        for fut in as_completed(futures):
            i = futures[fut]
            results[i] = fut.result()
            if on_result:
                on_result(i, results[i])
    return results


def _run_ray(fn, tasks, backend: SweepBackend, on_result) -> list:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("sweep backend 'ray' needs the ray extra: pip install -e '.[ray]'") from exc
    started = False
    if not ray.is_initialized():
        kwargs: dict = {"include_dashboard": False, "log_to_driver": False}
        if backend.ray_address:
            kwargs["address"] = backend.ray_address
        else:
            kwargs["num_cpus"] = backend.processes
        ray.init(**kwargs)
        started = True
    try:
        remote = ray.remote(fn)
        refs = [remote.remote(t) for t in tasks]
        results = []
        for i, ref in enumerate(refs):
            results.append(ray.get(ref))
            if on_result:
                on_result(i, results[-1])
        return results
    finally:
        if started:
            ray.shutdown()


def backend_from_environment() -> SweepBackend:
    """The backend named by ``PIPELINE_SWEEP_BACKEND`` (default "process"),
    ``PIPELINE_SWEEP_WORKERS`` (default 0: one per core) and ``PIPELINE_RAY_ADDRESS`` (a Ray
    cluster's address; setting it alone selects "ray"). Where a sweep runs is not a parameter of
    the experiment, since it does not change the results."""
    address = os.environ.get("PIPELINE_RAY_ADDRESS", "")
    kind = os.environ.get("PIPELINE_SWEEP_BACKEND", "ray" if address else "process")
    raw = os.environ.get("PIPELINE_SWEEP_WORKERS", "0")
    try:
        workers = int(raw)
    except ValueError:
        raise ValueError(f"PIPELINE_SWEEP_WORKERS = {raw!r}: must be an integer ≥ 0") from None
    return SweepBackend(kind=kind, workers=workers, ray_address=address)
