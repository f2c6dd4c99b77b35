"""The recorded walk's report (``stages.report.RECORDED_STAGE``, ``pipeline.report.recorded_walk_*``)
on the biped walk solved at N = 12 (converges in about 2 s): every gating criterion passes on the
optimised motion and fails on a copy corrupted where it looks, by the amount of the corruption;
the yardstick's and the field's rows read what the track stage gives (perturbed starts or not);
the stage writes its files; the ``biped`` chain ends with it.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import recorded_walk
from recorded_walk import needs_data

pytestmark = needs_data


class _Bar:
    def advance(self, *args, **kwargs):
        pass


class Ctx(recorded_walk.Ctx):
    """A silent stage context with progress bars and a report directory."""

    def __init__(self, report_dir: Path | None = None):
        self.report_dir = report_dir or Path(".")
        self.lines: list[str] = []

    def log(self, message):
        self.lines.append(message)

    @contextlib.contextmanager
    def progress(self, description, total=None):
        yield _Bar()


@pytest.fixture(scope="module")
def walk():
    """The chain's artefacts at N = 12 and a two-period yardstick run."""
    from stages import optimise, reduce, track
    e = recorded_walk.experiment()
    cycle = recorded_walk.stride(e)
    schedule = recorded_walk.schedule(e, cycle)
    basis = reduce.run_recorded(e.params["reduce"], {"import_markers": cycle}, Ctx())
    out = optimise.run_recorded(replace(e.params["optimise"], samples_per_cycle=12),
                                {"import_markers": cycle, "reduce": basis, "gait_schedule": schedule}, Ctx())
    assert out.optimised.converged
    tracking = track.run(replace(e.params["track"], cycles=2, perturbed_starts=0), {"optimise": out}, Ctx())
    return {"import_markers": cycle, "reduce": basis, "gait_schedule": schedule, "optimise": out,
            "track": tracking}


@pytest.fixture(scope="module")
def params():
    from pipeline.report.recorded_walk_part import RecordedReportParams
    return RecordedReportParams()


@pytest.fixture(scope="module")
def robot():
    from pipeline.robots.multibody import load_multibody
    return load_multibody("biped7")


def _evaluate(params, walk, trajectory=None, tracking="default", validation=None):
    from pipeline.optimise.trajectory import OptimiseOutput
    from pipeline.report.recorded_walk_criteria import evaluate_recorded_walk
    out = walk["optimise"]
    if trajectory is not None:
        out = OptimiseOutput(optimised=trajectory, baseline=out.baseline)
    return {c.id: c for c in evaluate_recorded_walk(params, walk["import_markers"], walk["gait_schedule"], out,
                                                    walk["track"] if tracking == "default" else tracking,
                                                    validation)}


def _copy(tr, **arrays):
    """The trajectory with the named arrays replaced by copies the caller then corrupts."""
    return replace(tr, **{k: np.array(getattr(tr, k), dtype=float, copy=True) for k in arrays})


def _interior_knot(tr, phase: int) -> int:
    a, b = int(tr.phase_start[phase]), int(tr.phase_end[phase])
    assert b - a >= 2
    return (a + b) // 2


def test_the_optimised_walk_meets_every_gating_row_but_the_field_it_does_not_have(walk, params, robot):
    c = _evaluate(params, walk)
    gating = [k for k, v in c.items() if v.gating]
    assert [k for k in gating if not c[k].passed] == ["pybullet.field.cycles"]
    assert math.isnan(c["pybullet.field.cycles"].value)
    assert "not built for this chain" in c["pybullet.field.cycles"].description
    assert {f"motion.torque.{m}" for m in robot.description.motor_joints} <= set(c)
    tr = walk["optimise"].optimised
    # recomputed, they agree with the optimiser's own checks
    assert c["motion.eom_residual_max"].value == pytest.approx(tr.checks["eom_residual_max"], abs=1e-10)
    assert c["motion.min_normal_force"].value == pytest.approx(tr.checks["min_normal_force_n"], abs=1e-12)
    for joint, rms in zip(robot.description.motion_joints, tr.checks["tracking_rms_rad"]):
        assert c[f"tracking.rms.{joint}"].value == pytest.approx(math.degrees(rms), abs=1e-9)
        assert not c[f"tracking.rms.{joint}"].gating
    assert c["motion.min_normal_force"].threshold == pytest.approx(tr.min_normal_force_n - 1e-6)


