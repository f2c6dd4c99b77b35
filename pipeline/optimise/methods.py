"""The conversion methods of the optimise stage, behind one interface.

A method is a ``Method``: its name, the params class it owns (the experiment's
``[optimise.<params_table>]`` table; ``None`` for the core SQP, whose settings are the
``[optimise]`` table's own), the problem it poses, and its solve function.

- ``sqp`` (problem "core") — one hybrid transcription with hard constraints for any robot
  description and contact schedule, SQP on sparse QPs (``hybrid_orbit.solve``).
- ``thesis-ch6`` (problem "sampled") — the acceleration series, integration matrices and the
  null-space projection of the periodicity constraints (``thesis_ch6``, thesis ch. 6) on n uniform
  samples of the same core problem (``sampled_cycle``): any robot description and schedule.
- ``thesis-ch5`` (problem "sampled") — position and torque series, circulant zero-phase
  pseudo-derivatives (``thesis_ch5``, ch. 5), on the same n uniform samples: any robot
  description and schedule.
- ``thesis-ch4`` (problem "sampled") — polynomial state-space map from the human state onto the
  robot's (q, v) and gradient descent (``thesis_ch4``, ch. 4), on the same n uniform samples: any
  robot description with nq = nv and a schedule in place.

A "sampled" method solves ``(cycle: SampledCycle, params, tracking, human_switch_times_s,
callback) -> (RobotTrajectory, KnotMotion)``; its params give n as ``samples`` (0: the stage's
knot intervals). The thesis' methods satisfy the dynamics only
approximately and do not model the impacts; their trajectories carry the residuals as they are
(``RobotTrajectory.checks``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal

from pipeline.errors import UnknownNameError
from pipeline.optimise.thesis_ch4 import Ch4Params, solve_ch4
from pipeline.optimise.thesis_ch5 import Ch5Params, solve_ch5
from pipeline.optimise.thesis_ch6 import Ch6Params, solve_ch6


@dataclass(frozen=True)
class Method:
    """One conversion method: ``name``; ``problem`` the problem it solves ("core" or "sampled");
    ``params_table`` the ``[optimise.…]`` sub-table of its params and ``params`` their
    class (``None`` for the core SQP); ``solve`` (``None`` for the core SQP, which the optimise
    stage runs through ``hybrid_orbit``)."""

    name: str
    problem: Literal["core", "sampled"]
    params_table: str | None = None
    params: type | None = None
    solve: Callable | None = None


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("sqp", "core"),
    Method("thesis-ch4", "sampled", "thesis_ch4", Ch4Params, solve_ch4),
    Method("thesis-ch5", "sampled", "thesis_ch5", Ch5Params, solve_ch5),
    Method("thesis-ch6", "sampled", "thesis_ch6", Ch6Params, solve_ch6),
)}


def names() -> tuple[str, ...]:
    """Every method's name, the core SQP first."""
    return tuple(METHODS)


def method(name: str) -> Method:
    """The method called ``name``."""
    try:
        return METHODS[name]
    except KeyError:
        raise UnknownNameError("optimise method", name, tuple(METHODS)) from None
