"""The clock-free field's robustness trials in PyBullet (``stages.validate_field``'s pushes and model
errors, ``pipeline.sim.core_pushes``) as report rows and a figure, for any robot description.

Rows (group "pybullet", gating: the project's robustness targets), only when the trials ran — a
``validate_field`` artefact without them (the trials are off by default) or none at all adds no
row, so a chain that does not ask for them is judged as before:

- ``pybullet.field.push_recovery.plus_x`` / ``.minus_x``: per direction of world x, the smallest
  over the push phases of the largest impulse recovered [N·s] (a lower bound, bracketed to
  ``push_max_ns / 2^push_iterations``), against ``[report] min_push_ns``; a phase whose unpushed
  run fell before the push time is NaN, which fails. When ``validate_field`` pushed at mid-stance
  too (``push_mid_stance``: the target's phases), these rows take the mid-stance phases, and
  ``pybullet.field.push_recovery.other_phases.plus_x`` / ``.minus_x`` the listed ones, informational.
  Each row says, at its weakest phase, what the pushes gave the body against its barrier to
  tipping over its stance point (``push_energy_text``);
- ``pybullet.field.model_errors``: model-error cases whose run walked ``field_min_cycles`` cycles,
  of the cases run; all are required.

And on the Pinocchio hybrid model (``stages.hybrid_basin``; group "hybrid", gating, only when its
starts ran):

- ``hybrid.field.cycles``: cycles the field completed from the first knot, against the stage's
  ``cycles``;
- ``hybrid.field.survivors``: random starts completing them, against ⌈``min_hybrid_fraction`` ×
  the starts asked for⌉ (starts that could not be drawn count as fallen); the row says the knot
  they were drawn at (``start_text``).

And one informational row for the perturbation box's corners (``hybrid_corner_criteria``; gating
False, only when the stage ran them): ``hybrid.field.corners``, the corners completing the cycles
against the corners (``pipeline.sim.box_corners``; a corner not run counts as not survived).

And one informational row per basin-map slice (``hybrid_slice_criteria``; gating False, only when
the stage ran slices): ``hybrid.field.slice.<a>.<b>`` (the coordinates, ":" as "_"), the grid
points completing the cycles against the grid points (survivors / grid points).

The figure (``fig_pushes``): the largest recovered and smallest failed impulse per phase and
direction, with the threshold.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.report.criteria import Criterion, criterion  # noqa: E402
from pipeline.report.figures import caption_title, save_figure  # noqa: E402

GROUP_PYBULLET = "pybullet"
GROUP_HYBRID = "hybrid"
FIG_PUSHES = "pybullet_pushes.png"
DIRECTIONS = ((1, "plus_x", "+x"), (-1, "minus_x", "−x"))


def _smallest(values: list[float]) -> float:
    """The smallest of ``values``; NaN when any is NaN or there are none."""
    if not values or any(math.isnan(v) for v in values):
        return float("nan")
    return float(min(values))


def push_energy_text(search: Any) -> str:
    """"; at φ 0.25 the body stood on right_foot …": the energy the weakest phase's pushes gave
    the body against its tipping barrier (``core_pushes.push_state_energy``); "" when not known."""
    e = getattr(search, "energy", None)
    if e is None:
        return ""
    parts = [f"{size:.3g} N·s ({label}) added {e.added_mj(int(search.direction) * size):.3g} mJ"
             for label, size in (("recovered", search.largest_recovered_ns), ("failed", search.smallest_failed_ns))
             if math.isfinite(size) and size > 0.0]
    way = "outward, towards tipping" if int(search.direction) * e.outward > 0 else "inward"
    return (f"; at φ {search.phase:g} the body stood on {e.contact} with {e.kinetic_mj:.3g} mJ of kinetic energy "
            f"and a barrier of {e.barrier_mj:.3g} mJ to tipping over it, pushed {way}: " + ", ".join(parts))


def push_timing_text(validation: Any) -> str:
    """When the pushes landed: "at run time (k + φ) T, k = 3" (the motion's clock) or "at the
    body's own phase φ (…), after k = 3 periods" (``validate_field``'s ``push_timing``)."""
    k = validation.push_after_cycles
    if getattr(validation, "push_timing", "clock") == "body":
        return (f"at the body's own phase φ (the first instant after k T, k = {k}, at which the unpushed run's "
                f"state passes the motion's cycle's phase φ: its nearest point on the cycle)")
    return f"at run time (k + φ) T, k = {k}"


def robustness_criteria(params: Any, validation: Any = None) -> list[Criterion]:
    """The push and model-error rows (module docstring); [] when the trials did not run.
    ``params``: ``min_push_ns`` [N·s], ``field_min_cycles``, ``robustness_gating`` (absent: true)."""
    if validation is None:
        return []
    gating = bool(getattr(params, "robustness_gating", True))
    out = []
    pushes = tuple(getattr(validation, "pushes", ()) or ())
    if pushes:
        step = float(validation.push_max_ns) / 2 ** int(validation.push_iterations)
        where = (f"the {'link ' + validation.push_link if validation.push_link else 'base link'}'s centre "
                 f"of mass, over one physics step {push_timing_text(validation)}, from the first knot")
        mids = tuple(s for s in pushes if getattr(s, "mid_stance", False))
        others = tuple(s for s in pushes if not getattr(s, "mid_stance", False))
        # with mid-stance pushes those gate (the target's phases) and the others are informational
        sets = ([("", mids, "the mid-stance phases (the middle of each phase standing on one point)", gating),
                 ("other_phases.", others, "the other phases (informational)", False)] if mids else
                [("", pushes, "the phases", gating)])
        for prefix, chosen, which, gates in sets:
            for d, key, name in DIRECTIONS:
                rows = [s for s in chosen if int(s.direction) == d]
                if not rows:
                    continue
                per = ", ".join(f"φ {s.phase:.3g}: {s.largest_recovered_ns:.3g}" for s in rows)
                weakest = min(rows, key=lambda s: (not math.isnan(s.largest_recovered_ns), s.largest_recovered_ns))
                out.append(criterion(
                    f"pybullet.field.push_recovery.{prefix}{key}",
                    f"PyBullet, the clock-free field pushed along {name} on {where}: the smallest over "
                    f"{which} of the largest impulse recovered (no fall, and the unpushed run's cycles less one "
                    f"walked in {validation.push_after_cycles + 1 + validation.recovery_cycles} periods), "
                    f"bisected on [0, {validation.push_max_ns:g}] N·s to {step:.3g} N·s ({per} N·s)"
                    + push_energy_text(weakest),
                    _smallest([float(s.largest_recovered_ns) for s in rows]), float(params.min_push_ns), ">=",
                    "N·s", GROUP_PYBULLET, gates))
    errors = tuple(getattr(validation, "model_errors", ()) or ())
    if errors:
        n_min = int(params.field_min_cycles)
        each = "; ".join(f"{r.label}: {r.cycles}" + (" (fell)" if r.run.fell else "") for r in errors)
        out.append(criterion(
            "pybullet.field.model_errors",
            f"PyBullet, the clock-free field from the first knot in a world it was not built on (masses "
            f"±{validation.mass_fraction:g} all together and the base link's alone, friction "
            f"±{validation.friction_fraction:g}): cases walking ≥ {n_min} cycles in {validation.cycles_asked} "
            f"periods, of {len(errors)} (cycles: {each})",
            sum(int(r.cycles >= n_min) for r in errors), len(errors), ">=", "cases", GROUP_PYBULLET, gating))
    return out


def start_text(knot: int) -> str:
    """Where the random starts were drawn, as a phrase: "the first knot" or "knot k (in the first
    phase)" (``perturbed_starts.start_knot``)."""
    return "the first knot" if not int(knot) else f"knot {int(knot)} (in the first phase)"


