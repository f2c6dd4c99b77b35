"""Marker file formats by name: each reader returns a ``MarkerTrajectories`` in metres.

``MARKER_READERS`` maps a format to (reader, the format's usual vertical axis); a reader is
``read(path, up_axis, units) -> MarkerTrajectories`` (``units``: for formats that state none, BVH).
The modules load only when their format is used.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from pipeline.errors import UnknownNameError
from pipeline.mocap.marker_set import MarkerTrajectories


def _trc(path: Path, up_axis: str, units: str) -> MarkerTrajectories:
    from pipeline.mocap.trc import read_trc

    return read_trc(path, up_axis=up_axis)


def _c3d(path: Path, up_axis: str, units: str) -> MarkerTrajectories:
    from pipeline.mocap.c3d import read_c3d

    return read_c3d(path, up_axis=up_axis)


def _bvh(path: Path, up_axis: str, units: str) -> MarkerTrajectories:
    from pipeline.mocap.bvh import DEFAULT_UNITS, read_bvh

    return read_bvh(path, up_axis=up_axis, units=units or DEFAULT_UNITS)


MARKER_READERS: dict[str, tuple[Callable[[Path, str, str], MarkerTrajectories], str]] = {
    "trc": (_trc, "y"),   # OpenSim: Y up
    "c3d": (_c3d, "z"),   # Vicon, Qualisys and most C3D writers: Z up
    "bvh": (_bvh, "y"),   # BVH's convention: Y up
}
"""Format name → (reader, default up axis)."""


def read_markers(fmt: str, path: Path | str, up_axis: str | None = None, units: str = "") -> MarkerTrajectories:
    """Read marker file ``path`` of format ``fmt`` (``up_axis`` None: the format's convention;
    ``units``: the length unit of a format that states none, "" for its convention)."""
    try:
        reader, default_up = MARKER_READERS[fmt]
    except KeyError:
        raise UnknownNameError("marker format", fmt, tuple(MARKER_READERS)) from None
    return reader(Path(path), up_axis or default_up, units)