def test_an_acceleration_off_the_equations_of_motion_fails_the_residual_by_its_inertia(walk, params, robot):
    import pinocchio as pin
    tr = walk["optimise"].optimised
    k, i = 3, robot.index("right_knee")
    bad = _copy(tr, a=1)
    bad.a[k, i] += 1.0
    c = _evaluate(params, walk, bad)
    M = pin.crba(robot.model, robot.new_data(), tr.q[k])
    M = np.triu(M) + np.triu(M, 1).T
    assert not c["motion.eom_residual_max"].passed
    assert c["motion.eom_residual_max"].value == pytest.approx(np.abs(M[:, i]).max(), rel=1e-6)
    # a base acceleration: the base's rows, by the robot's mass
    bad = _copy(tr, a=1)
    bad.a[k, robot.base_index[0]] += 1.0
    c = _evaluate(params, walk, bad)
    mass = sum(robot.model.inertias[j].mass for j in range(robot.model.njoints))
    assert not c["motion.eom_residual_base"].passed
    assert c["motion.eom_residual_base"].value == pytest.approx(mass, rel=1e-6)


def test_a_motor_torque_changes_the_motor_rows_not_the_base_rows(walk, params):
    tr = walk["optimise"].optimised
    bad = _copy(tr, motor_torque_nm=1)
    bad.motor_torque_nm[5, 1] += 0.01
    c = _evaluate(params, walk, bad)
    assert c["motion.eom_residual_max"].value == pytest.approx(0.01, rel=1e-6)
    assert c["motion.eom_residual_base"].passed


def test_a_torque_past_its_limit_fails_that_motor_only(walk, params, robot):
    tr = walk["optimise"].optimised
    m = robot.description.motor_joints.index("right_knee")
    limit = robot.description.motors[m].torque_limit_nm
    bad = _copy(tr, motor_torque_nm=1)
    col = bad.motor_torque_nm[:, m]
    bad.motor_torque_nm[:, m] = col * (1.2 * limit / np.abs(col).max())
    c = _evaluate(params, walk, bad)
    assert not c["motion.torque.right_knee"].passed
    assert c["motion.torque.right_knee"].value == pytest.approx(1.2 * limit, rel=1e-12)
    assert all(c[f"motion.torque.{n}"].passed for n in robot.description.motor_joints if n != "right_knee")


def test_a_normal_force_below_f_min_fails_by_its_value(walk, params):
    tr = walk["optimise"].optimised
    names = list(tr.contact_names)
    k, c_ = _interior_knot(tr, 2), names.index("right_heel")      # mode 2: the right foot flat
    bad = _copy(tr, contact_forces_n=1)
    bad.contact_forces_n[k, c_, 1] = 0.5 * tr.min_normal_force_n
    c = _evaluate(params, walk, bad)
    assert not c["motion.min_normal_force"].passed
    assert c["motion.min_normal_force"].value == pytest.approx(0.5 * tr.min_normal_force_n)
    assert "right_heel" in c["motion.min_normal_force"].description
    # only 1e-6 N below f_min passes; 2e-6 N below fails
    ok = _copy(tr, contact_forces_n=1)
    ok.contact_forces_n[k, c_, 1] = tr.min_normal_force_n - 0.5e-6
    assert _evaluate(params, walk, ok)["motion.min_normal_force"].passed
    ok.contact_forces_n[k, c_, 1] = tr.min_normal_force_n - 2e-6
    assert not _evaluate(params, walk, ok)["motion.min_normal_force"].passed