def redrawn_text(count: int) -> str:
    """The draws redrawn because they came to rest on an inactive point (``discard_resting``), as
    a clause for a survivor row; "" when none was."""
    return (f", {int(count)} redrawn as coming to rest on a point the first phase leaves inactive"
            if count else "")


def resting_split(runs: Sequence[Any], resting: Sequence[str], n_min: int, verb: str) -> str:
    """The survivors of ``runs`` (objects with ``label`` and ``cycles``) split by whether their start
    was put back resting on a point the first phase leaves inactive (``resting``: their labels); ""
    when none was. A resting start has that point's velocity zeroed: on the tap dancer at its first
    knot, both feet down and the base still, so it is not a perturbation of the orbit's state."""
    held = set(resting)
    on = [r for r in runs if r.label in held]
    if not on:
        return ""
    off = [r for r in runs if r.label not in held]
    return (f"; {len(on)} of them put back resting on a point the first phase leaves inactive (its "
            f"velocity zeroed), {sum(int(r.cycles >= n_min) for r in on)} of those {verb}, "
            f"{sum(int(r.cycles >= n_min) for r in off)} of the other {len(off)}")


def hybrid_criteria(params: Any, basin: Any = None) -> list[Criterion]:
    """The hybrid model's rows (module docstring); [] when no starts ran. ``params``:
    ``min_hybrid_fraction``, ``robustness_gating`` (absent: true; false leaves the survivors' row
    informational, not the first knot's)."""
    if basin is None or not basin.requested or basin.reference is None:
        return []
    n, ref = int(basin.cycles_asked), basin.reference
    fell = f"fell at {ref.fall_time_s:.2f} s: {ref.fall_reason}" if ref.fell else "no fall"
    field = (f"j {basin.horizon}, " if basin.horizon else "") + f"σ {basin.blend_width:g}, ε {basin.input_ridge:g}"
    out = [criterion("hybrid.field.cycles",
                     f"Pinocchio hybrid model, the clock-free field ({field}): cycles completed from the first "
                     f"knot, up to {n} ({fell})", int(ref.cycles), n, ">=", "cycles", GROUP_HYBRID, True)]
    falls: dict[str, int] = {}
    for o in basin.outcomes:
        if o.fell:
            falls[o.fall_kind] = falls.get(o.fall_kind, 0) + 1
    missing = basin.requested - len(basin.outcomes)
    stalled = sum(int(not o.fell and o.cycles < n) for o in basin.outcomes)
    out.append(criterion(
        "hybrid.field.survivors",
        f"Pinocchio hybrid model, the clock-free field ({field}): of {basin.requested} random starts (seed "
        f"{basin.seed}, every coordinate of the state at {start_text(getattr(basin, 'start_knot', 0))} within "
        f"±{basin.fraction:g} of its amplitude, kept on the stance contacts; {basin.discarded} draws "
        f"discarded inside the floor"
        + redrawn_text(getattr(basin, "resting_discarded", 0))
        + (f", {missing} not drawn ({basin.unprojected} whose contacts could not be put back): they count as "
           f"fallen" if missing else "")
        + f"), those completing {n} cycles (falls by kind: {falls or 'none'}; {stalled} ran {2 * n} periods "
        f"without a fall and without completing them"
        + resting_split(basin.outcomes, getattr(basin, "resting", ()), n, f"complete {n} cycles") + ")",
        int(basin.survivors(n)), int(math.ceil(float(params.min_hybrid_fraction) * basin.requested - 1e-9)),
        ">=", "runs", GROUP_HYBRID, bool(getattr(params, "robustness_gating", True))))
    return out


