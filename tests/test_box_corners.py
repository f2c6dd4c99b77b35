"""The perturbation box's corners as starts (``pipeline.sim.box_corners``), their run in
``stages.hybrid_basin`` and their report row, on the tap dancer's quick core motion
(``tapdance-small-quick`` up to optimise; knot 50 is the middle of its first phase)."""
from __future__ import annotations

from itertools import product
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.errors import ParamError
from pipeline.report.recorded_walk_robustness import hybrid_corner_criteria
from pipeline.sim.box_corners import BoxCorners, plan_corners
from stages import hybrid_basin
from stage_context import Context
from test_core_hybrid import Tap


@pytest.fixture(scope="module")
def tap(tmp_path_factory):
    return Tap(tmp_path_factory.mktemp("tap"))


def test_at_mid_stance_the_16_corners_of_tilt_and_head_are_placed_on_the_box(tap):
    plan = plan_corners(tap.mb, tap.motion, ("tilt", "head_joint"), 0.1, knot=50)
    assert plan.coordinates == ("q:tilt", "q:head_joint", "v:tilt", "v:head_joint") and plan.knot == 50
    assert [s.signs for s in plan.starts] == list(product((-1, 1), repeat=4))
    assert [s.label for s in plan.starts] == [f"corner-{i}" for i in range(1, 17)]
    assert all(s.status == "" for s in plan.starts) and len(plan.runs) == 16
    x_ref = np.concatenate([tap.motion.q[50], tap.motion.v[50]])
    assert np.array_equal(plan.center, x_ref[list(plan.indices)])
    for s in plan.starts:
        got = (np.concatenate([s.q0, s.v0])[list(plan.indices)] - plan.center) / (0.1 * plan.amplitude)
        # on the box to 0.1 %: the base (cheap to move) takes up what holding the stance foot asks
        assert np.abs(got - np.array(s.signs)).max() < 1e-3


def test_at_the_touchdown_knot_the_negative_tilt_corners_rest_on_the_lifting_foot_and_are_not_run(tap):
    plan = plan_corners(tap.mb, tap.motion, ("tilt", "head_joint"), 0.1, knot=0)
    status = {s.signs: s.status for s in plan.starts}
    assert all(status[s] == ("resting" if s[0] < 0 else "") for s in status)
    assert len(plan.runs) == 8


def test_a_box_names_at_most_four_distinct_joints_of_the_robot(tap):
    with pytest.raises(ParamError, match=r"\[hybrid_basin\] corners\[1\] names 'q:knee', not a coordinate of "
                                         r"tapdance_small.*its joints: slide_x, slide_z, tilt, head_joint"):
        plan_corners(tap.mb, tap.motion, ("tilt", "knee"), 0.1)
    with pytest.raises(ParamError, match="names a joint twice: tilt, tilt"):
        plan_corners(tap.mb, tap.motion, ("tilt", "tilt"), 0.1)
    with pytest.raises(ParamError, match=r"names 5 joints .*: at most 4 \(2\^\(2·4\) = 256 corners\)"):
        plan_corners(tap.mb, tap.motion, ("tilt", "head_joint", "slide_x", "slide_z", "tilt"), 0.1)
    assert plan_corners(tap.mb, tap.motion, (), 0.1) is None


def _outcome(label, cycles, fell=False, kind=""):
    return SimpleNamespace(label=label, cycles=cycles, fell=fell, fall_kind=kind, fall_reason=kind,
                           fall_time_s=1.0 if fell else float("nan"), duration_s=2.0)


def test_the_stage_runs_the_corners_in_the_random_starts_sweep_at_the_start_knot(tap, tmp_path, monkeypatch):
    calls = []

    def fake_sweep(fn, tasks, backend):
        calls.append([label for t in tasks for label, _, _ in t.starts])
        # corners with the head below the orbit's (sign −1 on q:head_joint) fall; the others survive
        return [[_outcome(label, 0, True, "joint") if label.startswith("corner") and (int(label[7:]) - 1) & 4 == 0
                 else _outcome(label, 3) for label, _, _ in t.starts] for t in tasks]

    monkeypatch.setattr(hybrid_basin, "run_task", lambda task: [_outcome("first knot", 3)])
    monkeypatch.setattr(hybrid_basin, "run_tasks", fake_sweep)
    params = hybrid_basin.HybridBasinParams(starts=2, cycles=3, perturbation_seed=3, start_phase_fraction=0.5,
                                            corners=("tilt", "head_joint"), slices=(("q:tilt", "v:tilt"),),
                                            slice_points=3)
    ctx = Context(tmp_path)
    out = hybrid_basin.run(params, ctx, optimise=SimpleNamespace(optimised=tap.motion, schedule=tap.schedule),
                           fit_core_field=SimpleNamespace(candidates=(tap.field,), field=tap.field),
                           validate_field=SimpleNamespace(chosen=0))
    (labels,) = calls                       # one sweep: random starts, then corners, then the grid
    assert labels[:2] == ["perturbed-1", "perturbed-2"] and labels[2:18] == [f"corner-{i}" for i in range(1, 17)]
    assert len(labels) == 2 + 16 + 9 and out.start_knot == 50 and out.slices[0].knot == 50
    box = out.corners
    assert isinstance(box, BoxCorners) and box.points == 16 and box.survivors == 8 and box.knot == 50
    assert box.kind_counts() == {"joint": 8} and list(box.survived) == [bool(s[1] > 0) for s in box.signs]
    assert any("box corners on tilt, head_joint (±0.1): 8 of 16 completed 3 cycles" in line for line in ctx.lines)
    (row,) = hybrid_corner_criteria(out)
    assert row.id == "hybrid.field.corners" and not row.gating and row.value == 8 and row.threshold == 16
    assert not row.passed and "positions and velocities of tilt, head_joint at knot 50 (in the first phase)" \
        in row.description
    assert hybrid_corner_criteria(None) == [] and hybrid_corner_criteria(SimpleNamespace(corners=None)) == []
