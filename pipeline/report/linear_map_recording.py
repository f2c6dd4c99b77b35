"""The Rerun recording (``run.rrd``) of a linear-map experiment: the bodies drawn in 3-D and every
state coordinate and input as scalars, on the timeline ``"t"`` (duration, seconds).

The source is drawn at world y = 0, the target under the mapped controller at y = 1 m and the
target under the unchanged controller (control) at y = 2 m, side by side in the x–z plane. A
cart–pendulum is its rail, its cart outline and its pole; the two-mass chain is its wall, the two
springs and the two blocks (at their rest places ``REST_X_M`` plus the displacements).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from pipeline.linear.map_runs import LinearMapSimulation, MappedRun
from pipeline.linear.models import LinearModels
from pipeline.linear.regulated_motion import RegulatedMotion
from pipeline.mapping.linear_map import LinearMap
from pipeline.report.recording import APP_ID, decimate, log_scalars, log_strips
from pipeline.robots.registry import body
from pipeline.robots.two_mass_urdf import BLOCK_SIZE_M, REST_X_M

LANES_M = {"own": 0.0, "mapped": 1.0, "unchanged": 2.0}

LINEAR_MAP_ENTITY_PATHS = {
    "/": "world frame, right-handed, z up (static view coordinates)",
    "reference/source/<state>": "Scalars: the source's regulated motion X_r, repeated each period [state unit]",
    "reference/target/<state>": "Scalars: its image T·X_r in the target's coordinates [state unit]",
    "sim/<controller>/reference_start/body": "LineStrips3D: the simulated body, controller = own | mapped | unchanged [m]",
    "sim/<controller>/<label>/<state>": "Scalars: each simulated state coordinate of every run [state unit]",
    "sim/<controller>/<label>/input": "Scalars: the applied (clipped) input [N]",
}
"""Entity path → what is logged there; <state> is the body's state name (y, theta, y1_dot…)."""


def _box(cx: np.ndarray, cz: float, half_x: float, half_z: float, lane: float) -> np.ndarray:
    """(T, 5, 3) closed rectangles in the x–z plane at world y = lane."""
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]], dtype=float)
    T = cx.shape[0]
    out = np.zeros((T, 5, 3))
    out[:, :, 0] = cx[:, None] + half_x * corners[None, :, 0]
    out[:, :, 1] = lane
    out[:, :, 2] = cz + half_z * corners[None, :, 1]
    return out


def body_strips(name: str, kind: str, x: np.ndarray, lane: float) -> np.ndarray:
    """(T, S, 5, 3) line strips drawing body ``name`` at states x (T, 4)."""
    T = x.shape[0]
    if kind == "cartpole":
        L = body(name).pole_length_m
        y, th = x[:, 0], x[:, 1]
        cart = _box(y, 0.0, 0.1, 0.04, lane)
        pole = np.zeros((T, 5, 3))
        tip = np.stack([y + L * np.sin(th), np.full(T, lane), L * np.cos(th)], axis=-1)
        base = np.stack([y, np.full(T, lane), np.zeros(T)], axis=-1)
        pole[:] = np.linspace(0, 1, 5)[None, :, None] * (tip - base)[:, None, :] + base[:, None, :]
        rail = np.zeros((T, 5, 3))
        rail[:, :, 0] = np.linspace(-1.0, 1.0, 5)[None, :]
        rail[:, :, 1] = lane
        rail[:, :, 2] = -0.04
        return np.stack([rail, cart, pole], axis=1)
    h = 0.5 * BLOCK_SIZE_M
    m1, m2 = REST_X_M[0] + x[:, 0], REST_X_M[1] + x[:, 1]
    wall = np.zeros((T, 5, 3))
    wall[:, :, 1] = lane
    wall[:, :, 2] = np.linspace(-0.1, 0.2, 5)[None, :]

    def spring(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        s = np.zeros((T, 5, 3))
        s[:, :, 0] = a[:, None] + np.linspace(0, 1, 5)[None, :] * (b - a)[:, None]
        s[:, :, 1] = lane
        s[:, :, 2] = h * np.array([0, 0.6, -0.6, 0.6, 0])[None, :] + h
        return s

    return np.stack([wall, spring(np.zeros(T), m1 - h), spring(m1 + h, m2 - h),
                     _box(m1, h, h, h, lane), _box(m2, h, h, h, lane)], axis=1)


def _run_path(run: MappedRun) -> str:
    return f"sim/{run.controller}/{'reference_start' if run.label == 'reference' else run.label}"


def write_linear_map_recording(path: Path, models: LinearModels, motion: RegulatedMotion, m: LinearMap,
                               sim: LinearMapSimulation, max_rate_hz: float = 100.0) -> Path:
    """Write ``run.rrd`` at ``path`` with the entities of ``LINEAR_MAP_ENTITY_PATHS``."""
    rec = rr.RecordingStream(APP_ID)
    rec.save(str(path))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    duration = max((float(r.rollout.t_s[-1]) for r in sim.runs if len(r.rollout.t_s)), default=motion.period_s)
    cycles = int(np.ceil(duration / motion.period_s))
    t_ref = (motion.t_s[None, :] + motion.period_s * np.arange(cycles)[:, None]).reshape(-1)
    keep = decimate(t_ref, max_rate_hz)
    for who, b, states in (("source", models.source, motion.x), ("target", models.target, m.map_state(motion.x))):
        tiled = np.tile(states, (cycles, 1))[keep]
        for i, name in enumerate(b.state_names):
            log_scalars(rec, f"reference/{who}/{name}", t_ref[keep], tiled[:, i])
    colors = {"own": [30, 160, 90], "mapped": [60, 110, 200], "unchanged": [200, 60, 60]}
    for run in sim.runs:
        b = models.source if run.controller == "own" else models.target
        t, x, u = run.rollout.t_s, run.rollout.x, run.rollout.u
        sel = decimate(t, max_rate_hz)
        base = _run_path(run)
        for i, name in enumerate(b.state_names):
            log_scalars(rec, f"{base}/{name}", t[sel], x[sel, i])
        finite = sel[np.isfinite(u[sel])]
        log_scalars(rec, f"{base}/input", t[finite], u[finite])
        if run.label == "reference":
            strips = body_strips(b.name, b.kind, x[sel], LANES_M[run.controller])
            per = strips.shape[1]
            log_strips(rec, f"{base}/body", t[sel], strips,
                       np.tile(np.array(colors[run.controller], dtype=np.uint8), (per, 1)), 0.006)
    rec.flush()
    rec.disconnect()
    return Path(path)