def test_a_tangential_force_outside_the_cone_fails_by_its_excess(walk, params):
    tr = walk["optimise"].optimised
    names = list(tr.contact_names)
    k, c_ = _interior_knot(tr, 2), names.index("right_heel")
    fn = tr.contact_forces_n[k, c_, 1]
    bad = _copy(tr, contact_forces_n=1)
    bad.contact_forces_n[k, c_, 0] = (tr.friction_mu + 0.1) * fn
    c = _evaluate(params, walk, bad)
    assert not c["motion.friction_cone"].passed
    assert c["motion.friction_cone"].value == pytest.approx(0.1 * fn, rel=1e-9)
    # a roller (the flat foot's toe, mode 2) carries no tangential force at all
    k2, toe = _interior_knot(tr, 2), names.index("right_toe")
    assert walk["gait_schedule"].modes[2].kinds[walk["gait_schedule"].modes[2].contacts.index("right_toe")] == "roller"
    bad = _copy(tr, contact_forces_n=1)
    bad.contact_forces_n[k2, toe, 0] = 0.01
    assert _evaluate(params, walk, bad)["motion.friction_cone"].value == pytest.approx(0.01)


def test_a_force_on_a_point_off_the_floor_fails(walk, params):
    tr = walk["optimise"].optimised
    k, c_ = _interior_knot(tr, 2), list(tr.contact_names).index("left_toe")   # mode 2: the right foot alone
    bad = _copy(tr, contact_forces_n=1)
    bad.contact_forces_n[k, c_, 1] = 2.0
    c = _evaluate(params, walk, bad)
    assert not c["motion.inactive_force"].passed and c["motion.inactive_force"].value == pytest.approx(2.0)


def test_periodicity_is_modulo_the_travel_and_the_switches_follow_the_impact_map(walk, params, robot):
    tr = walk["optimise"].optimised
    c = _evaluate(params, walk, replace(tr, travel_m=tr.travel_m + 0.01))
    assert not c["motion.periodicity"].passed
    assert c["motion.periodicity"].value == pytest.approx(0.01, rel=1e-6)
    bad = _copy(tr, v=1)
    bad.v[int(tr.phase_start[2]), robot.index("right_knee")] += 0.1
    c = _evaluate(params, walk, bad)
    assert not c["motion.switch_impact_map"].passed
    assert c["motion.switch_impact_map"].value == pytest.approx(0.1, rel=1e-6)


def test_joint_limits_by_the_urdf(walk, params, robot):
    tr = walk["optimise"].optimised
    i = robot.index("left_knee")
    bad = _copy(tr, q=1)
    bad.q[4, i] = robot.upper[i] + 0.05
    c = _evaluate(params, walk, bad)
    assert not c["motion.joint_limits"].passed
    assert c["motion.joint_limits"].value == pytest.approx(0.05, rel=1e-9)
    assert "left_knee" in c["motion.joint_limits"].description


def test_a_held_point_that_drifts_or_moves_fails_and_a_point_under_the_floor_fails(walk, params, robot):
    tr = walk["optimise"].optimised
    k = _interior_knot(tr, 2)
    bad = _copy(tr, q=1)
    bad.q[k, robot.base_index[0]] += 1e-3            # the whole body 1 mm forward: the held heel slides
    c = _evaluate(params, walk, bad)
    assert not c["motion.hold_drift"].passed and c["motion.hold_drift"].value == pytest.approx(1e-3, rel=1e-6)
    bad = _copy(tr, v=1)
    bad.v[k, robot.base_index[0]] += 0.01
    c = _evaluate(params, walk, bad)
    assert not c["motion.hold_speed"].passed and c["motion.hold_speed"].value == pytest.approx(0.01, rel=1e-6)
    bad = _copy(tr, q=1)
    bad.q[k, robot.base_index[1]] -= 1.0             # one metre down: the swing foot under the floor
    c = _evaluate(params, walk, bad)
    assert not c["motion.inactive_clearance"].passed
    assert -1.0 <= c["motion.inactive_clearance"].value <= -0.9


def test_switch_instants_and_modes_against_the_schedule(walk, params):
    tr = walk["optimise"].optimised
    bad = _copy(tr, t_s=1)
    bad.t_s[int(tr.phase_start[2]):] += 1e-3
    c = _evaluate(params, walk, bad)
    assert not c["motion.switch_times"].passed and c["motion.switch_times"].value == pytest.approx(1e-3, rel=1e-6)
    c = _evaluate(params, walk, replace(tr, mode_names=tuple(reversed(tr.mode_names))))
    assert c["motion.schedule_modes"].value is False and not c["motion.schedule_modes"].passed
    assert math.isnan(c["motion.switch_times"].value) and not c["motion.switch_times"].passed
    assert not _evaluate(params, walk, replace(tr, converged=False))["motion.converged"].passed


