"""One report stage for every chain: each chain of ``stages.PIPELINES`` ends with a stage that
``stages.report.report_stage`` made from that chain's ``ReportPart``, and the stage's run is the
same for all (a tiny fake part shows what it does with a part's pieces, directly and through the
engine)."""
from __future__ import annotations

import io
import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pytest
from rich.console import Console

from pipeline.engine import runner
from pipeline.engine.stage import FileManifest, Stage
from pipeline.experiment import Experiment, list_experiments, load_experiment
from pipeline.params import PositiveFinite, stage_params
from pipeline.report.criteria import criterion
from pipeline.report.part import ReportPart
from stages import PIPELINES
from stages.report import part_of, report_stage
from stage_context import Context

SHIPPED = {"tapdance": ("report", 2), "linear-map": ("report_linear_map", 1),
           "tapdance-map": ("report_structure_map", 3), "biped": ("report", 2)}
"""Each chain's report stage: the name (its experiment table) and version it has always had."""


# ----------------------------------------------------------------------------- the shipped chains


def test_every_chain_is_known_here():
    assert sorted(PIPELINES) == sorted(SHIPPED)


@pytest.mark.parametrize("chain", sorted(SHIPPED))
def test_every_chain_ends_with_a_report_stage_made_from_a_part(chain):
    stages = PIPELINES[chain]
    stage, part = stages[-1], part_of(stages[-1])
    assert isinstance(part, ReportPart)
    assert (stage.name, stage.version) == SHIPPED[chain]
    assert stage.sink and stage.output is FileManifest
    assert stage.params is part.params and part.params.params_table == stage.name
    assert [s.name for s in stages if part_of(s) is not None] == [stage.name]  # only the last one reports


@pytest.mark.parametrize("chain", sorted(SHIPPED))
def test_a_part_s_inputs_are_its_stage_s_inputs_and_stages_of_its_chain(chain):
    stages = PIPELINES[chain]
    stage, part = stages[-1], part_of(stages[-1])
    assert stage.inputs == part.inputs
    assert len(set(part.inputs)) == len(part.inputs)
    upstream = [s.name for s in stages[:-1]]
    assert set(part.inputs) <= set(upstream), sorted(set(part.inputs) - set(upstream))


def test_the_four_chains_have_four_parts_and_the_clip_s_shares_the_recorded_walk_s_params():
    parts = {chain: part_of(PIPELINES[chain][-1]) for chain in sorted(SHIPPED)}
    assert len({id(p) for p in parts.values()}) == 4 and len({p.params for p in parts.values()}) == 3
    clip, walk = parts["tapdance"], parts["biped"]
    assert clip.params is walk.params and clip.criteria is walk.criteria and clip.figures is walk.figures
    assert set(walk.inputs) - set(clip.inputs) == {"import_markers", "gait_schedule"}


def test_every_shipped_experiment_gives_its_report_stage_the_part_s_params():
    for name in list_experiments():
        exp = load_experiment(name)
        report = exp.stages[-1]
        assert isinstance(exp.params[report.name], part_of(report).params), name


def test_a_stage_name_that_is_not_the_params_table_is_refused():
    with pytest.raises(ValueError, match=r"read table \[report_fake\]"):
        report_stage(FAKE, name="report", version=1)


# ----------------------------------------------------------------------------- a fake part


@stage_params("report_fake")
class FakeParams:
    """``[report_fake]``: the largest error the fake run may have."""

    error_max: PositiveFinite = 1.0


@dataclass(frozen=True)
class Measured:
    """The fake upstream stage's output."""

    error: float


def _criteria(params, inputs):
    return [criterion("fake.error", "the measured error", inputs["measure"].error, params.error_max, "<=", "",
                      "fake"),
            criterion("fake.note", "an informational row, not met", 0.0, 1.0, ">=", "", "fake", gating=False)]


def _figures(params, inputs, fig_dir):
    (fig_dir / "fake.png").write_bytes(b"not really a png")
    return [("fake.png", "The fake figure.")]


def _key_figures(params, inputs, criteria, stage_seconds):
    return {"error": inputs["measure"].error, "criteria": len(criteria),
            "measure_seconds": stage_seconds.get("measure")}


def _recording(params, inputs, path):
    Path(path).write_bytes(b"fake recording")


