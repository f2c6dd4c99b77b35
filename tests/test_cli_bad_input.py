"""Claims about bad input given to the real ``pipeline`` command: malformed motion files, unknown
names and bad parameters each end with a non-zero exit code and one message on stderr saying
where the problem is (file, frame, field; or file, table, key), never a traceback, and a failed
run leaves the cache exactly as it was."""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.experiment import list_experiments
from pipeline.mocap.deepmimic import COLUMNS, locate_clip
from pipeline.robots.registry import family_names
from stages.import_motion import REPO_ROOT

GOOD_EXPERIMENT = "tapdance-small-quick"


def pipeline_command() -> list[str]:
    script = Path(sys.executable).with_name("pipeline")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "pipeline.cli"]


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("cli-bad")
    return {**os.environ, "PIPELINE_CACHE_DIR": str(root / "cache"),
            "PIPELINE_REPORTS_DIR": str(root / "reports"), "RERUN_ANALYTICS": "false",
            "MPLBACKEND": "Agg", "COLUMNS": "1000"}


def pipeline(env: dict, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(pipeline_command() + list(args), env=env, cwd=Path(env["PIPELINE_CACHE_DIR"]).parent,
                          capture_output=True, text=True, timeout=120)


def cache_snapshot(env: dict) -> dict[str, str]:
    """Every file of the cache's content (objects and index) → its sha256. The empty lock files
    under ``locks/`` are coordination, not content, and are left out."""
    root = Path(env["PIPELINE_CACHE_DIR"])
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and p.relative_to(root).parts[0] != "locks"}


@pytest.fixture(scope="module")
def walk_doc() -> dict:
    return json.loads(locate_clip("humanoid3d_walk").read_text())


