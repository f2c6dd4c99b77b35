"""Machine-readable validation results: ``validation.json`` and ``validation.xml`` (JUnit).

``validation.json`` — one object:

    {
      "experiment": str,             # the experiment's name
      "created": str,                # ISO 8601 UTC time the file was written, e.g. "2025-01-31T12:00:00Z"
      "passed": bool,                # true iff every criterion with "gating": true passed
                                     #   (and there is at least one gating criterion)
      "criteria": [                  # every criterion, in report order
        {
          "id": str,                 # stable dotted name, e.g. "motion.eom_residual_max",
                                     #   "pybullet.field.cycles"
          "group": str,              # the report section, e.g. "optimised motion" | "pybullet"
          "description": str,        # what is measured, one sentence
          "value": number | bool | null,      # the measured figure; null when missing, NaN or ±inf
          "threshold": number | true | [low, high],
          "comparison": "<=" | ">=" | "in",   # value <= threshold | value >= threshold
                                              #   | low <= value <= high; a bool value uses ">=" true
          "unit": str,               # "N·m", "N", "s", "m", "rad", "cycles", "runs", "" (dimensionless)
          "passed": bool,            # false whenever value is null
          "gating": bool             # false for an informational criterion
        }
      ],
      "figures": {...}               # the run's key numbers, made by the report's part
                                     #   (``ReportPart.key_figures``); null where unavailable
    }

``wall_time_s`` reads an optimiser's wall time off its ``history["time_s"]``: the last entry when
that series is non-decreasing (cumulative), else its sum, and NaN when the history holds no
``time_s`` (a report prefers the optimise stage's wall time as the engine recorded it when the
stage was computed: wall-clock times are kept out of cached artefacts).

``validation.xml`` — JUnit XML, read by CI test reporters the way they read a test run: a
``<testsuites name=experiment tests failures errors="0" skipped>`` root, one ``<testsuite
name=group tests failures errors="0" skipped>`` per group (with a property ``gating`` =
"true"/"false"), one ``<testcase classname="<experiment>.<group>" name=id>`` per criterion holding
a ``<system-out>`` line "description: value unit comparison threshold". Only a gating criterion
that failed has a ``<failure message=... type="gating">`` child, so ``failures`` counts the failed
gating criteria and a run whose gating criteria all pass is green in any reporter. An
informational criterion that is not met is ``<skipped message="informational, not gating: ...">``:
a control result (such as the tracking yardstick falling) is not a failed test; one that is met
passes, its figure in ``<system-out>``.
"""
from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pipeline.engine.atomic import write_bytes_atomically
from pipeline.report.criteria import Criterion, all_gating_passed


def json_value(value: Any) -> Any:
    """A JSON-safe copy: numpy scalars/arrays → Python, NaN/±inf → None, tuples → lists."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(float(value)) else None
    if isinstance(value, np.ndarray):
        return [json_value(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if isinstance(value, dict):
        return {str(k): json_value(v) for k, v in value.items()}
    if value is None or isinstance(value, str):
        return value
    return str(value)


def wall_time_s(history: dict) -> float:
    """Optimiser wall time from ``history["time_s"]``: last value if cumulative, else the sum; NaN if absent."""
    t = np.asarray(history.get("time_s", []) if isinstance(history, dict) else [], dtype=float).reshape(-1)
    if t.size == 0:
        return float("nan")
    return float(t[-1]) if np.all(np.diff(t) >= 0) else float(np.sum(t))


def criterion_record(c: Criterion) -> dict:
    """One entry of ``"criteria"`` in ``validation.json``."""
    return json_value({"id": c.id, "group": c.group, "description": c.description, "value": c.value,
                       "threshold": c.threshold, "comparison": c.comparison, "unit": c.unit,
                       "passed": bool(c.passed), "gating": bool(c.gating)})


def validation_document(experiment: str, criteria: Sequence[Criterion], figures: dict,
                        created: str | None = None) -> dict:
    """The ``validation.json`` object (see the module docstring)."""
    if created is None:
        created = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {"experiment": experiment, "created": created, "passed": all_gating_passed(criteria),
            "criteria": [criterion_record(c) for c in criteria], "figures": json_value(figures)}


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically through a temp file ``.<name>.<random>.tmp`` beside it."""
    write_bytes_atomically(Path(path), data)


