"""A contact schedule from a walk's per-point contact tracks (heel and toe of each foot).

Each heel or toe track of the stride (``pipeline.mocap.walk_cycle``) switches at a strike (its
first frame down) and a lift-off (its last frame down). Switches closer together than
``min_mode_s`` are one switch: a cluster of them happens at its first strike (a touchdown is
where the impact is; a lift-off moves onto it), or at its first switch when it holds no strike; a
cluster within ``min_mode_s`` of the cycle's end joins the cycle's first instant. Between
switches the mode holds the points that are down, each foot as:

- heel or toe alone: that point, as its kind in ``lone_kinds`` (the robot description's default
  kind of the point; ``point`` when not given: sticks, friction cone) — the moonwalk's heels are
  ``roller``s (slide without friction);
- heel and toe (a flat foot): the point named by ``flat_stick`` is a ``point``, the other a
  ``roller`` (z held, normal force only), so the foot's three coordinates are held by three rows
  (two sticking points would hold the same x twice: rank-deficient rows); ``flat_stick = "both"``
  makes both points.

The schedule travels ``travel``: "forward" (the base's x advances by a free stride each cycle,
a walk) or "backward" (it retreats, the moonwalk).
"""
from __future__ import annotations

import numpy as np

from pipeline.contact.schedule import ContactMode, ContactSchedule
from pipeline.errors import InputError

FLAT_STICK = ("heel", "toe", "both")
TRAVELS = ("forward", "backward")


def _events(frame_t_s: np.ndarray, contact: np.ndarray, period_s: float) -> list[tuple[float, int, bool]]:
    """(time [s], track, down after it) of every switch of the cyclic (F, C) tracks, by time."""
    out = []
    for c in range(contact.shape[1]):
        for i in range(contact.shape[0]):
            before, now = bool(contact[i - 1, c]), bool(contact[i, c])
            if now and not before:
                out.append((float(frame_t_s[i]), c, True))
            elif before and not now:
                out.append((float(frame_t_s[i - 1]) % period_s, c, False))
    return sorted(out)


def _clusters(events, period_s: float, min_mode_s: float) -> list[tuple[float, list]]:
    groups: list[list] = []
    for e in events:
        if groups and e[0] - groups[-1][-1][0] < min_mode_s:
            groups[-1].append(e)
        else:
            groups.append([e])
    if len(groups) > 1 and period_s - groups[-1][-1][0] + groups[0][0][0] < min_mode_s:
        last = groups.pop()
        groups[0] = [(t - period_s, c, on) for t, c, on in last] + groups[0]
    out = []
    for g in groups:
        strikes = [t for t, _, on in g if on]
        out.append((strikes[0] if strikes else g[0][0], g))
    return out


def _mode(down: np.ndarray, points: tuple[str, ...], flat_stick: str, lone_kinds: dict) -> ContactMode:
    contacts, kinds = [], []
    sides = []
    for side in ("right", "left"):
        heel, toe = points.index(f"{side}_heel"), points.index(f"{side}_toe")
        on = [p for p in (heel, toe) if down[p]]
        if on:
            sides.append(side)
        for p in on:
            part = "heel" if p == heel else "toe"
            contacts.append(points[p])
            flat = len(on) == 2
            if flat:
                kinds.append("roller" if flat_stick not in (part, "both") else "point")
            else:
                kinds.append(lone_kinds.get(points[p], "point"))
    parts = []
    for side in sides:
        heel, toe = down[points.index(f"{side}_heel")], down[points.index(f"{side}_toe")]
        parts.append(f"{side} {'flat' if heel and toe else 'heel' if heel else 'toe'}")
    stance = 0 if len(sides) != 1 else (1 if sides[0] == "right" else -1)
    return ContactMode(name=" + ".join(parts), contacts=tuple(contacts), kinds=tuple(kinds),
                       slide_direction=tuple(0 for _ in contacts), stance=stance)


def gait_schedule(frame_t_s: np.ndarray, contact: np.ndarray, points: tuple[str, ...], period_s: float,
                  min_mode_s: float, flat_stick: str, source: str, lone_kinds: dict | None = None,
                  travel: str = "forward") -> ContactSchedule:
    """The schedule of the (F, C) tracks at frame times [s] over one cycle of ``period_s`` [s];
    the cycle's origin (t0 = 0) must be a switch (the stride starts at a strike). ``lone_kinds``:
    point → its kind when down alone on its foot (module docstring); ``travel``: "forward" or
    "backward"."""
    if flat_stick not in FLAT_STICK:
        raise ValueError(f"flat_stick {flat_stick!r}: one of {', '.join(FLAT_STICK)}")
    if travel not in TRAVELS:
        raise ValueError(f"travel {travel!r}: one of {', '.join(TRAVELS)}")
    lone_kinds = dict(lone_kinds or {})
    clusters = _clusters(_events(frame_t_s, contact, period_s), period_s, min_mode_s)
    if not clusters or abs(clusters[0][0]) > 1e-12:
        raise InputError("the stride does not start at a contact switch (cut it at a heel strike)",
                         file=source, field="contact")
    down = contact[-1].astype(bool).copy()
    modes, starts = [], []
    for t, group in clusters:
        for _, c, on in group:
            down[c] = on
        if not down.any():
            raise InputError(f"no foot is down from {t:.3f} s (robot clock): a walk has no flight "
                             f"phase", file=source, field="contact")
        modes.append(_mode(down, points, flat_stick, lone_kinds))
        starts.append(t)
    return ContactSchedule(period_s=float(period_s), t0_s=0.0, modes=tuple(modes),
                           start_s=np.array(starts), travel=travel, source=source)
