"""Robot names → files: every robot is ``<name>.urdf`` plus its description ``<name>.toml``.

The registry finds robots by their descriptions (``pipeline.robots.description``) in the robot
folders: ``assets/robots`` and, before it, each folder listed in the environment variable
``PIPELINE_ROBOTS_DIR`` (``os.pathsep``-separated). Adding a robot is dropping its two files in one
of them: no Python changes.

Some shipped bodies are generated, each by its kind's generator (the single source of its masses
and lengths), which writes both files:

    "tapdance"  the planar two-link pivot bodies (``tapdance_urdf``; the human two-link model too)
    "cartpole"  the cart–inverted pendulums of thesis appendix A.1–A.5 (``cartpole_urdf``)
    "two_mass"  the two-mass spring–damper chain of appendix A.6–A.10 (``two_mass_urdf``)
    "biped"     the planar 7-link biped of thesis §5.4 (``biped7_urdf``)

A generator may also write further descriptions of one of its URDFs (``biped7_moonwalk``:
``biped7.urdf`` with its heels as rollers; ``biped7_urdf.DESCRIPTION_VARIANTS``): a robot of its
own name whose ``urdf`` names the body's file. Such a variant is a robot everywhere a name is
looked up; its generated files are its description only.

``python -m pipeline.robots.registry`` rewrites the generated files in ``assets/robots`` (run it
after changing a body; ``tests/test_assets.py`` fails until then).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Union

from pipeline.errors import UnknownNameError
from pipeline.robots import biped7_urdf, cartpole_urdf, tapdance_urdf, two_mass_urdf
from pipeline.robots.biped7_urdf import BIPEDS, DESCRIPTION_VARIANTS, Biped7Body
from pipeline.robots.cartpole_urdf import CART_POLES, CartPoleBody
from pipeline.robots.description import RobotDescription, read_description
from pipeline.robots.tapdance_urdf import BODIES, TapDanceBody
from pipeline.robots.two_mass_urdf import TWO_MASSES, TwoMassBody

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets" / "robots"
ROBOTS_DIR_ENV = "PIPELINE_ROBOTS_DIR"

Body = Union[TapDanceBody, CartPoleBody, TwoMassBody, Biped7Body]
"""The parameters of a generated robot (which kind: ``robot_kind``)."""

_KINDS: dict[str, tuple[dict, Callable[..., str], Callable[..., str]]] = {
    "tapdance": (BODIES, tapdance_urdf.urdf_text, tapdance_urdf.description_text),
    "cartpole": (CART_POLES, cartpole_urdf.urdf_text, cartpole_urdf.description_text),
    "two_mass": (TWO_MASSES, two_mass_urdf.urdf_text, two_mass_urdf.description_text),
    "biped": (BIPEDS, biped7_urdf.urdf_text, biped7_urdf.description_text),
}
"""kind → (its bodies by name, its URDF generator, its description generator)."""


def _check_unique_names() -> None:
    seen: dict[str, str] = {}
    for kind, (bodies, _, _) in _KINDS.items():
        for name in bodies:
            if name in seen:
                raise RuntimeError(f"robot name {name!r} is both a {seen[name]} and a {kind} body")
            seen[name] = kind
    for name in DESCRIPTION_VARIANTS:
        if name in seen:
            raise RuntimeError(f"robot name {name!r} is both a {seen[name]} body and a description variant")


_check_unique_names()


def robot_dirs() -> tuple[Path, ...]:
    """The folders searched for robots, first match wins: ``$PIPELINE_ROBOTS_DIR`` then assets."""
    extra = [Path(p) for p in os.environ.get(ROBOTS_DIR_ENV, "").split(os.pathsep) if p]
    return tuple(extra) + (ASSETS_DIR,)


def _described() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for folder in robot_dirs():
        for path in sorted(folder.glob("*.toml")):
            found.setdefault(path.stem, path)
    return found


def robot_kinds() -> tuple[str, ...]:
    """The kinds of generated robot this project ships: "tapdance", "cartpole", "two_mass", "biped"."""
    return tuple(_KINDS)


def robot_names(kind: str | None = None) -> tuple[str, ...]:
    """Every robot found in the robot folders (sorted), or only the generated ones of ``kind``;
    an unknown kind lists the valid ones."""
    if kind is None:
        return tuple(sorted(_described()))
    if kind not in _KINDS:
        raise UnknownNameError("robot kind", kind, robot_kinds())
    return tuple(sorted(_KINDS[kind][0]))


def family_files(family: str) -> dict[str, Path]:
    """{"robot <name>": URDF, "robot <name> description": TOML} of every robot of ``family``: the
    data files a stage declares when its robot comes from its input (a stage's ``files``)."""
    out = {}
    for name in family_names(family):
        out[f"robot {name}"] = urdf_path(name)
        out[f"robot {name} description"] = description_path(name)
    return out


def family_names(family: str) -> tuple[str, ...]:
    """Robots whose description says ``family = "<family>"`` ("legged" or "smooth")."""
    return tuple(sorted(name for name, path in _described().items()
                        if read_description(path).family == family))


def description_path(name: str) -> Path:
    """``<robot folder>/<name>.toml``; an unknown robot lists the valid ones."""
    found = _described()
    if name not in found:
        raise UnknownNameError("robot", name, tuple(found))
    return found[name]


def description(name: str) -> RobotDescription:
    """The checked description of robot ``name``."""
    return read_description(description_path(name))


def robot_kind(name: str) -> str:
    """The generator kind of a generated robot ``name``; unknown names list the valid ones."""
    for kind, (bodies, _, _) in _KINDS.items():
        if name in bodies:
            return kind
    raise UnknownNameError("generated robot", name, tuple(n for b, _, _ in _KINDS.values() for n in b))


def body(name: str) -> Body:
    """The physical parameters of generated robot ``name`` (the dataclass of its kind)."""
    return _KINDS[robot_kind(name)][0][name]


def urdf_path(name: str) -> Path:
    """The URDF robot ``name``'s description names (the one file Pinocchio and PyBullet load)."""
    return description(name).urdf


def generated_urdf(name: str) -> str:
    """The URDF text robot ``name``'s generator produces (what its file must hold, byte for byte)."""
    bodies, generator, _ = _KINDS[robot_kind(name)]
    return generator(bodies[name])


def generated_description(name: str) -> str:
    """The description text robot ``name``'s generator produces."""
    bodies, _, generator = _KINDS[robot_kind(name)]
    return generator(bodies[name])


def generated_names() -> tuple[str, ...]:
    """Every generated robot (sorted)."""
    return tuple(sorted(n for bodies, _, _ in _KINDS.values() for n in bodies))


def variant_names() -> tuple[str, ...]:
    """Every generated description variant (sorted): a further description of a body's URDF."""
    return tuple(sorted(DESCRIPTION_VARIANTS))


def generated_variant(name: str) -> str:
    """The description text of variant ``name`` (``biped7_urdf.DESCRIPTION_VARIANTS``)."""
    if name not in DESCRIPTION_VARIANTS:
        raise UnknownNameError("description variant", name, variant_names())
    body_name, kinds = DESCRIPTION_VARIANTS[name]
    bodies, _, generator = _KINDS[robot_kind(body_name)]
    return generator(bodies[body_name], name=name, kinds=kinds)


def write_assets(directory: Path = ASSETS_DIR) -> tuple[Path, ...]:
    """Write every generated robot's URDF and description, and every variant's description, to
    ``directory``; returns the files."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    files = [(f"{name}{suffix}", text) for name in generated_names()
             for suffix, text in ((".urdf", generated_urdf(name)), (".toml", generated_description(name)))]
    files += [(f"{name}.toml", generated_variant(name)) for name in variant_names()]
    for file_name, text in files:
        path = directory / file_name
        path.write_text(text, encoding="utf-8", newline="\n")
        written.append(path)
    return tuple(written)


if __name__ == "__main__":
    for written_path in write_assets():
        print(f"wrote {written_path.name}")
