"""Reader of DeepMimic motion clips (``pybullet_data/data/motions/humanoid3d_*.txt``).

A clip is JSON: ``{"Loop": "wrap" | "none", "Frames": [[44 numbers], …]}``. Each frame is
``[duration, root xyz, root quaternion, chest, neck, right hip, right knee, right ankle,
right shoulder, right elbow, left hip, left knee, left ankle, left shoulder, left elbow]``
with quaternions as ``w x y z`` (4 numbers) and the knees and elbows as one angle [rad]. The
skeleton is ``humanoid/humanoid.urdf`` loaded with ``globalScaling=0.25``, y up, positions in
metres (as ``pybullet_envs/deep_mimic/env/humanoid_stable_pd.py`` applies them).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pybullet_data

from pipeline.errors import InputError, UnknownNameError
from pipeline.mocap.importer import LOOP_MODES, MotionClip

SKELETON = "humanoid/humanoid.urdf"
"""The skeleton of every DeepMimic humanoid clip, relative to ``pybullet_data``."""
SKELETON_SCALE = 0.25
"""``globalScaling`` DeepMimic loads the skeleton with."""
MOTIONS_DIR = "data/motions"
"""Where the bundled clips are, relative to ``pybullet_data``."""
CLIP_PREFIX = "humanoid3d_"
"""Bundled clips in this format (the directory also holds a quadruped clip of another layout)."""

JOINTS: tuple[tuple[str, int], ...] = (
    ("chest", 4), ("neck", 4),
    ("right_hip", 4), ("right_knee", 1), ("right_ankle", 4), ("right_shoulder", 4), ("right_elbow", 1),
    ("left_hip", 4), ("left_knee", 1), ("left_ankle", 4), ("left_shoulder", 4), ("left_elbow", 1),
)
"""(joint name, numbers in a frame) in the frame layout; also the URDF's joint names."""


def _columns() -> tuple[str, ...]:
    cols = ["duration", "root.x", "root.y", "root.z", "root.qw", "root.qx", "root.qy", "root.qz"]
    for name, width in JOINTS:
        cols += [f"{name}.{c}" for c in ("qw", "qx", "qy", "qz")] if width == 4 else [f"{name}.angle"]
    return tuple(cols)


COLUMNS: tuple[str, ...] = _columns()
"""Field name of each of the 44 numbers of a frame, e.g. ``right_hip.qx``."""
FRAME_WIDTH = len(COLUMNS)  # 44
MIN_FRAMES = 4
"""Fewest frames accepted: fewer cannot describe a cycle."""
QUAT_ROUNDING_TOL = 1e-3
"""|‖q‖ − 1| up to this is rounding in the file: renormalised silently."""
DEFAULT_QUAT_NORM_TOL = 0.1
"""Default largest accepted |‖q‖ − 1| (renormalised with a warning above ``QUAT_ROUNDING_TOL``).

Linearly blended keyframes without renormalising give norms of cos(Δ/4) at the midpoint of two keys
Δ apart: 0.9 for Δ ≈ 100°; the bundled clips are off by up to 0.034 (cartwheel), 0.097 (spin), 0.12
(backflip), 0.19 (roll) and 0.42 (kick, a norm of 0.58, not a rounded unit quaternion)."""

_QUATS: tuple[tuple[str, int], ...] = (("root", 4),) + tuple(
    (name, COLUMNS.index(f"{name}.qw")) for name, width in JOINTS if width == 4)
"""(quaternion owner, column of its w)."""


def bundled_clips() -> tuple[str, ...]:
    """Names of the DeepMimic humanoid clips shipped in ``pybullet_data`` (e.g. ``humanoid3d_walk``)."""
    folder = Path(pybullet_data.getDataPath()) / MOTIONS_DIR
    return tuple(sorted(p.stem for p in folder.glob(f"{CLIP_PREFIX}*.txt")))


