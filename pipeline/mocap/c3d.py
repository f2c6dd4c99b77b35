"""C3D marker files (the biomechanics standard, binary) → ``MarkerTrajectories``, by ``ezc3d``.

Points come from ``data/points`` (4 × M × T, homogeneous), names from ``POINT:LABELS``, the unit
from ``POINT:UNITS`` (``mm`` or ``m``…), the rate from ``POINT:RATE`` and frame numbers from the
header's first frame. A point is missing where ezc3d gives NaN or its residual is negative (the
C3D convention for an invalid point). C3D stores coordinates as 32-bit floats (or scaled 16-bit
integers): a round trip keeps them to float32 rounding, not to float64.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.mocap.marker_set import MarkerTrajectories, check_plausible_size, metres_per_unit


def _parameter(c3d, group: str, name: str, file: str):
    try:
        return c3d["parameters"][group][name]["value"]
    except KeyError:
        raise InputError(f"no {group}:{name} parameter", file=file, field=f"{group}:{name}") from None


def read_c3d(path: Path | str, up_axis: str = "z") -> MarkerTrajectories:
    """Read the points of a C3D file; positions in metres, missing points NaN.

    Raises ``InputError`` naming the file and the parameter (or frame and marker) at fault:
    unreadable file, no points, unknown unit, a rate that is not positive, duplicate labels.
    """
    import ezc3d

    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise InputError("file not found", file=file)
    try:
        c3d = ezc3d.c3d(file)
    except (RuntimeError, ValueError, IOError) as err:
        raise InputError(f"not a readable C3D file: {err}", file=file) from None
    labels = tuple(str(s).strip() for s in _parameter(c3d, "POINT", "LABELS", file))
    units = _parameter(c3d, "POINT", "UNITS", file)
    unit = str(units[0]).strip() if len(units) else ""
    if not unit:
        raise InputError("POINT:UNITS is empty: the file does not say its length unit", file=file,
                         field="POINT:UNITS")
    scale = metres_per_unit(unit, file, "POINT:UNITS")
    rate = float(np.asarray(_parameter(c3d, "POINT", "RATE", file)).reshape(-1)[0])
    if not np.isfinite(rate) or rate <= 0.0:
        raise InputError(f"POINT:RATE is {rate:g} Hz, not a positive rate", file=file, field="POINT:RATE")
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, M, T)
    if points.ndim != 3 or points.shape[1] == 0 or points.shape[2] == 0:
        raise InputError(f"no marker points (data shape {points.shape})", file=file, field="POINT")
    labels = labels[:points.shape[1]]
    if len(labels) != points.shape[1]:
        raise InputError(f"{points.shape[1]} points but {len(labels)} labels", file=file,
                         field="POINT:LABELS")
    xyz = np.transpose(points[:3], (2, 1, 0)).copy()  # (T, M, 3)
    residuals = c3d["data"].get("meta_points", {}).get("residuals")
    if residuals is not None:
        bad = np.transpose(np.asarray(residuals, dtype=float)[0], (1, 0)) < 0.0  # (T, M)
        xyz[bad] = np.nan
    xyz[np.isnan(xyz).any(axis=2)] = np.nan
    first = int(c3d["header"]["points"]["first_frame"])
    n = xyz.shape[0]
    markers = MarkerTrajectories(names=labels, positions_m=xyz * scale, times_s=np.arange(n) / rate,
                                 frame_numbers=first + np.arange(n), source=file, units=unit,
                                 up_axis=up_axis)
    check_plausible_size(markers)
    return markers


def write_c3d(path: Path | str, markers: MarkerTrajectories, units: str = "mm") -> None:
    """Write ``markers`` as a C3D file's points in ``units`` (float32, missing points as NaN with
    residual −1); the rate is the median one, the first frame the markers' first frame number."""
    import ezc3d

    scale = metres_per_unit(units)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [markers.rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(markers.names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    pts = np.ones((4, markers.n_markers, markers.n_frames))
    pts[:3] = np.transpose(markers.positions_m / scale, (2, 1, 0))
    c3d["data"]["points"] = pts
    residuals = np.zeros((1, markers.n_markers, markers.n_frames))
    residuals[0][np.transpose(markers.missing)] = -1.0
    c3d["data"]["meta_points"]["residuals"] = residuals
    c3d["header"]["points"]["first_frame"] = int(markers.frame_numbers[0])
    c3d.write(str(path))
