"""The fit_smooth_field stage's output: the source body's attractor field and its selection."""
from __future__ import annotations

from dataclasses import dataclass

from pipeline.field.attractor import AttractorField


@dataclass(frozen=True)
class SmoothFieldOutput:
    """field: the selected u = h(x) [N] around the regulated motion; selection: every candidate's
    summary (``SmoothTrial.summary``); selected: its degree and gradient weight."""

    field: AttractorField
    selection: tuple
    selected: dict
