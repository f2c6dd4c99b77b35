"""Stage ``linear_models``: the source and target bodies' linear models ẋ = A x + B u, from their
URDFs through Pinocchio's ABA derivatives at the equilibrium (thesis appendix A, A.3–A.5 and
A.8–A.10, which a test compares them with)."""
from __future__ import annotations

from typing import Annotated, Any, Mapping

from pipeline.engine.stage import Stage, StageContext
from pipeline.linear.models import LinearModels, linear_body
from pipeline.params import Check, stage_params
from pipeline.robots.registry import urdf_path
from pipeline.robots.smooth_system import smooth_names

SmoothBody = Annotated[str, Check(lambda: f"a smooth body; valid choices: {', '.join(smooth_names())}",
                                  lambda name: name in smooth_names())]
"""The name of a smooth (contact-free) body in ``assets/robots``."""


@stage_params("linear_models")
class LinearModelsParams:
    """``[linear_models]``: source, the body whose controller is designed (thesis: pendulum
    Small); target, the body it is carried to. Both must be smooth bodies of ``assets/robots``."""

    source: SmoothBody = "cartpole_small"
    target: SmoothBody = "cartpole_large"


def run(params: LinearModelsParams, inputs: Mapping[str, Any], ctx: StageContext) -> LinearModels:
    out = LinearModels(source=linear_body(params.source), target=linear_body(params.target))
    for role, b in (("source", out.source), ("target", out.target)):
        eig = ", ".join(f"{complex(e):.4g}" for e in b.eigenvalues)
        ctx.log(f"linear_models {role} {b.name}: eigenvalues [{eig}] 1/s; smallest scaled "
                f"controllability singular value {b.controllability_singular_values[-1]:.3g}")
    return out


def _files(params: LinearModelsParams) -> dict:
    return {f"robot {params.source}": urdf_path(params.source),
            f"robot {params.target}": urdf_path(params.target)}


STAGE = Stage(name="linear_models", version=1, params=LinearModelsParams, inputs=(),
              output=LinearModels, run=run, files=_files)
