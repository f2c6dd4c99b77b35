"""OpenSim's ``.mot`` ground-reaction file → per-foot forces and centres of pressure.

The file is text: header lines (``name``, ``version=1``, ``nRows=…``, ``nColumns=…``,
``inDegrees=…``) up to ``endheader``, one tab-separated line of column names, then rows of
numbers, the first column ``time`` [s]. OpenSim's external-loads files name each foot's columns
``ground_force_<s>_v{x,y,z}`` [N] and ``ground_force_<s>_p{x,y,z}`` (centre of pressure, in m for
the files checked here), ``<s>`` = ``r`` or ``l``; the axes are the marker file's (Y up).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import InputError

FOOT_CODES = {"right": "r", "left": "l"}


@dataclass(frozen=True)
class ForcePlates:
    """A ground-reaction file's columns (R rows).

    Fields:
        times_s: (R,) sample times [s], increasing.
        columns: column name → (R,) values.
        source: the file read.
    """

    times_s: np.ndarray
    columns: dict
    source: str

    def column(self, name: str) -> np.ndarray:
        if name not in self.columns:
            raise InputError(f"no column {name!r} (columns: {', '.join(self.columns)})", file=self.source,
                             field=name)
        return self.columns[name]

    def force_n(self, side: str, axis: str) -> np.ndarray:
        """(R,) force on foot ``side`` ("right"/"left") along ``axis`` ("x"/"y"/"z") [N]."""
        return self.column(f"ground_force_{FOOT_CODES[side]}_v{axis}")

    def centre_of_pressure_m(self, side: str, axis: str) -> np.ndarray:
        """(R,) centre of pressure of foot ``side`` along ``axis`` [m]."""
        return self.column(f"ground_force_{FOOT_CODES[side]}_p{axis}")

    @property
    def rate_hz(self) -> float:
        return float(1.0 / np.median(np.diff(self.times_s)))


def read_force_plates(path: Path | str) -> ForcePlates:
    """Read ``path``; the header's nRows / nColumns are checked against the data, every cell must
    be a finite number, times must increase. Problems raise ``InputError`` naming file and row."""
    file = str(path)
    try:
        lines = Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        raise InputError("file not found", file=file) from None
    try:
        end = next(k for k, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise InputError("no 'endheader' line: not an OpenSim .mot file", file=file, field="header") from None
    header = dict(line.split("=", 1) for line in lines[:end] if "=" in line)
    names = lines[end + 1].split()
    if not names or names[0] != "time":
        raise InputError(f"the first column must be 'time', got {names[:1]}", file=file, field="columns")
    rows = [line for line in lines[end + 2:] if line.strip()]
    for key, expected in (("nRows", len(rows)), ("nColumns", len(names))):
        if key in header and int(header[key]) != expected:
            raise InputError(f"{key} says {header[key]} but the file has {expected}", file=file, field=key)
    data = np.empty((len(rows), len(names)))
    for r, row in enumerate(rows):
        cells = row.split()
        if len(cells) != len(names):
            raise InputError(f"data row {r + 1} has {len(cells)} cells for {len(names)} columns", file=file,
                             frame=r + 1)
        try:
            data[r] = [float(c) for c in cells]
        except ValueError:
            raise InputError(f"data row {r + 1} holds a cell that is not a number", file=file, frame=r + 1) from None
    if not np.isfinite(data).all():
        r = int(np.nonzero(~np.isfinite(data).all(axis=1))[0][0])
        raise InputError(f"data row {r + 1} holds a non-finite number", file=file, frame=r + 1)
    if np.any(np.diff(data[:, 0]) <= 0):
        r = int(np.nonzero(np.diff(data[:, 0]) <= 0)[0][0]) + 2
        raise InputError("time must increase", file=file, frame=r, field="time")
    return ForcePlates(times_s=data[:, 0].copy(), columns={n: data[:, k].copy() for k, n in enumerate(names)},
                       source=file)