def write_validation_json(path: Path, experiment: str, criteria: Sequence[Criterion], figures: dict,
                          created: str | None = None) -> Path:
    """Write ``validation.json``; strict JSON (no NaN). Returns the path."""
    doc = validation_document(experiment, criteria, figures, created)
    atomic_write(Path(path), (json.dumps(doc, indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode())
    return Path(path)


def format_number(value: Any, unit: str = "") -> str:
    """Human-readable value with its unit: 1.2e-09 N·m, 31 cycles, yes/no, NaN."""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if value is None:
        return "NaN"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(format_number(v) for v in value) + "]" + (f" {unit}" if unit else "")
    if isinstance(value, (int, np.integer)):
        text = str(int(value))
    else:
        v = float(value)
        if math.isnan(v):
            text = "NaN"
        elif math.isinf(v):
            text = "inf" if v > 0 else "−inf"
        elif v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            text = f"{v:.3g}"
        else:
            text = f"{v:.4g}"
    return f"{text} {unit}".rstrip() if unit else text


def format_threshold(c: Criterion) -> str:
    """"≤ 1e-06 N·m", "≥ 30 cycles", "in [0.57, 0.63] s", "yes"."""
    if isinstance(c.threshold, (bool, np.bool_)):
        return "yes"
    if c.comparison == "in":
        return f"in {format_number(tuple(c.threshold), c.unit)}"
    sign = {"<=": "≤", ">=": "≥"}[c.comparison]
    return f"{sign} {format_number(c.threshold, c.unit)}"


def failure_message(c: Criterion) -> str:
    """Why a criterion failed, in one line."""
    if isinstance(c.value, float) and math.isnan(c.value):
        return f"{c.id}: value is NaN/missing (required {format_threshold(c)})"
    return f"{c.id}: {format_number(c.value, c.unit)}, required {format_threshold(c)}"


def junit_tree(experiment: str, criteria: Sequence[Criterion]) -> ET.ElementTree:
    """The JUnit XML tree (see the module docstring)."""
    groups: dict[str, list[Criterion]] = {}
    for c in criteria:
        groups.setdefault(c.group, []).append(c)

    def counts(members: Sequence[Criterion]) -> dict[str, str]:
        return {"tests": str(len(members)), "failures": str(sum(c.gating and not c.passed for c in members)),
                "errors": "0", "skipped": str(sum(not c.gating and not c.passed for c in members))}

    root = ET.Element("testsuites", name=experiment, **counts(criteria))
    for group, members in groups.items():
        suite = ET.SubElement(root, "testsuite", name=group, **counts(members))
        props = ET.SubElement(suite, "properties")
        ET.SubElement(props, "property", name="gating",
                      value="true" if all(c.gating for c in members) else "false")
        for c in members:
            case = ET.SubElement(suite, "testcase", classname=f"{experiment}.{group}", name=c.id, time="0")
            if not c.passed and c.gating:
                fail = ET.SubElement(case, "failure", message=failure_message(c), type="gating")
                fail.text = c.description
            elif not c.passed:
                ET.SubElement(case, "skipped", message=f"informational, not gating: {failure_message(c)}")
            out = ET.SubElement(case, "system-out")
            out.text = f"{c.description}: {format_number(c.value, c.unit)} {format_threshold(c)}"
    ET.indent(root)
    return ET.ElementTree(root)


def write_validation_xml(path: Path, experiment: str, criteria: Sequence[Criterion]) -> Path:
    """Write ``validation.xml`` (JUnit). Returns the path."""
    tree = junit_tree(experiment, criteria)
    data = ET.tostring(tree.getroot(), encoding="utf-8", xml_declaration=True) + b"\n"
    atomic_write(Path(path), data)
    return Path(path)
