"""OpenSim's TRC marker format → ``MarkerTrajectories`` (and back, for round trips).

A TRC file is tab-separated text:

1. ``PathFileType  4  (X/Y/Z)  <original path>``
2. header keys: ``DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame
   OrigNumFrames``
3. their values (read by whitespace: writers pad them with extra tabs)
4. ``Frame#  Time  <marker 1>  ''  ''  <marker 2> …`` — each name over its three columns
5. ``''  ''  X1  Y1  Z1  X2 …``
6. data rows ``frame  time  x y z …`` (possibly after a blank line); an empty cell is a missing
   coordinate, and a row may end early by whole markers (those are missing too).

A missing marker is NaN in all three coordinates; a marker with only some of its three cells
filled is refused. The file names no axes: OpenSim's convention is Y up (``up_axis``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.mocap.marker_set import MarkerTrajectories, check_plausible_size, metres_per_unit

HEADER_KEYS = ("DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate",
               "OrigDataStartFrame", "OrigNumFrames")
"""The keys of line 2, in OpenSim's order."""
REQUIRED_KEYS = ("DataRate", "NumFrames", "NumMarkers", "Units")
TIME_RATE_TOL = 1e-3
"""Largest accepted relative mismatch between the Time column's step and Δframe / DataRate."""
TIME_PRINT_TOL_S = 1.5e-5
"""Also accepted: this much absolute mismatch [s], for times printed with 5 decimals."""


def _read_text(path: Path) -> str:
    file = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", file=file) from None
    except OSError as err:
        raise InputError(f"cannot read: {err}", file=file) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")  # line 1 often holds a Windows path in a local code page


def _header(lines: list[str], file: str) -> dict[str, str]:
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise InputError("not a TRC file: line 1 must start with 'PathFileType' and the header "
                         "needs 5 lines", file=file, field="header")
    keys, values = lines[1].split(), lines[2].split()
    if len(keys) != len(values):
        raise InputError(f"header line 2 has {len(keys)} keys but line 3 has {len(values)} values",
                         file=file, field="header")
    header = dict(zip(keys, values))
    for key in REQUIRED_KEYS:
        if key not in header:
            raise InputError(f"header has no {key} (keys found: {', '.join(keys)})", file=file, field=key)
    return header


def _number(text: str, file: str, field: str, kind=float, frame: int | None = None):
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"not a number: {text!r}", file=file, frame=frame, field=field) from None
    if not math.isfinite(value) or (kind is int and value != int(value)):
        raise InputError(f"not a finite {kind.__name__}: {text!r}", file=file, frame=frame, field=field)
    return kind(value)


def _marker_names(line: str, n_markers: int, file: str) -> tuple[str, ...]:
    cells = [c.strip() for c in line.rstrip("\r\n").split("\t")]
    if len(cells) < 2 or cells[0] != "Frame#" or cells[1] != "Time":
        raise InputError("line 4 must start with 'Frame#' and 'Time'", file=file, field="marker names")
    names = [c for c in cells[2:] if c]
    if len(names) != n_markers:
        raise InputError(f"NumMarkers says {n_markers} but line 4 names {len(names)} markers",
                         file=file, field="NumMarkers")
    for k, name in enumerate(names):
        at = 2 + 3 * k
        if at >= len(cells) or cells[at] != name:
            raise InputError(f"marker name {name!r} is not over its three columns (column {at + 1} "
                             f"expected)", file=file, field="marker names")
    return tuple(names)