def test_tracking_rows_are_informational_and_follow_the_angles(walk, params, robot):
    tr = walk["optimise"].optimised
    bad = _copy(tr, q=1)
    bad.q[:, robot.index("pitch")] += math.radians(10.0)
    c = _evaluate(params, walk, bad)
    assert not c["tracking.rms.pitch"].passed and not c["tracking.rms.pitch"].gating
    assert c["tracking.rms.pitch"].value > 9.5


def test_the_yardstick_reads_the_track_stage_with_or_without_perturbed_starts(walk, params):
    from pipeline.report.recorded_walk_part import RecordedReportParams
    tracking = walk["track"]
    c = _evaluate(params, walk)
    # two periods of the N = 12 walk: too few for the 10 cycles the row asks (1 or 2 walked)
    assert c["pybullet.yardstick.cycles"].value == tracking.result.cycles <= 2
    assert not c["pybullet.yardstick.cycles"].passed and not c["pybullet.yardstick.cycles"].gating
    assert "pybullet.yardstick.perturbed_survivors" not in c     # none asked, and the yardstick decides nothing
    gating = RecordedReportParams(yardstick_gating=True)
    assert math.isnan(_evaluate(gating, walk)["pybullet.yardstick.perturbed_survivors"].value)  # none run
    longer = replace(tracking, result=replace(tracking.result, cycles=12))
    assert _evaluate(params, walk, tracking=longer)["pybullet.yardstick.cycles"].passed
    assert _evaluate(gating, walk, tracking=tracking)["pybullet.yardstick.cycles"].gating
    runs = tuple(SimpleNamespace(result=SimpleNamespace(cycles=n)) for n in (12, 30, 10, 9, 11))
    with_perturbed = replace(longer, perturbed=runs, perturbation_seed=7, perturbation_fraction=0.1)
    row = _evaluate(params, walk, tracking=with_perturbed)["pybullet.yardstick.perturbed_survivors"]
    assert row.value == 4 and row.passed and "seed 7" in row.description
    row = _evaluate(RecordedReportParams(min_perturbed_survivors=5), walk,
                    tracking=with_perturbed)["pybullet.yardstick.perturbed_survivors"]
    assert not row.passed
    row = _evaluate(RecordedReportParams(min_perturbed_survivors=19), walk,
                    tracking=with_perturbed)["pybullet.yardstick.perturbed_survivors"]
    assert row.threshold == 5 and not row.passed      # 19 of 5 asked cannot be met: all 5 are asked


def _validation(field_cycles, clocked_cycles):
    from stages.validate_field import FieldValidation

    def walk_run(n, label):
        fell = n < 30
        return SimpleNamespace(label=label, cycles=n, speed_ratio=0.97,
                               run=SimpleNamespace(fell=fell, fall_time_s=0.63 * n if fell else float("nan"),
                                                   fall_reason="base pitch" if fell else ""))
    runs = {c: tuple(walk_run(n, "reference" if i == 0 else f"perturbed-{i}") for i, n in enumerate(cycles))
            for c, cycles in (("field", field_cycles), ("clocked", clocked_cycles))}
    return FieldValidation(robot="biped7", runs=runs, cycles_asked=30, perturbation_seed=11,
                           perturbation_fraction=0.1, perturbation_discarded=0, period_s=0.63,
                           travel_m=0.25)


def test_the_field_rows_gate_on_the_validate_field_runs(walk, params):
    c = _evaluate(params, walk, validation=_validation((12, 30, 3, 11, 10, 2), (29, 29, 28, 28, 29, 28)))
    assert c["pybullet.field.cycles"].gating and c["pybullet.field.cycles"].passed
    assert c["pybullet.field.cycles"].value == 12
    row = c["pybullet.field.perturbed_survivors"]
    assert row.gating and row.value == 3 and not row.passed and "seed 11" in row.description
    assert not c["pybullet.clocked.cycles"].gating and c["pybullet.clocked.perturbed_survivors"].value == 5
    c = _evaluate(params, walk, validation=_validation((9, 30, 30, 30, 30, 30), (29,) * 6))
    assert not c["pybullet.field.cycles"].passed and c["pybullet.field.perturbed_survivors"].passed
    c = _evaluate(params, walk)
    assert math.isnan(c["pybullet.field.cycles"].value) and not c["pybullet.field.cycles"].passed
    assert "not built for this chain" in c["pybullet.field.cycles"].description