def locate_clip(name: str) -> Path:
    """Path of the bundled clip ``name`` (``humanoid3d_walk`` or ``humanoid3d_walk.txt``).

    Raises ``UnknownNameError`` listing the bundled clips.
    """
    stem = name[:-4] if name.endswith(".txt") else name
    available = bundled_clips()
    if stem not in available:
        raise UnknownNameError("DeepMimic clip", name, available)
    return Path(pybullet_data.getDataPath()) / MOTIONS_DIR / f"{stem}.txt"


def _display_name(path: Path) -> str:
    """``path`` relative to ``pybullet_data`` when it is a bundled file, else as given."""
    try:
        return path.resolve().relative_to(Path(pybullet_data.getDataPath()).resolve()).as_posix()
    except ValueError:
        return str(path)


def _where_json_broke(text: str, pos: int) -> tuple[int | None, str | None]:
    """(frame, field) being read at character ``pos`` of a clip's text, for a JSON error there."""
    key = text.find('"Frames"')
    if key < 0 or pos < key:
        return None, None
    depth, frame, column = 0, -1, 0
    for ch in text[key:pos]:
        if ch == "[":
            depth += 1
            if depth == 2:
                frame, column = frame + 1, 0
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 2:
            column += 1
    if depth <= 0:  # the frame list is closed: the problem is after it
        return None, None
    if depth == 1:  # between frames: the next frame is the one missing or broken
        return frame + 1, "Frames"
    return frame, (COLUMNS[column] if column < FRAME_WIDTH else "Frames")


def parse_frames(doc: object, file: str, quat_norm_tol: float = DEFAULT_QUAT_NORM_TOL
                 ) -> tuple[str, np.ndarray, tuple[str, ...]]:
    """Validate a decoded clip; returns (loop mode, (F, 44) frames with unit quaternions, w first,
    warnings).

    Quaternions whose norm is off 1 by at most ``quat_norm_tol`` are renormalised (a warning counts
    those off by more than ``QUAT_ROUNDING_TOL`` and names the worst); beyond it ``InputError``.
    Raises ``InputError`` naming ``file``, the frame and the field of the first problem found.
    """
    if not isinstance(doc, dict):
        raise InputError(f"expected a JSON object with keys 'Loop' and 'Frames', got {type(doc).__name__}",
                         file=file)
    if "Loop" not in doc:
        raise InputError("missing key 'Loop'", file=file, field="Loop")
    loop = doc["Loop"]
    if loop not in LOOP_MODES:
        raise InputError(f"unknown loop mode {loop!r}; valid choices: {', '.join(LOOP_MODES)}",
                         file=file, field="Loop")
    if "Frames" not in doc:
        raise InputError("missing key 'Frames'", file=file, field="Frames")
    frames = doc["Frames"]
    if not isinstance(frames, list):
        raise InputError(f"'Frames' must be a list of frames, got {type(frames).__name__}",
                         file=file, field="Frames")
    widths = {len(f) for f in frames if isinstance(f, list)}
    if len(widths) == 1 and FRAME_WIDTH not in widths and all(isinstance(f, list) for f in frames):
        width = widths.pop()
        raise InputError(f"every frame has {width} numbers, not the {FRAME_WIDTH} of the DeepMimic "
                         f"humanoid ({SKELETON}: duration, root position and quaternion, then "
                         f"{len(JOINTS)} joints): this looks like a clip of another skeleton (e.g. "
                         f"pybullet_data's laikago_walk.txt, a quadruped: duration, root position, "
                         f"root quaternion, 12 joint angles = 20 numbers)", file=file, field="Frames")
    if len(frames) < MIN_FRAMES:
        raise InputError(f"too few frames: expected at least {MIN_FRAMES}, got {len(frames)}",
                         file=file, field="Frames")
    out = np.empty((len(frames), FRAME_WIDTH))
    for k, frame in enumerate(frames):
        if not isinstance(frame, list):
            raise InputError(f"a frame must be a list of {FRAME_WIDTH} numbers, got {type(frame).__name__}",
                             file=file, frame=k, field="Frames")
        if len(frame) != FRAME_WIDTH:
            raise InputError(f"wrong frame width: expected {FRAME_WIDTH} numbers, got {len(frame)}",
                             file=file, frame=k, field="Frames")
        for c, value in enumerate(frame):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"non-numeric value {value!r}", file=file, frame=k, field=COLUMNS[c])
            if not math.isfinite(value):
                raise InputError(f"non-finite value {value!r}", file=file, frame=k, field=COLUMNS[c])
            out[k, c] = value
    last = len(frames) - 1
    for k, dt in enumerate(out[:, 0]):
        # the last frame may have zero duration: it is then the closing pose (DeepMimic's convention)
        if dt < 0.0 or (dt == 0.0 and k != last):
            raise InputError(f"frame duration must be positive, got {dt!r} s", file=file, frame=k,
                             field="duration")
    worst = (0.0, None, None, 1.0)  # (|norm − 1|, owner, frame, norm)
    off = 0
    for owner, col in _QUATS:
        norms = np.linalg.norm(out[:, col:col + 4], axis=1)
        err = np.abs(norms - 1.0)
        bad = np.nonzero(err > quat_norm_tol)[0]
        if bad.size:
            k = int(bad[0])
            raise InputError(f"quaternion of joint {owner} is not unit: norm {norms[k]:.6f} "
                             f"(off 1 by {err[k]:.4f} > quat_norm_tolerance {quat_norm_tol:g}; "
                             f"worst in the clip {err.max():.4f})", file=file, frame=k, field=owner)
        off += int(np.count_nonzero(err > QUAT_ROUNDING_TOL))
        k = int(np.argmax(err))
        if err[k] > worst[0]:
            worst = (float(err[k]), owner, k, float(norms[k]))
        out[:, col:col + 4] /= norms[:, None]
    warnings = ()
    if off:
        warnings = (f"{off} quaternions off unit norm by more than {QUAT_ROUNDING_TOL:g} renormalised; "
                    f"worst: frame {worst[2]} {worst[1]} norm {worst[3]:.4f}",)
    return loop, out, warnings


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(q[:, [1, 2, 3, 0]])


