"""BVH motion files (a joint hierarchy with per-frame channels) → ``MarkerTrajectories``.

The markers are the world positions of every joint (named as the joint) and of every End Site
(named ``<parent joint>.end``), by forward kinematics in float64: a joint's local transform is a
translation by its OFFSET plus its position channels, then its rotation channels composed in the
order listed (``Zrotation Xrotation Yrotation`` is R_z · R_x · R_y, angles in degrees); the world
transform is the parent's times the local one. BVH states no length unit (``units`` says it;
centimetres are the common convention) and is Y up by convention.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.mocap.marker_set import MarkerTrajectories, check_plausible_size, metres_per_unit

CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
DEFAULT_UNITS = "cm"


@dataclass
class _Joint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    first_channel: int = 0


class _Tokens:
    """Whitespace tokens of the HIERARCHY part, with the line each came from (for errors)."""

    def __init__(self, lines: list[str], file: str) -> None:
        self.items = [(tok, k + 1) for k, line in enumerate(lines) for tok in line.split()]
        self.i, self.file = 0, file

    def next(self, expect: str | None = None) -> str:
        if self.i >= len(self.items):
            raise InputError("the HIERARCHY ends early (truncated file?)", file=self.file, field="HIERARCHY")
        tok, line = self.items[self.i]
        self.i += 1
        if expect is not None and tok != expect:
            raise InputError(f"line {line}: expected {expect!r}, got {tok!r}", file=self.file, field="HIERARCHY")
        return tok

    def number(self) -> float:
        tok, line = self.items[min(self.i, len(self.items) - 1)]
        text = self.next()
        try:
            return float(text)
        except ValueError:
            raise InputError(f"line {line}: not a number: {tok!r}", file=self.file, field="OFFSET") from None


def _parse_joint(tokens: _Tokens, name: str, parent: int, joints: list[_Joint], n_channels: list[int]) -> None:
    tokens.next("{")
    tokens.next("OFFSET")
    joint = _Joint(name=name, parent=parent, offset=np.array([tokens.number() for _ in range(3)]))
    index = len(joints)
    joints.append(joint)
    while True:
        tok = tokens.next()
        if tok == "CHANNELS":
            count = int(tokens.number())
            joint.channels = [tokens.next() for _ in range(count)]
            for c in joint.channels:
                if c not in CHANNELS:
                    raise InputError(f"joint {name}: unknown channel {c!r}; known: {', '.join(CHANNELS)}",
                                     file=tokens.file, field=f"{name}.CHANNELS")
            joint.first_channel = n_channels[0]
            n_channels[0] += count
        elif tok == "JOINT":
            _parse_joint(tokens, tokens.next(), index, joints, n_channels)
        elif tok == "End":
            tokens.next("Site")
            tokens.next("{")
            tokens.next("OFFSET")
            joints.append(_Joint(name=f"{name}.end", parent=index,
                                 offset=np.array([tokens.number() for _ in range(3)])))
            tokens.next("}")
        elif tok == "}":
            return
        else:
            raise InputError(f"joint {name}: unexpected {tok!r}", file=tokens.file, field="HIERARCHY")


def _rotation(axis: str, angle_deg: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations about ``axis`` by ``angle_deg`` [deg]."""
    a = np.radians(angle_deg)
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    r[:, i, i] = 1.0
    r[:, j, j], r[:, j, k], r[:, k, j], r[:, k, k] = c, -s, s, c
    return r


