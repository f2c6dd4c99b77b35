"""The real-world check of the dynamics: vertical floor force from the recorded walk's kinematics
(a Winter-proportioned 7-link body of the subject's mass) against the trial's force plates.

Reads ``../shared/data/mocap/motion_capture_walk.trc`` and ``grf_walk.mot`` (OpenSim's gait
example, subject 85.07 kg), prints the inverse-kinematics fit, the gait events against the
plates and the RMS force error as a fraction of body weight (total, per foot) for the default
6 Hz cut-off and for 4–15 Hz, and saves ``reports/benchmarks/grf_check.png``.

    .venv/bin/python benchmarks/grf_check.py [--cutoff-hz 6] [--mass-kg 85.07]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.mocap.force_plates import read_force_plates  # noqa: E402
from pipeline.mocap.gait_events import detect_gait_events  # noqa: E402
from pipeline.mocap.grf_check import compare_vertical_grf  # noqa: E402
from pipeline.mocap.sagittal_ik import solve_sagittal_ik  # noqa: E402
from pipeline.mocap.trc import read_trc  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "mocap"
MAPPING = {"right_asis": "R.ASIS", "left_asis": "L.ASIS", "right_psis": "R.PSIS", "left_psis": "L.PSIS",
           "shoulder": ["R.Shoulder", "L.Shoulder"],
           **{f"{side}_{part}": f"{code}.{part.capitalize()}" for side, code in (("right", "R"), ("left", "L"))
              for part in ("knee", "ankle", "heel", "toe")}}


def plate_events(plates, side: str) -> tuple[np.ndarray, np.ndarray]:
    on = plates.force_n(side, "y") > 20.0
    edges = np.diff(on.astype(int))
    return plates.times_s[np.nonzero(edges == 1)[0] + 1], plates.times_s[np.nonzero(edges == -1)[0]]


def plot(c, path: Path) -> None:
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    bw = c.body_weight_n
    for ax, col, title in zip(axes, range(3), ("total", "right foot", "left foot")):
        ax.plot(c.times_s, c.plate_n[:, col] / bw, "k-", lw=1.5, label="force plates (6 Hz low-pass)")
        ax.plot(c.times_s, c.model_n[:, col] / bw, "C1--", lw=1.5, label="7-link inverse dynamics")
        ax.fill_between(c.times_s, 0, 1.4, where=~c.window, color="0.9", label="not compared")
        ax.set_ylabel(f"{title} [BW]")
        ax.set_ylim(-0.05, 1.4)
    axes[0].legend(loc="lower center", fontsize=8, ncol=3)
    axes[-1].set_xlabel("time [s]")
    rms = c.rms_fraction()
    fig.suptitle(f"Vertical floor force, recorded walk (85.07 kg): RMS error {rms['total']:.3f} BW "
                 f"(right {rms['right']:.3f}, left {rms['left']:.3f})", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cutoff-hz", type=float, default=6.0)
    ap.add_argument("--mass-kg", type=float, default=85.07)
    args = ap.parse_args()
    markers = read_trc(DATA / "motion_capture_walk.trc")
    plates = read_force_plates(DATA / "grf_walk.mot")
    ik = solve_sagittal_ik(markers, MAPPING)
    events = detect_gait_events(markers, MAPPING)
    g = ik.geometry
    print(f"sagittal plane: forward {np.round(ik.plane.forward, 5)} (file axes), hip off the plane "
          f"{ik.plane.lateral_rms_m * 1000:.1f} mm RMS")
    print(f"chain: hip→shoulder {g.torso_m:.3f} m, thigh {g.thigh_m:.3f} m, shank {g.shank_m:.3f} m")
    print(f"IK residual: RMS {ik.residual_rms_m * 1000:.2f} mm, max {ik.residual_m.max() * 1000:.1f} mm")
    for side in ("right", "left"):
        on, off = plate_events(plates, side)
        for kind, truth in (("heel_strike", on), ("toe_off", off)):
            found = events.times(side, kind)
            errs = [f"{(found[np.argmin(np.abs(found - t))] - t) * 1000:+.1f} ms" for t in truth]
            print(f"{side} {kind}: markers {np.round(found, 3).tolist()} s; plates {np.round(truth, 4).tolist()} s; "
                  f"error {', '.join(errs)}")
    for cutoff in sorted({4.0, 6.0, 8.0, 10.0, 15.0, args.cutoff_hz}):
        c = compare_vertical_grf(ik, events, plates, args.mass_kg, cutoff_hz=cutoff)
        rms, means = c.rms_fraction(), c.mean_fraction()
        print(f"cut-off {cutoff:4.1f} Hz: RMS/BW total {rms['total']:.4f}, right {rms['right']:.4f}, "
              f"left {rms['left']:.4f}; mean/BW model (trial) {means['model_trial']:.4f}, "
              f"model (window) {means['model_window']:.4f}, plates (window) {means['plate_window']:.4f}")
    c = compare_vertical_grf(ik, events, plates, args.mass_kg, cutoff_hz=args.cutoff_hz)
    t = c.times_s[c.window]
    print(f"compared over {t[0]:.2f}–{t[-1]:.2f} s ({int(c.window.sum())} frames)")
    out = ROOT / "reports" / "benchmarks" / "grf_check.png"
    plot(c, out)
    print(f"wrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