class DeepMimicImporter:
    """``MotionImporter`` of the DeepMimic JSON format.

    ``quat_norm_tolerance``: largest accepted |‖q‖ − 1| of a stored quaternion (renormalised).
    """

    def __init__(self, quat_norm_tolerance: float = DEFAULT_QUAT_NORM_TOL) -> None:
        self.quat_norm_tolerance = float(quat_norm_tolerance)

    def locate(self, name: str) -> Path:
        """Path of a bundled clip; see ``locate_clip``."""
        return locate_clip(name)

    def read(self, path: Path | str) -> MotionClip:
        """Read and validate a clip; every problem raises ``InputError`` naming file, frame and field."""
        path = Path(path)
        file = str(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise InputError("file not found", file=file) from None
        except (OSError, UnicodeDecodeError) as err:
            raise InputError(f"cannot read: {err}", file=file) from None
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as err:
            frame, field = _where_json_broke(text, err.pos)
            raise InputError(f"not valid JSON (truncated file?): {err.msg} at line {err.lineno} "
                             f"column {err.colno}", file=file, frame=frame, field=field) from None
        loop, frames, warnings = parse_frames(doc, file, self.quat_norm_tolerance)
        rotations: dict[str, np.ndarray] = {}
        col = 8
        for name, width in JOINTS:
            block = frames[:, col:col + width]
            rotations[name] = _wxyz_to_xyzw(block) if width == 4 else np.ascontiguousarray(block)
            col += width
        return MotionClip(
            source=_display_name(path),
            skeleton=SKELETON,
            skeleton_scale=SKELETON_SCALE,
            up_axis="y",
            frame_dt_s=frames[:, 0].copy(),
            root_position_m=frames[:, 1:4].copy(),
            root_orientation_xyzw=_wxyz_to_xyzw(frames[:, 4:8]),
            joint_names=tuple(name for name, _ in JOINTS),
            joint_rotations=rotations,
            loop=loop,
            warnings=warnings,
        )