def read_bvh(path: Path | str, up_axis: str = "y", units: str = DEFAULT_UNITS) -> MarkerTrajectories:
    """Read a BVH file; every joint and End Site becomes a marker [m] (see the module docstring).

    Raises ``InputError`` naming the file and the line, frame or channel at fault.
    """
    path = Path(path)
    file = str(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        raise InputError("file not found", file=file) from None
    scale = metres_per_unit(units, file, "units")
    try:
        motion_at = next(k for k, line in enumerate(lines) if line.strip() == "MOTION")
    except StopIteration:
        raise InputError("no MOTION section", file=file, field="MOTION") from None
    tokens = _Tokens(lines[:motion_at], file)
    tokens.next("HIERARCHY")
    tokens.next("ROOT")
    joints: list[_Joint] = []
    n_channels = [0]
    _parse_joint(tokens, tokens.next(), -1, joints, n_channels)
    frames, dt = _motion_header(lines[motion_at + 1:motion_at + 3], file)
    rows = [line for line in lines[motion_at + 3:] if line.strip()]
    if len(rows) != frames:
        raise InputError(f"'Frames: {frames}' but {len(rows)} rows of channels (truncated file?)",
                         file=file, field="Frames")
    data = np.empty((frames, n_channels[0]))
    for k, row in enumerate(rows):
        cells = row.split()
        if len(cells) != n_channels[0]:
            raise InputError(f"{len(cells)} numbers, the hierarchy has {n_channels[0]} channels",
                             file=file, frame=k, field="MOTION")
        for c, text in enumerate(cells):
            try:
                data[k, c] = float(text)
            except ValueError:
                raise InputError(f"not a number: {text!r}", file=file, frame=k,
                                 field=_channel_name(joints, c)) from None
        if not np.all(np.isfinite(data[k])):
            c = int(np.nonzero(~np.isfinite(data[k]))[0][0])
            raise InputError("not finite", file=file, frame=k, field=_channel_name(joints, c))
    positions = _forward_kinematics(joints, data)
    markers = MarkerTrajectories(names=tuple(j.name for j in joints), positions_m=positions * scale,
                                 times_s=np.arange(frames) * dt, frame_numbers=np.arange(frames),
                                 source=file, units=units, up_axis=up_axis)
    check_plausible_size(markers)
    return markers


def _motion_header(lines: list[str], file: str) -> tuple[int, float]:
    if len(lines) < 2 or not lines[0].strip().startswith("Frames:") or not lines[1].strip().startswith("Frame Time:"):
        raise InputError("MOTION must be followed by 'Frames: N' and 'Frame Time: dt'", file=file,
                         field="MOTION")
    try:
        frames = int(lines[0].split(":", 1)[1])
        dt = float(lines[1].split(":", 1)[1])
    except ValueError:
        raise InputError(f"unreadable {lines[0].strip()!r} / {lines[1].strip()!r}", file=file,
                         field="MOTION") from None
    if frames < 1 or not math.isfinite(dt) or dt <= 0.0:
        raise InputError(f"Frames {frames} and Frame Time {dt:g} s must be positive", file=file, field="MOTION")
    return frames, dt


def _channel_name(joints: list[_Joint], column: int) -> str:
    for j in joints:
        if j.first_channel <= column < j.first_channel + len(j.channels):
            return f"{j.name}.{j.channels[column - j.first_channel]}"
    return "MOTION"


def _forward_kinematics(joints: list[_Joint], data: np.ndarray) -> np.ndarray:
    """(T, J, 3) world positions of every joint (file units)."""
    t = data.shape[0]
    rot = np.zeros((len(joints), t, 3, 3))
    pos = np.zeros((len(joints), t, 3))
    for i, j in enumerate(joints):
        local_p = np.tile(j.offset, (t, 1))
        local_r = np.tile(np.eye(3), (t, 1, 1))
        for c, name in enumerate(j.channels):
            values = data[:, j.first_channel + c]
            if name.endswith("position"):
                local_p[:, "XYZ".index(name[0])] += values
            else:
                local_r = local_r @ _rotation(name[0], values)
        if j.parent < 0:
            pos[i], rot[i] = local_p, local_r
        else:
            pos[i] = pos[j.parent] + np.einsum("tij,tj->ti", rot[j.parent], local_p)
            rot[i] = rot[j.parent] @ local_r
    return np.transpose(pos, (1, 0, 2))


def write_marker_bvh(path: Path | str, markers: MarkerTrajectories, units: str = DEFAULT_UNITS) -> None:
    """Write ``markers`` as a BVH whose joints sit on the markers: a root at the origin and one
    joint per marker with three position channels (no rotations), numbers to 17 digits. Reading
    it back gives the markers (under their names) plus the root and the End Sites. No gaps."""
    if markers.missing.any():
        raise ValueError("a BVH cannot hold missing markers: fill the gaps first")
    scale = metres_per_unit(units)
    out = ["HIERARCHY", "ROOT origin", "{", "  OFFSET 0 0 0", "  CHANNELS 3 Xposition Yposition Zposition"]
    for name in markers.names:
        out += [f"  JOINT {name}", "  {", "    OFFSET 0 0 0", "    CHANNELS 3 Xposition Yposition Zposition",
                "    End Site", "    {", "      OFFSET 0 0 0", "    }", "  }"]
    out += ["}", "MOTION", f"Frames: {markers.n_frames}", f"Frame Time: {1.0 / markers.rate_hz:.17g}"]
    values = markers.positions_m / scale
    for k in range(markers.n_frames):
        out.append(" ".join(["0", "0", "0"] + [f"{v:.17g}" for v in values[k].reshape(-1)]))
    Path(path).write_text("\n".join(out) + "\n", encoding="utf-8")
