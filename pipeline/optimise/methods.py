"""The conversion methods of the optimise stage, by name; each produces a ``RobotTrajectory``.

- ``sqp`` — the core: one hybrid transcription with hard constraints for any robot description
  and contact schedule, SQP on ProxSuite QPs (``hybrid_orbit``; the stage calls it directly,
  as its problem is posed from the contact schedule).

The thesis' methods are ``solve(problem, human, params, callback) -> RobotTrajectory`` on the
two-link ``OrbitProblem`` (robot, knot grid on the human's switches, human reference, limits),
each with its own params dataclass (the experiment's ``[optimise.thesis_ch…]`` table):
- ``thesis-ch4`` — polynomial state-space map and gradient descent (``thesis_ch4``, thesis ch. 4).
- ``thesis-ch5`` — angle and torque series, circulant pseudo-derivatives (``thesis_ch5``, ch. 5).
- ``thesis-ch6`` — acceleration series, integration matrices, null-space projection of the
  periodicity constraints (``thesis_ch6``, ch. 6).

The thesis methods satisfy the dynamics only approximately and do not model the impacts; their
trajectories carry the residuals as they are (``RobotTrajectory.checks``).
"""
from __future__ import annotations

from typing import Any, Callable

from pipeline.errors import UnknownNameError
from pipeline.mocap.motion import HumanMotion
from pipeline.optimise.orbit import OrbitProblem
from pipeline.optimise.thesis_ch4 import solve_ch4
from pipeline.optimise.thesis_ch5 import solve_ch5
from pipeline.optimise.thesis_ch6 import solve_ch6
from pipeline.optimise.trajectory import RobotTrajectory


SOLVERS: dict[str, Callable[..., RobotTrajectory]] = {
    "thesis-ch4": solve_ch4,
    "thesis-ch5": solve_ch5,
    "thesis-ch6": solve_ch6,
}


def names() -> tuple[str, ...]:
    """Every method: "sqp" (the core) and the thesis' methods."""
    return ("sqp",) + tuple(SOLVERS)


def solve(method: str, problem: OrbitProblem, human: HumanMotion, params: Any,
          callback: Callable | None = None) -> RobotTrajectory:
    """Run thesis method ``method`` with its params."""
    try:
        solver = SOLVERS[method]
    except KeyError:
        raise UnknownNameError("thesis method", method, tuple(SOLVERS)) from None
    return solver(problem, human, params, callback)