@pytest.fixture(scope="module")
def clips(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("clips")


def clip_reference(path: Path) -> tuple[str, str]:
    """(the clip path relative to the repository root, as an experiment file gives it; the file
    name the pipeline reports for it)."""
    rel = os.path.relpath(path, REPO_ROOT)
    assert not Path(rel).is_absolute() and len(Path(rel).parts) > 1
    return rel, str(REPO_ROOT / rel)


def experiment_file(directory: Path, name: str, body: str) -> Path:
    path = directory / f"{name}.toml"
    path.write_text(f'description = "bad-input test: {name}"\n\n{body}')
    return path


def import_experiment(directory: Path, name: str, clip: Path) -> tuple[Path, str]:
    rel, shown = clip_reference(clip)
    return experiment_file(directory, name, f'[import]\nclip = "{rel}"\nsamples_per_cycle = 50\n'), shown


@pytest.fixture(scope="module")
def cached_good_import(env, clips, walk_doc):
    """A good import in the cache before any bad run: the bundled clip by name, and a byte copy of
    it read through a relative path (so the relative-path route itself works)."""
    by_name = pipeline(env, "run", GOOD_EXPERIMENT, "--until", "import")
    assert by_name.returncode == 0, by_name.stderr
    copy = clips / "good_walk.txt"
    copy.write_bytes(locate_clip("humanoid3d_walk").read_bytes())
    exp, _ = import_experiment(clips, "good-copy", copy)
    by_path = pipeline(env, "run", str(exp), "--until", "import")
    assert by_path.returncode == 0, by_path.stderr
    snapshot = cache_snapshot(env)
    entries = [k for k in snapshot if k.startswith("index/") and not k.startswith("index/last-")]
    assert len(entries) == 2 and sum(k.startswith("objects/") for k in snapshot) == 2
    return snapshot


def _frames_text(frames: list) -> str:
    return '{"Loop": "wrap", "Frames": [\n' + ",\n".join(json.dumps(f) for f in frames) + "\n]}\n"


def _truncated(doc: dict) -> str:
    head = ",\n".join(json.dumps(f) for f in doc["Frames"][:10])
    return '{"Loop": "wrap", "Frames": [\n' + head + ",\n[0.033332, 0.5, 0.84"


def _narrow(doc: dict) -> str:
    frames = [list(f) for f in doc["Frames"]]
    frames[5] = frames[5][:-1]
    return _frames_text(frames)


def _nan(doc: dict) -> str:
    frames = [list(f) for f in doc["Frames"]]
    frames[7][COLUMNS.index("right_hip.qx")] = float("nan")
    return _frames_text(frames)  # json.dumps writes NaN, which Python's json reads back


def _non_unit(doc: dict) -> str:
    frames = [list(f) for f in doc["Frames"]]
    col = COLUMNS.index("left_ankle.qw")
    frames[3][col:col + 4] = [1.2 * v for v in frames[3][col:col + 4]]  # beyond the default 0.1 bound
    return _frames_text(frames)


BAD_CLIPS = {
    # name: (make text, frame, field, words of the message)
    "truncated": (_truncated, 10, "root.y", "not valid JSON"),
    "wrong-width": (_narrow, 5, "Frames", "wrong frame width: expected 44 numbers, got 43"),
    "nan": (_nan, 7, "right_hip.qx", "non-finite value nan"),
    "non-unit-quaternion": (_non_unit, 3, "left_ankle", "quaternion of joint left_ankle is not unit: norm 1.20000"),
}


@pytest.mark.parametrize("case", sorted(BAD_CLIPS))
def test_a_malformed_clip_fails_the_run_naming_file_frame_and_field(case, env, clips, walk_doc,
                                                                    cached_good_import):
    make, frame, field, words = BAD_CLIPS[case]
    clip = clips / f"{case}.txt"
    clip.write_text(make(walk_doc))
    exp, shown = import_experiment(clips, f"bad-{case}", clip)

    proc = pipeline(env, "run", str(exp))

    assert proc.returncode == 1, proc.stdout[-2000:]
    err = proc.stderr
    assert f"stage failed: file {shown}, frame {frame}, field {field}: " in err, err
    assert words in err
    assert "Traceback" not in err + proc.stdout
    # the run stopped at the first stage, and said so
    assert "✗ import  failed after" in proc.stdout
    assert "▶ reduce" not in proc.stdout
    failure = json.loads((Path(env["PIPELINE_REPORTS_DIR"]) / f"bad-{case}" / "failure.json").read_text())
    assert failure["stage"] == "import" and f"frame {frame}, field {field}" in failure["message"]
    # the cached good import is untouched: same index entries, same objects, same bytes
    assert cache_snapshot(env) == cached_good_import


def test_an_unknown_experiment_lists_the_valid_ones(env):
    proc = pipeline(env, "run", "no-such-experiment")
    assert proc.returncode == 2
    names = list_experiments()
    assert f"unknown experiment 'no-such-experiment'; valid choices: {', '.join(sorted(names))}" in proc.stderr
    assert {"tapdance-small", "tapdance-small-quick"} <= set(names)
    assert "Traceback" not in proc.stderr + proc.stdout


def test_an_unknown_robot_lists_the_valid_ones(env, clips, cached_good_import):
    exp = experiment_file(clips, "bad-robot", '[optimise]\nrobot = "nope"\n')
    proc = pipeline(env, "run", str(exp))
    assert proc.returncode == 2
    assert f"unknown robot 'nope'; valid choices: {', '.join(family_names('legged'))}" in proc.stderr, proc.stderr
    assert "tapdance_small" in family_names("legged") and "cartpole_small" not in family_names("legged")
    assert "Traceback" not in proc.stderr + proc.stdout
    assert cache_snapshot(env) == cached_good_import


def test_an_unknown_robot_names_the_experiment_file_and_table(env, clips):
    exp = experiment_file(clips, "bad-robot-where", '[optimise]\nrobot = "nope"\n')
    proc = pipeline(env, "run", str(exp))
    assert proc.returncode == 2
    assert f"{exp}: table [optimise]: unknown robot 'nope'" in proc.stderr, proc.stderr


def test_a_bad_parameter_names_the_file_the_table_and_the_key(env, clips, cached_good_import):
    exp = experiment_file(clips, "bad-samples", "[import]\nsamples_per_cycle = -3\n")
    proc = pipeline(env, "run", str(exp))
    assert proc.returncode == 2
    assert f"{exp}: table [import]: key 'samples_per_cycle' must be an integer ≥ 20, got -3 (int)" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert cache_snapshot(env) == cached_good_import


def test_a_misspelt_key_names_the_table_and_lists_the_valid_keys(env, clips):
    exp = experiment_file(clips, "bad-key", "[validate_field]\ncycle = 12\n")
    proc = pipeline(env, "run", str(exp))
    assert proc.returncode == 2
    assert f"{exp}: table [validate_field]: unknown key 'cycle'; valid keys: cycles, perturbed_starts," in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
