"""Robot names → URDF files in ``assets/robots`` and their physical parameters."""
from __future__ import annotations

from pathlib import Path

from pipeline.errors import UnknownNameError
from pipeline.robots.tapdance_urdf import BODIES, TapDanceBody

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets" / "robots"


def robot_names() -> tuple[str, ...]:
    """Every robot this project ships."""
    return tuple(sorted(BODIES))


def body(name: str) -> TapDanceBody:
    """The physical parameters of robot ``name``; unknown names list the valid ones."""
    try:
        return BODIES[name]
    except KeyError:
        raise UnknownNameError("robot", name, robot_names()) from None


def urdf_path(name: str) -> Path:
    """``assets/robots/<name>.urdf`` (the one file both Pinocchio and PyBullet load)."""
    body(name)
    return ASSETS_DIR / f"{name}.urdf"
