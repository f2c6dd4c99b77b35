"""Robot names → kinds, physical parameters and URDF files in ``assets/robots``.

Every robot belongs to one kind, and each kind has one URDF generator (the single source of its
masses and lengths):

    "tapdance"  the planar two-link pivot bodies (``tapdance_urdf``; the human two-link model too)
    "cartpole"  the cart–inverted pendulums of thesis appendix A.1–A.5 (``cartpole_urdf``)
    "two_mass"  the two-mass spring–damper chain of appendix A.6–A.10 (``two_mass_urdf``)

``python -m pipeline.robots.registry`` rewrites every file in ``assets/robots`` from the
generators (run it after changing a body; ``tests/test_assets.py`` fails until then).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Union

from pipeline.errors import UnknownNameError
from pipeline.robots import cartpole_urdf, tapdance_urdf, two_mass_urdf
from pipeline.robots.cartpole_urdf import CART_POLES, CartPoleBody
from pipeline.robots.tapdance_urdf import BODIES, TapDanceBody
from pipeline.robots.two_mass_urdf import TWO_MASSES, TwoMassBody

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets" / "robots"

Body = Union[TapDanceBody, CartPoleBody, TwoMassBody]
"""The parameters of any robot (which one: ``robot_kind``)."""

_KINDS: dict[str, tuple[dict, Callable[..., str]]] = {
    "tapdance": (BODIES, tapdance_urdf.urdf_text),
    "cartpole": (CART_POLES, cartpole_urdf.urdf_text),
    "two_mass": (TWO_MASSES, two_mass_urdf.urdf_text),
}
"""kind → (its bodies by name, its URDF generator)."""


def _check_unique_names() -> None:
    seen: dict[str, str] = {}
    for kind, (bodies, _) in _KINDS.items():
        for name in bodies:
            if name in seen:
                raise RuntimeError(f"robot name {name!r} is both a {seen[name]} and a {kind} body")
            seen[name] = kind


_check_unique_names()


def robot_kinds() -> tuple[str, ...]:
    """The kinds of robot this project ships: "tapdance", "cartpole", "two_mass"."""
    return tuple(_KINDS)


def robot_names(kind: str | None = None) -> tuple[str, ...]:
    """Every robot this project ships (sorted), or only those of ``kind``; an unknown kind lists
    the valid ones."""
    if kind is None:
        return tuple(sorted(name for bodies, _ in _KINDS.values() for name in bodies))
    if kind not in _KINDS:
        raise UnknownNameError("robot kind", kind, robot_kinds())
    return tuple(sorted(_KINDS[kind][0]))


def robot_kind(name: str) -> str:
    """The kind of robot ``name``; unknown names list the valid ones."""
    for kind, (bodies, _) in _KINDS.items():
        if name in bodies:
            return kind
    raise UnknownNameError("robot", name, robot_names())


def body(name: str) -> Body:
    """The physical parameters of robot ``name`` (the dataclass of its kind); unknown names list
    the valid ones."""
    return _KINDS[robot_kind(name)][0][name]


def urdf_path(name: str) -> Path:
    """``assets/robots/<name>.urdf`` (the one file both Pinocchio and PyBullet load)."""
    robot_kind(name)
    return ASSETS_DIR / f"{name}.urdf"


def generated_urdf(name: str) -> str:
    """The URDF text robot ``name``'s generator produces (what its file must hold, byte for byte)."""
    bodies, generator = _KINDS[robot_kind(name)]
    return generator(bodies[name])


def write_assets(directory: Path = ASSETS_DIR) -> tuple[Path, ...]:
    """Write every robot's generated URDF to ``directory/<name>.urdf``; returns the files written.

    Files of robots that no longer exist are left alone (the asset test reports them)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name in robot_names():
        path = directory / f"{name}.urdf"
        path.write_text(generated_urdf(name), encoding="utf-8", newline="\n")
        written.append(path)
    return tuple(written)


if __name__ == "__main__":
    for written_path in write_assets():
        print(f"wrote {written_path.name}")