def test_starts_that_could_not_be_drawn_count_as_fallen(walk, params):
    from dataclasses import replace
    # five asked, two drawn (the stance contacts of the other draws could not be put back), both walk
    validation = replace(_validation((30, 30, 30), (30, 30, 30)), perturbation_requested=5,
                         perturbation_unprojected=40)
    row = _evaluate(params, walk, validation=validation)["pybullet.field.perturbed_survivors"]
    assert (row.value, row.threshold, row.passed) == (2, 4, False)
    assert "only 2 of 5 could be drawn (40 draws" in row.description
    # none drawn: the row is still there, and fails
    validation = replace(_validation((30,), (30,)), perturbation_requested=5, perturbation_unprojected=100)
    row = _evaluate(params, walk, validation=validation)["pybullet.field.perturbed_survivors"]
    assert (row.value, row.threshold, row.passed) == (0, 4, False)


def _rerun() -> str | None:
    local = Path(sys.executable).parent / "rerun"
    return str(local) if local.exists() else shutil.which("rerun")


def test_the_report_stage_writes_its_files(walk, params, tmp_path):
    from pipeline.report.recorded_walk_recording import expected_entity_paths
    from stages.report import RECORDED_STAGE
    ctx = Ctx(tmp_path)
    manifest = RECORDED_STAGE.run(params, walk, ctx)
    names = set(manifest.files)
    assert {"report.md", "validation.json", "validation.xml", "run.rrd"} <= names
    figures = sorted(n for n in names if n.startswith("figures/"))
    assert figures == ["figures/fig4_6_convergence.png", "figures/fig5_14_joint_angles.png",
                       "figures/fig5_16_6_5_contact_forces.png", "figures/fig5_17_6_6_torques.png",
                       "figures/fig5_18_6_3_stick_figure.png", "figures/pybullet_starts.png",
                       "figures/sec4_2_2_svd.png", "figures/yardstick_joint_angles.png"]
    for name in names:
        assert (tmp_path / name).stat().st_size > 0
    doc = json.loads((tmp_path / "validation.json").read_text())
    assert doc["passed"] is False
    failed = [c["id"] for c in doc["criteria"] if c["gating"] and not c["passed"]]
    assert failed == ["pybullet.field.cycles"]
    assert doc["figures"]["yardstick"]["cycles"] == walk["track"].result.cycles
    assert doc["figures"]["optimiser"]["iterations"] == walk["optimise"].optimised.iterations
    suites = ET.parse(tmp_path / "validation.xml").getroot()
    assert suites.get("failures") == "1"
    text = (tmp_path / "report.md").read_text()
    assert "**FAIL**" in text and "After fig. 5.14" in text and "figs. 5.18 / 6.3" in text
    assert "not built for this chain" in text and "/tmp" not in text
    assert any("gating criteria met (FAIL)" in line for line in ctx.lines)
    if _rerun() is not None:
        env = {**os.environ, "RERUN_ANALYTICS": "false"}
        printed = subprocess.run([_rerun(), "rrd", "print", str(tmp_path / "run.rrd")], capture_output=True,
                                 text=True, env=env, timeout=60)
        assert printed.returncode == 0, printed.stderr
        expected = expected_entity_paths(walk["optimise"], walk["track"])
        assert "sim/track/motor/right_knee" in expected and "robot/optimised/contact/left_toe/normal" in expected
        missing = [p for p in expected if f"/{p}" not in printed.stdout + printed.stderr]
        assert missing == []


