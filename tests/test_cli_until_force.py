"""``pipeline run EXP --until A --force B`` with B after A would not rerun B: the command refuses it,
saying why and what to do instead, before any stage runs or anything is written."""
from __future__ import annotations

import pytest
from typer.testing import CliRunner

from pipeline import cli

EXPERIMENT = "tapdance-small-quick"


@pytest.fixture(autouse=True)
def empty_cache(tmp_path, monkeypatch):
    """A fresh cache and reports folder, and a console wide enough for one-line messages."""
    monkeypatch.setenv("PIPELINE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PIPELINE_REPORTS_DIR", str(tmp_path / "reports"))
    monkeypatch.setenv("COLUMNS", "1000")


def test_forcing_a_stage_after_until_is_refused_before_anything_runs(tmp_path):
    result = CliRunner().invoke(cli.app, ["run", EXPERIMENT, "--until", "reduce", "--force", "validate_field"])
    assert result.exit_code == 2, result.output
    assert ("--force validate_field has no effect with --until reduce: validate_field runs after reduce; "
            "drop --force validate_field or run --until validate_field") in result.output
    assert "▶" not in result.output and "Traceback" not in result.output
    assert not (tmp_path / "reports").exists()
    assert not any(p.is_file() for p in (tmp_path / "cache").rglob("*"))


def test_a_misspelt_forced_stage_lists_the_stages(tmp_path):
    result = CliRunner().invoke(cli.app, ["run", EXPERIMENT, "--until", "reduce", "--force", "validate_feld"])
    assert result.exit_code == 2, result.output
    assert ("unknown stage 'validate_feld'; valid choices: baseline_field, contact_schedule, fit_core_field, "
            "hybrid_basin, import, optimise, reduce, report, track, validate_field") in result.output
