"""What a stage is: a plain function from typed inputs and frozen, validated params to a typed output."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, ContextManager, Mapping, Protocol


class Progress(Protocol):
    """A progress bar handle given by ``StageContext.progress``."""

    def advance(self, steps: int = 1, **fields: Any) -> None:
        """Move the bar on; ``fields`` (e.g. ``violation=1e-3``) are shown beside it."""


class StageContext(Protocol):
    """What the engine gives a running stage. The stage does no caching, printing or timing itself."""

    experiment: str
    report_dir: Path  # reports/<experiment>/, created by the engine; only sink stages write here

    def progress(self, description: str, total: int | None) -> ContextManager[Progress]:
        """A progress bar for a long loop (optimiser iterations, rollouts, simulation)."""

    def log(self, message: str) -> None:
        """One line into the run's log (and on the console)."""


@dataclass(frozen=True)
class Stage:
    """A pipeline stage.

    Attributes:
        name: the stage's name, also its table in experiment files (``[optimise]``).
        version: bump when the stage's code changes what it computes (part of the cache key).
        params: a frozen dataclass type; every field has a default; ``__post_init__`` raises
            ``ParamError`` on a bad value.
        inputs: names of upstream stages whose outputs are passed to ``run`` by name.
        output: the output dataclass type (fields: ndarray, int, float, bool, str, None,
            JSON-able dict/list/tuple, nested dataclasses, tuples of dataclasses).
        run: ``run(params, inputs, ctx) -> output``. Raises ``StageFailure`` when it cannot produce a
            valid result; the engine then caches nothing.
        sink: True for stages that write files into ``ctx.report_dir`` (the report). Their output
            must be a ``pipeline.engine.stage.FileManifest``; the engine rechecks those files.
        files: ``files(params) -> {name: path}`` — data files the stage reads besides its inputs
            (a robot's URDF, a motion clip); their content hashes are part of the cache key, so
            editing one reruns the stage ("file <name> changed").
    """

    name: str
    version: int
    params: type
    inputs: tuple[str, ...]
    output: type
    run: Callable[[Any, Mapping[str, Any], StageContext], Any]
    sink: bool = False
    files: Callable[[Any], Mapping[str, Path]] | None = None


@dataclass(frozen=True)
class FileManifest:
    """Files a sink stage wrote into the report directory: name (relative) → sha256 hex digest."""

    files: dict = field(default_factory=dict)
