"""The motion-capture importer interface: a format reader returns a format-neutral ``MotionClip``.

Each joint-rotation format (DeepMimic JSON) provides one ``MotionImporter``; the registry
``IMPORTERS`` maps a format name to a factory of it, and ``get_importer`` looks one up. Marker
formats (TRC, C3D, BVH) read into ``MarkerTrajectories`` instead (``marker_readers.py``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from pipeline.errors import UnknownNameError

LOOP_MODES = ("wrap", "none")
"""``wrap``: the clip is one cycle, the last frame's duration leads back to frame 0; ``none``: one-shot."""


@dataclass(frozen=True)
class MotionClip:
    """A recorded motion as read from its file, before any reduction (format-neutral).

    Frame k is shown for ``frame_dt_s[k]`` seconds before frame k+1 (or, for a ``wrap`` loop, before
    frame 0 of the next cycle). A zero duration on the last frame means that frame is the cycle's
    closing pose, at the same instant as frame 0 of the next cycle.

    Fields (F = frames in the file, J = joints):
        source: the file, relative to ``pybullet_data`` for a bundled clip, else as given.
        skeleton: the skeleton the rotations apply to (for DeepMimic: ``humanoid/humanoid.urdf``,
            relative to ``pybullet_data``).
        skeleton_scale: uniform scale the skeleton is loaded with (DeepMimic: 0.25).
        up_axis: the world's vertical axis in the file's frame, ``"x"``, ``"y"`` or ``"z"``.
        frame_dt_s: (F,) frame durations [s].
        root_position_m: (F, 3) root (base) position in the file's world frame [m].
        root_orientation_xyzw: (F, 4) unit root quaternions, scalar last (PyBullet's order).
        joint_names: (J,) joint names in the skeleton's order.
        joint_rotations: joint name → (F, 4) unit quaternion, scalar last, for a spherical joint,
            or (F, 1) angle [rad] for a revolute joint; relative to the parent link.
        loop: one of ``LOOP_MODES``.
        warnings: what the reader repaired (e.g. renormalised quaternions: how many, the worst).
    """

    source: str
    skeleton: str
    skeleton_scale: float
    up_axis: str
    frame_dt_s: np.ndarray
    root_position_m: np.ndarray
    root_orientation_xyzw: np.ndarray
    joint_names: tuple[str, ...]
    joint_rotations: dict
    loop: str
    warnings: tuple[str, ...] = ()

    @property
    def n_frames(self) -> int:
        """F, the number of frames in the file."""
        return int(self.frame_dt_s.shape[0])

    @property
    def frame_t_s(self) -> np.ndarray:
        """(F,) start time of each frame [s]; frame 0 at 0."""
        return np.concatenate(([0.0], np.cumsum(self.frame_dt_s[:-1])))

    @property
    def duration_s(self) -> float:
        """Sum of all frame durations [s]: the cycle period of a ``wrap`` clip."""
        return float(np.sum(self.frame_dt_s))


class MotionImporter(Protocol):
    """Reads one motion file format."""

    def read(self, path: Path | str) -> MotionClip:
        """Read and validate ``path``; raises ``InputError`` naming the file, frame and field."""

    def locate(self, name: str) -> Path:
        """The path of a clip bundled with the format's library (e.g. in ``pybullet_data``).

        Raises ``UnknownNameError`` listing the available clips (none for formats without a library).
        """


def _deepmimic(**options) -> MotionImporter:
    from pipeline.mocap.deepmimic import DeepMimicImporter

    return DeepMimicImporter(**options)


IMPORTERS: dict[str, Callable[[], MotionImporter]] = {"deepmimic": _deepmimic}
"""Format name → factory of its importer (a factory so that a format's module loads only when used)."""


def get_importer(fmt: str, **options) -> MotionImporter:
    """The importer of format ``fmt`` built with ``options`` (e.g. ``quat_norm_tolerance``);
    raises ``UnknownNameError`` listing the known formats."""
    try:
        factory = IMPORTERS[fmt]
    except KeyError:
        raise UnknownNameError("motion format", fmt, tuple(IMPORTERS)) from None
    return factory(**options)
