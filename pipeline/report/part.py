"""What one pipeline's report is made of: a ``ReportPart`` names its params, the upstream stages it
reads and the five functions the report stage calls; the stage does the rest the same way for
every pipeline (``stages.report``: criteria → verdict → figures → key figures → ``publish``).

Every function takes the part's params and the inputs (stage name → that stage's output, the
``inputs`` named here) first:

- ``criteria(params, inputs)`` → the criteria, in report order;
- ``figures(params, inputs, fig_dir)`` → the figures written into ``fig_dir``, [(file name, caption)];
- ``key_figures(params, inputs, criteria, stage_seconds)`` → the ``"figures"`` object of
  ``validation.json`` (``stage_seconds``: the engine's wall time [s] of each earlier stage);
- ``recording(params, inputs, path)`` writes ``run.rrd`` at ``path`` (a temp name ``publish`` renames);
- ``markdown(params, inputs, path, experiment, created, criteria, figure_list, key_figures)``
  writes ``report.md`` at ``path``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Generic, Mapping, Sequence, TypeVar

from pipeline.report.criteria import Criterion

P = TypeVar("P")
Inputs = Mapping[str, Any]
"""Upstream stage name → its output (the artefacts a part's ``inputs`` name; an optional one may be
absent)."""
FigureList = list[tuple[str, str]]
"""[(file name in ``figures/``, caption)], in report order."""


@dataclass(frozen=True)
class ReportPart(Generic[P]):
    """One pipeline's report.

    Attributes:
        params: its params class (``@stage_params("<report stage name>")``: the experiment table).
        inputs: the upstream stages whose outputs it reads, in the order the stage declares them.
        criteria, figures, key_figures, recording, markdown: see the module docstring.
    """

    params: type[P]
    inputs: tuple[str, ...]
    criteria: Callable[[P, Inputs], list[Criterion]]
    figures: Callable[[P, Inputs, Path], FigureList]
    key_figures: Callable[[P, Inputs, Sequence[Criterion], Mapping[str, float | None]], dict]
    recording: Callable[[P, Inputs, Path], object]
    markdown: Callable[[P, Inputs, Path, str, str, Sequence[Criterion], Sequence[tuple[str, str]], dict], object]