def _markdown(params, inputs, path, experiment, created, criteria, figure_list, key_figures):
    lines = [f"# {experiment}", *(f"- {c.id}: {'pass' if c.passed else 'FAIL'}" for c in criteria),
             *(f"![{caption}](figures/{name})" for name, caption in figure_list), f"error {key_figures['error']}"]
    Path(path).write_text("\n".join(lines) + "\n")


FAKE = ReportPart(params=FakeParams, inputs=("measure",), criteria=_criteria, figures=_figures,
                  key_figures=_key_figures, recording=_recording, markdown=_markdown)
FAKE_STAGE = report_stage(FAKE, name="report_fake", version=1)


def test_the_stage_takes_its_params_and_inputs_from_the_part():
    assert part_of(FAKE_STAGE) is FAKE and FAKE_STAGE.params is FakeParams
    assert FAKE_STAGE.inputs == ("measure",) and FAKE_STAGE.sink and FAKE_STAGE.output is FileManifest


def test_a_failing_criterion_makes_the_report_say_failed(tmp_path):
    ctx = Context(tmp_path, "fake", {"measure": 2.5})
    manifest = FAKE_STAGE.run(FakeParams(error_max=0.1), {"measure": Measured(0.25)}, ctx)
    assert set(manifest.files) == {"report.md", "validation.json", "validation.xml", "run.rrd", "figures/fake.png"}
    doc = json.loads((tmp_path / "validation.json").read_text())
    assert doc["passed"] is False and doc["experiment"] == "fake"
    rows = {c["id"]: c for c in doc["criteria"]}
    assert rows["fake.error"]["passed"] is False and rows["fake.error"]["value"] == 0.25
    assert rows["fake.error"]["threshold"] == 0.1 and rows["fake.note"]["gating"] is False
    assert doc["figures"] == {"error": 0.25, "criteria": 2, "measure_seconds": 2.5}
    assert ET.parse(tmp_path / "validation.xml").getroot().get("failures") == "1"
    assert (tmp_path / "run.rrd").read_bytes() == b"fake recording"
    assert (tmp_path / "report.md").read_text() == ("# fake\n- fake.error: FAIL\n- fake.note: FAIL\n"
                                                    "![The fake figure.](figures/fake.png)\nerror 0.25\n")
    assert ctx.lines[0] == "report_fake: 0/1 gating criteria met (FAIL)"
    assert "report_fake: failed fake.error = 0.25 (required <= 0.1)" in ctx.lines
    assert "report_fake: informational, not met fake.note = 0.0 (required >= 1.0)" in ctx.lines
    assert ctx.lines[-1] == f"report_fake: wrote 5 files into {tmp_path.name}/"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures", "report.md", "run.rrd", "validation.json",
                                                          "validation.xml"]


def test_the_same_part_within_its_threshold_passes(tmp_path):
    FAKE_STAGE.run(FakeParams(error_max=0.5), {"measure": Measured(0.25)}, Context(tmp_path, "fake", {"measure": 2.5}))
    doc = json.loads((tmp_path / "validation.json").read_text())
    assert doc["passed"] is True                         # the informational row not met does not decide
    assert [c["id"] for c in doc["criteria"] if not c["passed"]] == ["fake.note"]
    assert ET.parse(tmp_path / "validation.xml").getroot().get("failures") == "0"


def run_measure(params, inputs, ctx):
    return Measured(0.25)


def test_the_engine_runs_a_report_stage_made_from_a_part(tmp_path, monkeypatch):
    monkeypatch.setenv("PIPELINE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PIPELINE_REPORTS_DIR", str(tmp_path / "reports"))
    stages = (Stage("measure", 1, FakeParams, (), Measured, run_measure), FAKE_STAGE)
    exp = Experiment(name="fake", description="fake", path=Path("fake.toml"),
                     params={"measure": FakeParams(), "report_fake": FakeParams(error_max=0.1)})
    console = Console(file=io.StringIO(), width=200)
    first = runner.run(exp, stages=stages, console=console)
    assert first.recomputed == ("measure", "report_fake")
    doc = json.loads((tmp_path / "reports" / "fake" / "validation.json").read_text())
    assert doc["passed"] is False and doc["figures"]["error"] == 0.25
    assert runner.run(exp, stages=stages, console=console).recomputed == ()  # its key is stable