def read_trc(path: Path | str, up_axis: str = "y") -> MarkerTrajectories:
    """Read a TRC file; positions converted from its ``Units`` to metres, empty cells → NaN.

    Checks: the header's keys, NumMarkers against the names, NumFrames against the rows, the Time
    column against DataRate, numbers in every cell, whole markers only, a plausible body size for
    the stated unit. Every problem raises ``InputError`` naming the file, the frame (the file's
    ``Frame#``) and the field (``<marker>.<X|Y|Z>``, ``Time``, a header key).
    """
    path = Path(path)
    file = str(path)
    lines = _read_text(path).splitlines()
    header = _header(lines, file)
    rate = _number(header["DataRate"], file, "DataRate")
    n_frames = _number(header["NumFrames"], file, "NumFrames", int)
    n_markers = _number(header["NumMarkers"], file, "NumMarkers", int)
    if rate <= 0.0 or n_frames < 1 or n_markers < 1:
        raise InputError(f"DataRate {rate:g}, NumFrames {n_frames}, NumMarkers {n_markers}: each must be "
                         f"positive", file=file, field="header")
    scale = metres_per_unit(header["Units"], file, "Units")
    names = _marker_names(lines[3], n_markers, file)
    fields = [f"{n}.{a}" for n in names for a in "XYZ"]
    width = 2 + 3 * n_markers

    rows = [line for line in lines[5:] if line.strip()]
    if len(rows) != n_frames:
        raise InputError(f"NumFrames says {n_frames} but the file has {len(rows)} data rows "
                         f"(truncated file?)", file=file, field="NumFrames")
    positions = np.full((n_frames, n_markers * 3), np.nan)
    times = np.empty(n_frames)
    numbers = np.empty(n_frames, dtype=np.int64)
    for k, row in enumerate(rows):
        cells = row.rstrip("\r\n").split("\t")
        while len(cells) > width and not cells[-1].strip():
            cells.pop()
        frame_text = cells[0].strip()
        frame = int(frame_text) if frame_text.lstrip("-").isdigit() else None
        if frame is None:
            raise InputError(f"Frame# must be an integer, got {frame_text!r} (data row {k + 1})",
                             file=file, field="Frame#")
        if len(cells) > width:
            raise InputError(f"{len(cells)} cells, more than the {width} of {n_markers} markers",
                             file=file, frame=frame)
        if len(cells) < 2 or (len(cells) - 2) % 3:
            raise InputError(f"{len(cells)} cells: the row ends inside a marker (truncated row?)",
                             file=file, frame=frame, field=fields[len(cells) - 2] if len(cells) >= 2 else "Time")
        numbers[k] = frame
        if not cells[1].strip():
            raise InputError("empty Time cell", file=file, frame=frame, field="Time")
        times[k] = _number(cells[1].strip(), file, "Time", frame=frame)
        for c, text in enumerate(cells[2:]):
            text = text.strip()
            if text:
                positions[k, c] = _number(text, file, fields[c], frame=frame)
    xyz = positions.reshape(n_frames, n_markers, 3)
    partial = np.isnan(xyz).any(axis=2) & ~np.isnan(xyz).all(axis=2)
    if partial.any():
        k, m = (int(i) for i in np.argwhere(partial)[0])
        raise InputError(f"marker {names[m]} has only some of its X, Y, Z cells filled",
                         file=file, frame=int(numbers[k]), field=names[m])
    _check_clock(times, numbers, rate, file)
    markers = MarkerTrajectories(names=names, positions_m=xyz * scale, times_s=times,
                                 frame_numbers=numbers, source=file, units=header["Units"],
                                 up_axis=up_axis)
    check_plausible_size(markers)
    return markers


def _check_clock(times: np.ndarray, numbers: np.ndarray, rate: float, file: str) -> None:
    """The Time column must step by Δframe / DataRate (frames may be skipped, not reordered)."""
    if times.size < 2:
        return
    step = np.diff(times)
    frames = np.diff(numbers)
    if np.any(frames <= 0):
        k = int(np.nonzero(frames <= 0)[0][0]) + 1
        raise InputError(f"Frame# must increase: {numbers[k - 1]} then {numbers[k]}", file=file,
                         frame=int(numbers[k]), field="Frame#")
    expected = frames / rate
    bad = np.nonzero(np.abs(step - expected) > np.maximum(TIME_RATE_TOL * expected, TIME_PRINT_TOL_S))[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(f"Time steps by {step[k - 1]:.6g} s from frame {numbers[k - 1]}, DataRate "
                         f"{rate:g} Hz says {expected[k - 1]:.6g} s", file=file, frame=int(numbers[k]),
                         field="Time")


def write_trc(path: Path | str, markers: MarkerTrajectories, units: str = "mm") -> None:
    """Write ``markers`` as a TRC file in ``units`` (``mm`` or ``m``…), NaN as empty cells.

    Numbers are written with 17 significant digits, so ``read_trc`` gives back the same floats
    up to the unit conversion's rounding. The frame rate written is the median one.
    """
    scale = metres_per_unit(units)
    t, m = markers.n_frames, markers.n_markers
    rate = markers.rate_hz
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
             "\t".join(HEADER_KEYS),
             "\t".join(str(v) for v in (f"{rate:.17g}", f"{rate:.17g}", t, m, units, f"{rate:.17g}",
                                        int(markers.frame_numbers[0]), t)),
             "\t".join(["Frame#", "Time"] + [c for n in markers.names for c in (n, "", "")]),
             "\t".join(["", ""] + [f"{a}{i + 1}" for i in range(m) for a in "XYZ"]),
             ""]
    values = markers.positions_m / scale
    for k in range(t):
        cells = [str(int(markers.frame_numbers[k])), f"{markers.times_s[k]:.17g}"]
        cells += ["" if math.isnan(v) else f"{v:.17g}" for v in values[k].reshape(-1)]
        lines.append("\t".join(cells))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