def test_a_clips_core_chain_reports_the_same_rows_on_the_schedule_the_motion_carries(walk, params, tmp_path):
    """``CLIP_CORE_STAGE`` has no recorded stride nor gait schedule: the schedule is the optimise
    output's, and only the rows comparing with a stride's retargeting (tracking) are left out."""
    from stages.report import CLIP_CORE_STAGE, RECORDED_STAGE
    clip = {k: v for k, v in walk.items() if k not in ("import_markers", "gait_schedule")}
    assert walk["optimise"].schedule is not None
    CLIP_CORE_STAGE.run(params, clip, Ctx(tmp_path / "clip"))
    RECORDED_STAGE.run(params, walk, Ctx(tmp_path / "walk"))
    rows = {name: {c["id"]: c for c in json.loads((tmp_path / name / "validation.json").read_text())["criteria"]}
            for name in ("clip", "walk")}
    assert set(rows["walk"]) - set(rows["clip"]) == {i for i in rows["walk"] if i.startswith("tracking.")} != set()
    assert all(rows["clip"][i]["value"] == rows["walk"][i]["value"] for i in rows["clip"])
    text = (tmp_path / "clip" / "report.md").read_text()
    assert text.startswith("# Core report") and "human's landmarks" not in text and "None" not in text


def test_the_biped_chain_ends_with_the_report():
    from stages import BIPED, report
    assert BIPED[-1] is report.RECORDED_STAGE and report.RECORDED_STAGE.name == "report"
    assert report.RECORDED_STAGE.inputs == ("import_markers", "reduce", "gait_schedule", "optimise",
                                            "validate_field", "hybrid_basin", "track")
    assert [s.name for s in BIPED] == ["import_markers", "reduce", "gait_schedule", "optimise",
                                       "fit_core_field", "validate_field", "hybrid_basin", "track", "report"]
    assert report.RECORDED_STAGE.sink


def test_the_robot_is_drawn_from_its_urdf_by_pinocchio(walk, robot):
    import pinocchio as pin
    from pipeline.report.robot_drawing import segment_plan, segments
    plan = segment_plan(robot)
    # the torso (its hips beside the pitch joint in y) through its centre of mass; each foot's sole
    assert "pitch body" in plan.labels and "left_toe–left_heel" in plan.labels
    assert not any(label.startswith(("slide_x", "slide_z")) for label in plan.labels)
    q = walk["optimise"].optimised.q[:3]
    s = segments(robot, q, plan)
    data = robot.new_data()
    pin.framesForwardKinematics(robot.model, data, q[2])
    toe = plan.labels.index("left_ankle→left_toe")
    np.testing.assert_allclose(s[2, toe, 1], data.oMf[robot.contact_frame["left_toe"]].translation, atol=1e-15)
    torso = plan.labels.index("pitch body")
    length = np.linalg.norm(s[:, torso, 1] - s[:, torso, 0], axis=1)
    pitch = robot.model.getJointId("pitch")
    np.testing.assert_allclose(length, 2 * np.linalg.norm(robot.model.inertias[pitch].lever))


def test_the_recording_holds_the_fields_run_in_its_own_lane(walk, tmp_path):
    from pipeline.report.recorded_walk_recording import expected_entity_paths, write_recorded_walk_recording
    if _rerun() is None:
        pytest.skip("no rerun executable")
    field_run = walk["track"].result.run          # any BulletRun of the robot stands in for the field's
    path = write_recorded_walk_recording(tmp_path / "run.rrd", walk["import_markers"], walk["optimise"],
                                         None, 200.0, field_run=field_run)
    printed = subprocess.run([_rerun(), "rrd", "print", str(path)], capture_output=True, text=True,
                             env={**os.environ, "RERUN_ANALYTICS": "false"}, timeout=60)
    assert printed.returncode == 0, printed.stderr
    expected = expected_entity_paths(walk["optimise"], None, field_run=field_run)
    assert "sim/field/joint/left_knee" in expected and not any(p.startswith("sim/track") for p in expected)
    assert [p for p in expected if f"/{p}" not in printed.stdout + printed.stderr] == []


def test_the_starts_figure_draws_every_controllers_runs_and_nothing_without_runs(walk, robot, tmp_path):
    from pipeline.report.recorded_walk_figures import FIG_STARTS, fig_starts
    assert fig_starts(None, None, robot, tmp_path, 10) == []
    out = fig_starts(_validation((30, 5, 30, 30, 30, 30), (29, 0, 28, 29, 29, 29)), walk["track"], robot,
                     tmp_path, 10)
    assert [name for name, _ in out] == [FIG_STARTS] and (tmp_path / FIG_STARTS).stat().st_size > 10_000
    assert "seed 11" in out[0][1] and "±0.1" in out[0][1]
