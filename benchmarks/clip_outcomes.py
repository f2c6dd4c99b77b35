"""What becomes of every bundled DeepMimic clip (and the recorded trial) on the tap-dance chain.

For each of pybullet_data's 15 ``humanoid3d_*`` clips, the quadruped clip read by path and the
recorded TRC trial in ``../shared/data/mocap``: the import with `tapdance-small`'s params (the
check that refuses a clip, with its message, or the cycle it takes), and with ``--chain`` the
whole chain for every clip that imports (an experiment extending `tapdance-small` with that clip,
cached like any other run): how many gating criteria pass and which fail. Prints a Markdown table
and writes it to ``reports/benchmarks/clip_outcomes.md``.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import pybullet_data
from rich.console import Console

from pipeline.engine.runner import reports_root, run
from pipeline.errors import PipelineError
from pipeline.experiment import load_experiment
from pipeline.mocap.deepmimic import bundled_clips
from stages.import_motion import REPO_ROOT, ImportParams, import_motion

TRIAL = "../shared/data/mocap/motion_capture_walk.trc"
TRIAL_MARKERS = (
    'head_top = ["R.Shoulder", "L.Shoulder"]\nbelly = ["R.ASIS", "L.ASIS", "R.PSIS", "L.PSIS"]\n'
    'right_toe = "R.Toe"\nleft_toe = "L.Toe"\nright_heel = "R.Heel"\nleft_heel = "L.Heel"\n'
    'right_hip = ["R.ASIS", "R.PSIS"]\nleft_hip = ["L.ASIS", "L.PSIS"]\n')
"""The marker mapping of ``assets/experiments/tapdance-small-trc-walk.toml``."""


def cases() -> list[tuple[str, dict, str]]:
    """(label, import params, extra TOML of the [import] table) for every clip."""
    out = [(name.removeprefix("humanoid3d_"), {"clip": name}, f'clip = "{name}"\n') for name in bundled_clips()]
    laikago = Path(pybullet_data.getDataPath()) / "data" / "motions" / "laikago_walk.txt"
    out.append(("laikago_walk (by path)", {"clip": str(laikago)}, f'clip = "{laikago}"\n'))
    if (REPO_ROOT / TRIAL).is_file():
        markers = tomllib.loads(TRIAL_MARKERS)
        out.append(("recorded walk (TRC)", {"format": "trc", "clip": TRIAL, "markers": markers},
                    f'format = "trc"\nclip = "{TRIAL}"\n\n[import.markers]\n{TRIAL_MARKERS}'))
    return out


def _reason(err: Exception) -> str:
    text = str(err)
    return text.split(": ", 1)[1] if text.startswith("file ") and ": " in text else text


def import_outcome(params: dict) -> tuple[bool, str]:
    """(imported, what happened) with tapdance-small's import params and ``params``."""
    try:
        motion, s = import_motion(ImportParams(**params))
    except PipelineError as err:
        field = getattr(err, "field", None)
        return False, f"refused ({field}): {_reason(err)}" if field else f"refused: {_reason(err)}"
    amp = np.degrees(0.5 * np.ptp(motion.theta_rad, axis=0))
    warn = f"; {'; '.join(s['warnings'])}" if s["warnings"] else ""
    return True, (f"{s['cycle']} from frame {s['first_frame']}, {motion.period_s:.3f} s, θ1 ±{amp[0]:.1f}°, "
                  f"θ2 ±{amp[1]:.1f}°, {s['theta1_crossings']} θ1 crossings, stance agreement "
                  f"{motion.stance_agreement:.3f}{warn}")


def chain_outcome(label: str, import_toml: str, workdir: Path) -> str:
    """The whole tapdance chain on this clip: gating criteria passed, and the failed ones."""
    stem = "clip-" + "".join(c if c.isalnum() else "-" for c in label.split(" ")[0])
    base = REPO_ROOT / "assets" / "experiments" / "tapdance-small.toml"
    path = workdir / f"{stem}.toml"
    path.write_text(f'extends = "{base}"\ndescription = "clip outcome: {label}"\n\n[import]\n{import_toml}')
    try:
        run(load_experiment(path), console=Console(quiet=True))
    except PipelineError as err:
        return f"stage failed: {str(err).splitlines()[0][:200]}"
    doc = json.loads((reports_root() / stem / "validation.json").read_text())
    gating = [c for c in doc["criteria"] if c["gating"]]
    failed = [f"{c['id']} = {c['value']:.3g}" if isinstance(c["value"], float) else f"{c['id']} = {c['value']}"
              for c in gating if not c["passed"]]
    verdict = "PASS" if not failed else "FAIL"
    return f"{verdict}: {len(gating) - len(failed)}/{len(gating)} gating" + (f"; failed {', '.join(failed)}" if failed else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chain", action="store_true", help="run the whole chain on every clip that imports")
    args = ap.parse_args()
    lines = ["| clip | import (tapdance-small's [import]) |" + (" whole chain |" if args.chain else ""),
             "|---|---|" + ("---|" if args.chain else "")]
    with tempfile.TemporaryDirectory() as tmp:
        for label, params, toml in cases():
            ok, what = import_outcome(params)
            row = f"| {label} | {what.replace('|', '/')} |"
            if args.chain:
                row += f" {chain_outcome(label, toml, Path(tmp)) if ok else '—'} |"
            lines.append(row)
            print(row, flush=True)
    text = "\n".join(lines) + "\n"
    out = reports_root() / "benchmarks" / "clip_outcomes.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"\nwritten to {out}")


if __name__ == "__main__":
    main()
