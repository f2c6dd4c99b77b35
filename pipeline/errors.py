"""The project's exceptions. Each carries what is needed to understand it."""
from __future__ import annotations

from typing import Any


class PipelineError(Exception):
    """Base of every error the pipeline raises on purpose."""


class InputError(PipelineError):
    """Bad input data: names the file, and where it applies the frame and the field."""

    def __init__(self, message: str, *, file: str | None = None, frame: int | None = None,
                 field: str | None = None):
        where = []
        if file is not None:
            where.append(f"file {file}")
        if frame is not None:
            where.append(f"frame {frame}")
        if field is not None:
            where.append(f"field {field}")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + message)
        self.file, self.frame, self.field = file, frame, field


class ParamError(PipelineError):
    """A bad parameter in an experiment file (names the file, the table and the key)."""


class UnknownNameError(PipelineError):
    """An unknown robot, experiment, stage, clip, … ; the message lists the valid choices."""

    def __init__(self, kind: str, name: str, choices: list[str] | tuple[str, ...]):
        super().__init__(f"unknown {kind} {name!r}; valid choices: {', '.join(sorted(choices))}")
        self.kind, self.name, self.choices = kind, name, tuple(choices)


class StageFailure(PipelineError):
    """A stage could not produce a valid result (e.g. a failed solve). Nothing is cached.

    ``details`` holds what explains the failure (iteration, solver status, violated constraints…).
    """

    def __init__(self, message: str, details: dict[str, Any] | None = None):
        super().__init__(message)
        self.details = dict(details or {})


class CacheCorruption(PipelineError):
    """An artefact on disk does not match its content hash."""


class MappingError(PipelineError):
    """Two bodies cannot be mapped onto each other (thesis ch. 3): mismatched dimensions, an
    uncontrollable pair, eigenvalues that cannot be matched… ``details`` holds the figures
    (ranks, singular values, eigenvalues, residuals) that show why."""

    def __init__(self, message: str, details: dict[str, Any] | None = None):
        super().__init__(message)
        self.details = dict(details or {})


class InvalidParams(ParamError):
    """Params that do not validate. ``issues`` (``pipeline.params.issues.Issue``) say which table,
    which key and why; the message is each issue inside its table, joined by "; "."""

    def __init__(self, issues: tuple):
        super().__init__("; ".join(issue.in_table() for issue in issues))
        self.issues = tuple(issues)
