"""Contact kinds: what an active contact point holds, which forces it can push with, and their limits.

Each kind turns one active point into rows of the transcription (``pipeline.contact.mode_terms``):

- ``point`` — sticks while active: its world x is held where it touched down and its z on the
  floor (z = 0); force (λ_x, λ_z) with λ_z ≥ f_min and |λ_x| ≤ μ λ_z (the friction cone).
- ``roller`` — rolls or slides freely, no friction (the thesis' heel roller): z = 0 held; force
  λ_z ≥ f_min along the floor normal only.
- ``slide`` — Coulomb sliding in a given direction d = ±1 along world x: z = 0 held; force
  λ_z ≥ f_min normal and −d μ λ_z tangential (opposing the sliding velocity), and the sliding
  velocity d·ẋ ≥ 0 (it must slide the way the friction assumes).

Axes are world axes of the sagittal (x–z) plane: x = 0, z = 2 (indices of a world 3-vector). A
3-D contact kind (a 6-D foot) is a new entry here with its own rows; the transcription is
unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

from pipeline.errors import UnknownNameError

X, Z = 0, 2


@dataclass(frozen=True)
class ContactKind:
    """One kind of contact.

    Attributes:
        name: "point", "roller" or "slide".
        stick_axes: world axes held where the point touched down (position constant in a phase).
        floor_axes: world axes held at 0 (z: on the floor).
        force_axes: axes of the force variables (one λ per entry, in order).
        tangential_from_normal: for ``slide``: the tangential force along x is −d μ λ_z.
        impulse_axes: axes along which a touchdown impulse acts (the held axes).
        description: one line for reports.
    """

    name: str
    stick_axes: tuple[int, ...]
    floor_axes: tuple[int, ...]
    force_axes: tuple[int, ...]
    tangential_from_normal: bool
    description: str

    @property
    def held_axes(self) -> tuple[int, ...]:
        return self.stick_axes + self.floor_axes


KINDS: dict[str, ContactKind] = {
    "point": ContactKind("point", stick_axes=(X,), floor_axes=(Z,), force_axes=(X, Z),
                         tangential_from_normal=False,
                         description="sticks: x and z held, force in the friction cone"),
    "roller": ContactKind("roller", stick_axes=(), floor_axes=(Z,), force_axes=(Z,),
                          tangential_from_normal=False,
                          description="rolls freely: z held, normal force only"),
    "slide": ContactKind("slide", stick_axes=(), floor_axes=(Z,), force_axes=(Z,),
                         tangential_from_normal=True,
                         description="Coulomb sliding: z held, tangential force −d μ λ_z"),
}


def kind(name: str) -> ContactKind:
    """The contact kind ``name``; an unknown one lists the valid kinds."""
    try:
        return KINDS[name]
    except KeyError:
        raise UnknownNameError("contact kind", name, tuple(KINDS)) from None
