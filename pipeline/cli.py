"""The ``pipeline`` command: run, status, clean, list.

The command is the application: it loads an experiment with its stage chain (the registry
``stages.PIPELINES``, through ``pipeline.experiment``) and hands both to the engine, which knows
no stages of its own.

Every ``PipelineError`` ends the command with its message in red on stderr and exit code 2
(a ``StageFailure``: exit code 1, after the runner has printed its details); never a traceback.
"""
from __future__ import annotations

import os

os.environ.setdefault("RERUN_ANALYTICS", "false")
os.environ.setdefault("MPLBACKEND", "Agg")

from contextlib import contextmanager  # noqa: E402
from typing import Iterator, List, Optional  # noqa: E402

import typer  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.markup import escape  # noqa: E402
from rich.table import Table  # noqa: E402

from pipeline.errors import PipelineError, StageFailure  # noqa: E402

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Recorded motion → feasible robot motion → attractor controller, cached stage by stage.")
console = Console()
errors = Console(stderr=True)


@contextmanager
def _reported() -> Iterator[None]:
    try:
        yield
    except StageFailure as exc:
        errors.print(f"[red]stage failed: {escape(str(exc))}[/]", highlight=False)
        raise typer.Exit(1) from None
    except PipelineError as exc:
        errors.print(f"[red]{escape(str(exc))}[/]", highlight=False)
        raise typer.Exit(2) from None


@app.command("run")
def run_command(
    experiment: str = typer.Argument(..., help="experiment name (assets/experiments/<name>.toml) or path"),
    until: Optional[str] = typer.Option(None, "--until", help="stop after this stage"),
    force: List[str] = typer.Option([], "--force", help="rerun this stage even if cached (repeatable)"),
) -> None:
    """Bring an experiment's artefacts up to date, recomputing only stale stages."""
    from pipeline.engine import runner
    from pipeline.experiment import load_experiment

    with _reported():
        exp = load_experiment(experiment)
        runner.run(exp, until=until, force=tuple(force), stages=exp.stages, console=console)


@app.command("status")
def status_command(experiment: str = typer.Argument(..., help="experiment name or path")) -> None:
    """Each stage: fresh or stale, and why."""
    from pipeline.engine import runner
    from pipeline.experiment import load_experiment

    with _reported():
        exp = load_experiment(experiment)
        statuses = runner.status(exp, exp.stages)
    table = Table(title=f"status of {experiment}", header_style="bold")
    table.add_column("stage")
    table.add_column("state")
    table.add_column("reasons")
    table.add_column("key")
    for st in statuses:
        state = "[green]fresh[/]" if st.fresh else "[yellow]stale[/]"
        key = f"{st.cache_key[:10]}…" if st.cache_key else "—"
        table.add_row(st.stage, state, escape("\n".join(st.reasons)) or "—", key)
    console.print(table)


@app.command("clean")
def clean_command(everything: bool = typer.Option(False, "--all", help="wipe the whole cache")) -> None:
    """Remove leftovers of interrupted writes and unreferenced artefacts (``--all``: everything).
    Waits for running runs of the same cache to finish first."""
    from pipeline.engine import runner
    from pipeline.engine.store import ArtefactStore

    with _reported():
        store = ArtefactStore()
        report = store.clean(everything=everything,
                             waiting=lambda: console.print("waiting for running pipeline runs to finish…"))
        report_temps = runner.clean_reports(store=store)
    console.print(f"removed {report.temp_files} temp files, {report.objects} artefacts, "
                  f"{report.index_entries} index entries ({report.bytes_freed / 1e6:.1f} MB) "
                  f"from {store.root}; {report_temps} report temp files", highlight=False)


@app.command("list")
def list_command() -> None:
    """The experiments (with descriptions) and the stages."""
    from pipeline.experiment import list_experiments, load_experiment, pipeline_names, registry

    with _reported():
        exps = Table(title="experiments", header_style="bold")
        exps.add_column("name")
        exps.add_column("pipeline")
        exps.add_column("description")
        for name in list_experiments():
            try:
                exp = load_experiment(name)
                desc = exp.description + (f" (extends {exp.extends[0]})" if exp.extends else "")
                chain = exp.pipeline
            except PipelineError as exc:
                desc, chain = f"[red]invalid: {escape(str(exc))}[/]", "?"
            exps.add_row(name, chain, desc)
        console.print(exps)
        for chain in pipeline_names():
            st = Table(title=f"pipeline {chain}: stages, in order", header_style="bold")
            st.add_column("stage")
            st.add_column("version")
            st.add_column("inputs")
            for s in registry(chain):
                st.add_row(s.name + (" (sink)" if s.sink else ""), str(s.version), ", ".join(s.inputs) or "—")
            console.print(st)


def main() -> None:  # pragma: no cover - convenience for ``python -m pipeline.cli``
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
