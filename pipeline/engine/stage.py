"""What a stage is: a plain function from typed inputs and frozen, validated params to a typed output.

The engine knows stages only through this type: whoever runs it (the ``pipeline`` command, a test)
hands it the list.
"""
from __future__ import annotations

import functools
import inspect
import typing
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
    report_dir: Path  # reports/<experiment>/, created by the engine; only sink stages write here.
    # A sink writes each file atomically through a temp file whose name starts with "." (the
    # engine removes such leftovers of a killed run before the next sink run, and ``clean`` does).
    stage_seconds: Mapping[str, float | None]  # wall time [s] each earlier stage of this run took
    # when its result was computed (from the index for a cached one; None if unknown): timings
    # are not cached content, so a report takes them from here.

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
        params: a frozen dataclass type; every field has a default; a bad value raises
            ``ParamError`` (the project's stages declare theirs with ``pipeline.params.stage_params``).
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
        input_types: (input name, type ``run`` expects) pairs, when known (``from_function`` fills
            them from the annotations); the engine checks each against the upstream stage's output.

    The source code of the stage (``pipeline.engine.source``) is part of its cache key too:
    ``version`` is a label for humans, not the only guard against stale results.
    """

    name: str
    version: int
    params: type
    inputs: tuple[str, ...]
    output: type
    run: Callable[[Any, Mapping[str, Any], StageContext], Any]
    sink: bool = False
    files: Callable[[Any], Mapping[str, Path]] | None = None
    input_types: tuple = ()

    @classmethod
    def from_function(cls, function: Callable, *, name: str, version: int, params: type, output: type,
                      sink: bool = False, files: Callable[[Any], Mapping[str, Path]] | None = None) -> "Stage":
        """A stage whose inputs are the keyword-only parameters of ``function(params, ctx, *, …)``.

        Each keyword-only parameter names an upstream stage (a trailing ``_`` is dropped, so
        ``import_`` takes stage ``import``) and its annotation is the type it expects::

            def run(params: ReduceParams, ctx: StageContext, *, import_: HumanMotion) -> MotionBasis:
        """
        signature = inspect.signature(function)
        plain = [p for p in signature.parameters.values() if p.kind is not inspect.Parameter.KEYWORD_ONLY]
        if len(plain) != 2 or any(p.kind not in (inspect.Parameter.POSITIONAL_ONLY,
                                                 inspect.Parameter.POSITIONAL_OR_KEYWORD) for p in plain):
            raise TypeError(f"stage {name}: {function.__qualname__} must take (params, ctx, *, <inputs>), "
                            f"not {signature}")
        hints = typing.get_type_hints(function)
        keyword = [p.name for p in signature.parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY]
        names = {p: p[:-1] if p.endswith("_") else p for p in keyword}

        @functools.wraps(function)
        def run(stage_params: Any, inputs: Mapping[str, Any], ctx: StageContext) -> Any:
            return function(stage_params, ctx, **{p: inputs[n] for p, n in names.items()})

        return cls(name=name, version=version, params=params, inputs=tuple(names.values()), output=output,
                   run=run, sink=sink, files=files,
                   input_types=tuple((n, hints.get(p, Any)) for p, n in names.items()))


@dataclass(frozen=True)
class FileManifest:
    """Files a sink stage wrote into the report directory: name (relative) → sha256 hex digest."""

    files: dict = field(default_factory=dict)
