"""The conversion methods of the optimise stage, by name; each produces a ``RobotTrajectory``.

A method is ``solve(problem, human, settings, callback) -> RobotTrajectory`` on the same
``OrbitProblem`` (robot, knot grid on the human's switches, human reference, limits), so that
fit_field, simulate and report run on any method's result unchanged.

- ``sqp`` — direct transcription with hard constraints, SQP on ProxSuite QPs (``orbit``).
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
from pipeline.optimise import orbit
from pipeline.optimise.orbit import OrbitProblem
from pipeline.optimise.thesis_ch4 import solve_ch4
from pipeline.optimise.thesis_ch5 import solve_ch5
from pipeline.optimise.thesis_ch6 import solve_ch6
from pipeline.optimise.trajectory import RobotTrajectory


def _sqp(problem: OrbitProblem, human: HumanMotion, settings: Any,
         callback: Callable | None) -> RobotTrajectory:
    return orbit.solve_orbit(problem, settings, callback)


SOLVERS: dict[str, Callable[..., RobotTrajectory]] = {
    "sqp": _sqp,
    "thesis-ch4": solve_ch4,
    "thesis-ch5": solve_ch5,
    "thesis-ch6": solve_ch6,
}


def names() -> tuple[str, ...]:
    return tuple(SOLVERS)


def solve(method: str, problem: OrbitProblem, human: HumanMotion, settings: Any,
          callback: Callable | None = None) -> RobotTrajectory:
    """Run ``method`` with its settings (``SqpSettings`` for "sqp", the method's params otherwise)."""
    try:
        solver = SOLVERS[method]
    except KeyError:
        raise UnknownNameError("optimise method", method, names()) from None
    return solver(problem, human, settings, callback)
