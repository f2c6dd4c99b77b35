"""Claim: a robot is added by dropping two files — its URDF and its description — into a robot
folder; no Python changes. The test writes a tap-dance body on 0.06 m feet (URDF text from the
generator, as a user would write by hand) and its description into a temporary folder named by
``PIPELINE_ROBOTS_DIR``, and runs it through import → contact_schedule → optimise → fit_core_field →
validate_field with the command line."""
from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from pipeline.robots import tapdance_urdf
from pipeline.robots.description import RobotDescriptionError, read_description
from pipeline.robots.multibody import build_multibody

ROOT = Path(__file__).resolve().parents[1]


def _write_robot(folder: Path, name: str) -> None:
    body = replace(tapdance_urdf.BODIES["tapdance_small"], name=name, foot_spacing_m=0.06)
    (folder / f"{name}.urdf").write_text(tapdance_urdf.urdf_text(body), encoding="utf-8")
    (folder / f"{name}.toml").write_text(tapdance_urdf.description_text(body), encoding="utf-8")


def test_a_robot_dropped_in_as_two_files_runs_through_optimise_and_the_pybullet_validation(tmp_path):
    robots = tmp_path / "robots"
    robots.mkdir()
    _write_robot(robots, "tapdance_wide")
    for base in ("tapdance-small", "tapdance-small-quick"):
        source = ROOT / "assets" / "experiments" / f"{base}.toml"
        (tmp_path / source.name).write_text(source.read_text(encoding="utf-8"), encoding="utf-8")
    experiment = tmp_path / "wide.toml"
    experiment.write_text(
        'extends = "tapdance-small-quick"\n'
        '[optimise]\nrobot = "tapdance_wide"\n'
        '[validate_field]\ncycles = 4\nperturbed_starts = 1\n', encoding="utf-8")
    env = {**os.environ, "PIPELINE_ROBOTS_DIR": str(robots), "PIPELINE_CACHE_DIR": str(tmp_path / "cache"),
           "PIPELINE_REPORTS_DIR": str(tmp_path / "reports")}
    cli = [sys.executable, "-m", "pipeline.cli"]
    proc = subprocess.run(cli + ["run", str(experiment), "--until", "validate_field"], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    log = proc.stdout + proc.stderr
    assert "optimise (sqp, core): converged" in log
    assert "tapdance_wide" in log


def test_a_description_naming_a_missing_frame_is_refused_with_the_file_and_the_frames(tmp_path):
    _write_robot(tmp_path, "broken")
    path = tmp_path / "broken.toml"
    path.write_text(path.read_text().replace('frame = "left_foot"', 'frame = "left_fot"'))
    with pytest.raises(RobotDescriptionError, match=r"broken.toml: \[contacts.left_foot\] frame: "
                                                    r"unknown frame 'left_fot' \(did you mean 'left_foot'\?\)"):
        build_multibody(read_description(path))


def test_a_misspelt_key_in_a_description_suggests_the_right_one(tmp_path):
    _write_robot(tmp_path, "typo")
    path = tmp_path / "typo.toml"
    path.write_text(path.read_text().replace("torque_limit_nm", "torque_limit"))
    with pytest.raises(RobotDescriptionError, match=r"\[motors.head_joint\]: unknown key 'torque_limit' "
                                                    r"\(did you mean 'torque_limit_nm'\?\)"):
        read_description(path)