def hybrid_slice_criteria(basin: Any = None) -> list[Criterion]:
    """One informational row per basin-map slice of ``basin`` (module docstring); [] when none."""
    out = []
    for sl in tuple(getattr(basin, "slices", ()) or ()) if basin is not None else ():
        a, b = (c.replace(":", "_") for c in sl.coordinates)
        kinds = sl.kind_counts()
        out.append(criterion(
            f"hybrid.field.slice.{a}.{b}",
            f"Pinocchio hybrid model, the clock-free field: basin-map slice {sl.title} at "
            f"{start_text(getattr(sl, 'knot', 0))} "
            f"({len(sl.values_a)} × {len(sl.values_b)} grid over ±{sl.fraction:g} of the amplitudes, kept on "
            f"the stance contacts): survivors / grid points, completing {sl.cycles_asked} cycles (by kind: "
            f"{kinds or 'none'})",
            int(sl.survivors), int(sl.points), ">=", "grid points", GROUP_HYBRID, False))
    return out


def hybrid_corner_criteria(basin: Any = None) -> list[Criterion]:
    """The informational row of the perturbation box's corners (module docstring); [] when none
    ran."""
    box = getattr(basin, "corners", None) if basin is not None else None
    if box is None:
        return []
    joints = ", ".join(c.partition(":")[2] for c in box.coordinates[:len(box.coordinates) // 2])
    return [criterion(
        "hybrid.field.corners",
        f"Pinocchio hybrid model, the clock-free field: the {box.points} corners of the box ±{box.fraction:g} of "
        f"the amplitudes on the positions and velocities of {joints} at {start_text(box.knot)}, the other "
        f"coordinates at the orbit's, kept on the stance contacts: corners completing {box.cycles_asked} cycles "
        f"(by kind, not-run reasons included: {box.kind_counts() or 'none'})",
        int(box.survivors), int(box.points), ">=", "corners", GROUP_HYBRID, False)]


def fig_pushes(validation: Any, robot_name: str, out_dir: Path, min_push_ns: float) -> list[tuple[str, str]]:
    """Largest recovered (bars) and smallest failed (markers) impulse per phase and direction
    ([] when no pushes were run)."""
    pushes = tuple(getattr(validation, "pushes", ()) or ()) if validation is not None else ()
    if not pushes:
        return []
    phases = sorted({float(s.phase) for s in pushes})
    x = np.arange(len(phases))
    fig, ax = plt.subplots(figsize=(7.0, 3.9))
    for k, (d, _, name) in enumerate(DIRECTIONS):
        by_phase = {float(s.phase): s for s in pushes if int(s.direction) == d}
        ok = [by_phase[ph].largest_recovered_ns if ph in by_phase else np.nan for ph in phases]
        failed = [by_phase[ph].smallest_failed_ns if ph in by_phase else np.nan for ph in phases]
        at = x + (k - 0.5) * 0.38
        bars = ax.bar(at, np.nan_to_num(ok), 0.36, label=f"{name}: largest recovered")
        ax.plot(at, failed, "v", color=bars.patches[0].get_facecolor(), ms=6, label=f"{name}: smallest failed")
    ax.axhline(min_push_ns, color="k", ls="--", lw=0.8, label=f"target {min_push_ns:g} N·s")
    ax.axhline(validation.push_max_ns, color="0.6", ls=":", lw=0.8, label=f"largest tried {validation.push_max_ns:g} N·s")
    mid = {float(s.phase) for s in pushes if getattr(s, "mid_stance", False)}
    ax.set_xticks(x, [f"φ = {ph:.3g}" + ("\n(mid-stance)" if ph in mid else "") for ph in phases], fontsize=8)
    ax.set_ylabel("impulse [N·s]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.2 if mid else -0.1), ncol=3, frameon=False)
    caption = (f"PyBullet, {robot_name}: horizontal pushes on the clock-free field, "
               f"{push_timing_text(validation)}, bisected on [0, {validation.push_max_ns:g}] N·s in "
               f"{validation.push_iterations} halvings; recovered: no fall, and the unpushed run's cycles "
               f"less one walked in the {validation.push_after_cycles + 1 + validation.recovery_cycles} "
               f"periods run")
    caption_title(fig, caption)
    fig.tight_layout(rect=(0, 0, 1, 0.86))
    return save_figure(fig, out_dir, FIG_PUSHES, caption)
