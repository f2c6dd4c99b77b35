"""Figures the reports share (matplotlib, Agg), each titled and captioned with its thesis figure
number, and how every report's figures are saved (``save_figure``, ``caption_title``).

Every ``fig_*`` function takes artefacts and an output directory, writes one PNG there and
returns ``[(filename, caption)]`` (filename relative to the directory). A figure whose data is
missing is still written, saying what is missing, so the report always has the same set of files.
"""
from __future__ import annotations

import os
import tempfile
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.optimise.trajectory import OptimiseOutput  # noqa: E402
from pipeline.reduce.basis import MotionBasis  # noqa: E402

FIG_CONVERGENCE = "fig4_6_convergence.png"
FIG_SVD = "sec4_2_2_svd.png"

CAPTIONS = {
    FIG_CONVERGENCE: "Fig. 4.6 — optimiser convergence",
    FIG_SVD: "Sec. 4.2.2 — SVD of the motion: singular values and cumulative energy",
}
"""Filename → caption; every caption starts with the thesis figure (or section) number."""

DPI = 110


def _save(fig: plt.Figure, out_dir: Path, name: str, detail: str = "") -> list[tuple[str, str]]:
    return save_figure(fig, out_dir, name, CAPTIONS[name] + (f" ({detail})" if detail else ""))


def caption_title(fig: plt.Figure, caption: str, width: int = 95) -> None:
    """The caption as the figure's title, wrapped to ``width`` characters."""
    fig.suptitle(textwrap.fill(caption, width), fontsize=8.5)


def save_figure(fig: plt.Figure, out_dir: Path, name: str, caption: str) -> list[tuple[str, str]]:
    """Write ``fig`` as ``out_dir/name`` atomically (readable by all), close it; [(name, caption)]."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=DPI, format="png")
        os.chmod(tmp, 0o644)  # mkstemp makes it owner-only; reports are for everyone to read
        os.replace(tmp, out_dir / name)
    finally:
        plt.close(fig)
        Path(tmp).unlink(missing_ok=True)
    return [(name, caption)]


def _title(fig: plt.Figure, name: str) -> None:
    fig.suptitle(CAPTIONS[name], fontsize=10)


def _missing(ax: plt.Axes, what: str) -> None:
    ax.text(0.5, 0.5, what, ha="center", va="center", transform=ax.transAxes, fontsize=9, color="gray")
    ax.set_xticks([])
    ax.set_yticks([])


def fig_convergence(optimise_output: OptimiseOutput, out_dir: Path) -> list[tuple[str, str]]:
    """Fig. 4.6: cost and constraint violation per optimiser iteration, log scale."""
    tr = optimise_output.optimised
    h = tr.history if isinstance(tr.history, dict) else {}
    fig, ax = plt.subplots(figsize=(7, 3.6))
    cost = np.asarray(h.get("cost", []), dtype=float).reshape(-1)
    viol = np.asarray(h.get("constraint_violation", []), dtype=float).reshape(-1)
    if cost.size == 0 and viol.size == 0:
        _missing(ax, f"no iteration history ({tr.method})")
        detail = "no iterations recorded"
    else:
        floor = 1e-300
        if cost.size:
            ax.semilogy(np.arange(cost.size), np.maximum(np.abs(cost), floor), "C3", label="|cost|")
        if viol.size:
            ax.semilogy(np.arange(viol.size), np.maximum(viol, floor), "C0", label="constraint violation")
        ax.set_xlabel("iteration")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
        detail = f"{tr.iterations} iterations, {'converged' if tr.converged else 'not converged'}"
    _title(fig, FIG_CONVERGENCE)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_CONVERGENCE, detail)


def fig_svd(basis: MotionBasis | None, out_dir: Path) -> list[tuple[str, str]]:
    """Thesis 4.2.2: singular values of the motion's samples and their cumulative energy, chosen rank marked."""
    fig, axes = plt.subplots(1, 2, figsize=(7, 3.2))
    if basis is None:
        for ax in axes:
            _missing(ax, "no SVD basis")
        detail = ""
    else:
        sv = np.asarray(basis.singular_values, dtype=float)
        idx = np.arange(1, sv.size + 1)
        axes[0].bar(idx, sv, color=["C3" if i <= basis.rank else "C7" for i in idx])
        axes[0].set_xlabel("index")
        axes[0].set_ylabel("singular value σ")
        axes[0].set_xticks(idx)
        axes[0].set_title(", ".join(str(v) for v in basis.variables), fontsize=7)
        axes[1].plot(idx, basis.energy, "o-", color="C0")
        axes[1].axhline(basis.energy_threshold, color="gray", ls="--", lw=0.9,
                        label=f"threshold {basis.energy_threshold:g}")
        axes[1].axvline(basis.rank, color="C3", ls=":", lw=1.0, label=f"rank {basis.rank}")
        axes[1].set_xlabel("rank")
        axes[1].set_ylabel("cumulative energy Σσ²≤i / Σσ²")
        axes[1].set_xticks(idx)
        axes[1].set_ylim(0, 1.05)
        axes[1].legend(fontsize=8, loc="lower right")
        for ax in axes:
            ax.grid(alpha=0.3)
        detail = f"rank {basis.rank} of {sv.size} at energy ≥ {basis.energy_threshold:g}"
    _title(fig, FIG_SVD)
    fig.tight_layout()
    return _save(fig, out_dir, FIG_SVD, detail)
