"""Fault injection on the cache and the reports: a kill just before each atomic rename, byte flips
over every kind of file the cache and a report hold, two concurrent runs, and ``clean`` during a
run. Every trial ends with 0 crashes (no exception but the expected ones) and 0 wrong results
(every artefact equal to a clean run's, every report file matching its manifest).

The chains are the real ``import`` → ``reduce`` of ``tapdance-small-quick`` and a toy chain whose
sink writes through the real ``publish`` (``fault_toys``). Kills and concurrent runs are forked
children; a kill is ``PIPELINE_FAULT=kill-before-rename:N`` (``pipeline.engine.faults``), and
overlaps are made by gates a stage waits at, not by timing.
"""
from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

import fault_toys as toys
from pipeline.engine import faults, runner
from pipeline.engine.store import ArtefactStore, IndexEntry
from pipeline.errors import CacheCorruption

ENV_KEYS = ("PIPELINE_CACHE_DIR", "PIPELINE_REPORTS_DIR", toys.GATE_ENV, toys.CALLS_ENV, faults.FAULT_ENV)


@pytest.fixture(autouse=True)
def _restore_env():
    saved = {k: os.environ.get(k) for k in ENV_KEYS}
    yield
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


CHAINS = {"toy": toys.toy_experiment, "quick": toys.quick_experiment}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Per chain: a clean run's artefacts, the files a run renames onto, and its cache root."""
    saved = {k: os.environ.get(k) for k in ENV_KEYS}
    root = tmp_path_factory.mktemp("reference")
    out = {}
    try:
        for name, make in CHAINS.items():
            targets = toys.rename_targets(make(), root / name)
            result = toys.quiet_run(make())
            assert result.recomputed == ()
            out[name] = {"targets": targets, "artefacts": result.artefacts, "root": root / name}
    finally:
        for k, v in saved.items():
            os.environ.pop(k, None) if v is None else os.environ.__setitem__(k, v)
    return out


def _report_dotfiles(root: Path) -> list[Path]:
    return [p for p in (root / "reports").rglob(".*") if p.is_file()]


def _kind(target: str) -> str:
    if target.endswith(".npz"):
        return "object"
    if target.startswith("last-"):
        return "record"
    if re.fullmatch(r"[0-9a-f]{64}\.json", target):
        return "entry"
    return target


def test_a_run_renames_each_artefact_entry_record_and_report_file_once(reference):
    stored = ["object", "entry", "record"]
    assert [_kind(t) for t in reference["quick"]["targets"]] == stored * 2
    assert [_kind(t) for t in reference["toy"]["targets"]] == (
        stored * 2 + ["validation.json", "validation.xml", "run.rrd", "report.md"] + stored)


@pytest.mark.parametrize("chain", ["toy", "quick"])
def test_a_kill_before_each_atomic_rename_leaves_no_wrong_result(chain, reference, tmp_path):
    exp = CHAINS[chain]()
    expected = reference[chain]["artefacts"]
    targets = reference[chain]["targets"]
    for k, target in enumerate(targets, 1):
        root = tmp_path / f"kill-{k}"
        store = toys.use_dirs(root)
        status = toys.in_child(lambda: toys.quiet_run(exp), {faults.FAULT_ENV: f"kill-before-rename:{k}"})
        assert status == faults.KILL_EXIT, (k, target)
        # what the killed run left: every index entry it wrote points at an intact artefact ...
        for entry in store.entries():
            stage = next(s for s in exp.stages if s.name == entry.stage)
            assert toys.check_artefact_read(store, entry.artefact, stage.output) == "intact"
        # ... and whatever status calls fresh is the clean run's result
        for st in runner.status(exp):
            assert not st.fresh or st.artefact == expected[st.stage], (k, target, st)
        result = toys.quiet_run(exp)
        assert result.artefacts == expected, (k, target)
        assert all(st.fresh for st in runner.status(exp)), (k, target)
        assert _report_dotfiles(root) == [], (k, target)  # a killed report's temp files are gone
        cleaned = store.clean()
        in_cache = _kind(target) in ("object", "entry", "record")
        assert cleaned.temp_files == (1 if in_cache else 0), (k, target)
        assert cleaned.objects == 0 and store.temp_files() == []
        assert all(st.fresh for st in runner.status(exp))


def test_the_kill_hook_works_through_the_pipeline_command(tmp_path):
    env = {**os.environ, "PIPELINE_CACHE_DIR": str(tmp_path / "cache"),
           "PIPELINE_REPORTS_DIR": str(tmp_path / "reports"), faults.FAULT_ENV: "kill-before-rename:4"}
    cmd = [sys.executable, "-m", "pipeline.cli", "run", toys.QUICK, "--until", "reduce"]
    killed = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert killed.returncode == faults.KILL_EXIT
    assert "killed before rename 4 onto" in killed.stderr and "Traceback" not in killed.stderr
    env.pop(faults.FAULT_ENV)
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert "✓ import  cached" in again.stdout and "▶ reduce  running" in again.stdout


def _objects_and_entries(reference) -> list[tuple[Path, str, str, type]]:
    """(file, kind, artefact or key, output type) for every object and index entry of the references."""
    out = []
    for name in CHAINS:
        store = ArtefactStore(reference[name]["root"] / "cache")
        stages = {s.name: s for s in CHAINS[name]().stages}
        for entry in store.entries():
            out.append((store.object_path(entry.artefact), "object", entry.artefact, stages[entry.stage].output))
            out.append((store.entry_path(entry.cache_key), "entry", entry.cache_key, IndexEntry))
    return out


def test_byte_flips_over_every_artefact_and_index_entry_are_detected_or_harmless(reference):
    """Every byte of each index entry; for each artefact, its first 64 bytes (the first zip and
    .npy headers) and 300 other offsets drawn at random: reading detects the damage or gets the
    exact value, and never raises anything else (``benchmarks/fault_injection.py`` flips every byte)."""
    rng = np.random.default_rng(11)
    tally: Counter = Counter()
    kinds_seen = set()
    for path, kind, name, output_type in _objects_and_entries(reference):
        store = ArtefactStore(path.parents[1])
        original = path.read_bytes()
        size = len(original)
        if kind == "entry":
            offsets = range(size)
            fields = {k: v for k, v in json.loads(original).items() if k != "check"}
        else:
            offsets = sorted(set(range(64)) | set(rng.choice(np.arange(64, size), 300, replace=False).tolist()))
        kinds_seen.add(output_type.__name__)
        try:
            for offset in offsets:
                damaged = bytearray(original)
                damaged[offset] ^= int(rng.integers(1, 256))
                path.write_bytes(bytes(damaged))
                if kind == "object":
                    tally[toys.check_artefact_read(store, name, output_type)] += 1
                    continue
                try:
                    entry = store.read_entry(name)
                except CacheCorruption:
                    tally["detected"] += 1
                else:
                    tally["intact" if entry == IndexEntry(**fields) else "wrong"] += 1
        finally:
            path.write_bytes(original)
    assert kinds_seen == {"Series", "FileManifest", "HumanMotion", "MotionBasis", "IndexEntry"}
    n = sum(tally.values())
    assert n == 5 * 364 + sum(p.stat().st_size for p, k, _, _ in _objects_and_entries(reference) if k == "entry")
    assert tally["wrong"] == 0 and tally["detected"] > 0.85 * n, tally


def _runner_flip_targets(root: Path) -> list[Path]:
    """Every file a run reads: objects, index entries, run records, report files."""
    files = sorted(p for p in (root / "cache").rglob("*") if p.is_file() and "locks" not in p.parts)
    files += sorted(p for p in (root / "reports").rglob("*") if p.is_file() and p.name != "run.log")
    return files


@pytest.mark.parametrize("chain", ["toy", "quick"])
def test_after_a_flip_anywhere_run_drops_the_damage_recomputes_and_ends_right(chain, reference, tmp_path):
    exp = CHAINS[chain]()
    expected = reference[chain]["artefacts"]
    rng = np.random.default_rng(5)
    work = tmp_path / "work"
    shutil.copytree(reference[chain]["root"], work)
    toys.use_dirs(work)
    tally: Counter = Counter()
    files = _runner_flip_targets(work)
    for path in files:
        rel = path.relative_to(work)
        size = path.stat().st_size
        for offset in [0, size - 1] + rng.choice(np.arange(1, size - 1), 3, replace=False).tolist():
            pristine = path.read_bytes()
            toys.flip(path, offset, int(rng.integers(1, 256)))
            runner.status(exp)  # never raises
            result = toys.quiet_run(exp)
            assert result.artefacts == expected, (rel, offset)
            tally["recomputed" if result.recomputed else "untouched"] += 1
            assert all(st.fresh for st in runner.status(exp)), (rel, offset)
            if path.read_bytes() != pristine:  # a damaged record stays until the stage next runs
                path.write_bytes(pristine)
    assert len(files) == {"toy": 13, "quick": 6}[chain]  # objects, entries, records (+ 4 report files)
    assert sum(tally.values()) == 5 * len(files) and tally["recomputed"] > 0 and tally["untouched"] > 0, tally


def _locate(data: bytes, where: str) -> int:
    central = data.index(b"PK\x01\x02")  # the first member's central directory record
    return {"flags": central + 8, "method": central + 10, "date": central + 12,
            "npy header": data.index(b"), }") + 3}[where]


@pytest.mark.parametrize("where, mask, raised, chain, stage", [
    ("flags", 0x01, "RuntimeError", "quick", "reduce"),  # "File … is encrypted, password required"
    ("method", 0x0B, "NotImplementedError", "quick", "reduce"),  # compression method 11
    ("npy header", 0x01, "TokenError", "toy", "make"),  # "}" → "|": an unclosed brace (a 16 kB member)
    ("date", 0x21, None, "quick", "reduce")])  # a member's date: harmless
def test_zip_and_npy_header_damage_that_used_to_crash_is_dropped_with_its_reason(where, mask, raised, chain, stage,
                                                                                  reference, tmp_path):
    work = tmp_path / "work"
    shutil.copytree(reference[chain]["root"], work)
    store = toys.use_dirs(work)
    artefact = reference[chain]["artefacts"][stage]
    path = store.object_path(artefact)
    toys.flip(path, _locate(path.read_bytes(), where), mask)
    exp = CHAINS[chain]()
    reasons = {st.stage: st.reasons for st in runner.status(exp)}
    if raised is None:
        assert reasons[stage] == ()
        return
    assert len(reasons[stage]) == 1 and reasons[stage][0].startswith(
        f"artefact corrupt: artefact {artefact[:12]} is unreadable: {raised}: "), reasons[stage]
    out = io.StringIO()
    result = runner.run(exp, console=Console(file=out, width=300))
    assert result.recomputed == (stage,) and result.artefacts == reference[chain]["artefacts"]
    assert f"warning: stage {stage}: {reasons[stage][0]}: dropped, recomputing" in out.getvalue()


def test_an_index_entry_pointing_at_another_stages_artefact_is_dropped_and_recomputed(reference, tmp_path):
    work = tmp_path / "work"
    shutil.copytree(reference["quick"]["root"], work)
    store = toys.use_dirs(work)
    exp = toys.quick_experiment()
    artefacts = reference["quick"]["artefacts"]
    key = next(st.cache_key for st in runner.status(exp) if st.stage == "reduce")
    wrong = IndexEntry(cache_key=key, artefact=artefacts["import"], stage="reduce",
                       created="2000-01-01T00:00:00Z", duration_s=0.0)
    store.write_entry(wrong)  # a consistent entry (checksum and all) naming import's HumanMotion
    reasons = {st.stage: st for st in runner.status(exp)}
    assert not reasons["reduce"].fresh and reasons["reduce"].reasons[0].startswith(
        "index entry points at another artefact: artefact ")
    assert "does not decode as MotionBasis: artefact holds pipeline.mocap.motion:HumanMotion" in \
        reasons["reduce"].reasons[0]
    result = toys.quiet_run(exp)
    assert result.recomputed == ("reduce",) and result.artefacts == artefacts
    assert store.has_object(artefacts["import"])  # the other stage's artefact is not deleted


def test_report_temp_leftovers_are_removed_by_clean(tmp_path):
    store = toys.use_dirs(tmp_path)
    toys.quiet_run(toys.toy_experiment())
    rdir = tmp_path / "reports" / "toy"
    for name in (".validation.json.k3j2.tmp", ".validation.xml.a1b2.tmp", ".report.md.zz.tmp",
                 ".run.rrd.q9.tmp", "figures/.fig.png.x1.png"):
        (rdir / name).parent.mkdir(exist_ok=True)
        (rdir / name).write_bytes(b"partial")
    assert runner.clean_reports(store=store) == 5
    assert _report_dotfiles(tmp_path) == [] and all(st.fresh for st in runner.status(toys.toy_experiment()))


def _wait_for_text(path: Path, text: str, pid: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not (path.exists() and text in path.read_text()):
        assert time.monotonic() < deadline and toys.alive(pid), f"{text!r} not in {path.name}"
        time.sleep(0.01)


def _calls(path: Path) -> Counter:
    return Counter(path.read_text().split()) if path.exists() else Counter()


@pytest.mark.parametrize("held", ["scale", "recording"])
def test_a_second_concurrent_run_waits_and_finds_the_result_cached(held, reference, tmp_path):
    """Run A is held inside a stage (``scale``, or the report's recording writer); run B starts,
    waits on that stage's lock, and then uses A's result: every stage is computed once."""
    toys.use_dirs(tmp_path)
    gates, calls = tmp_path / "gates", tmp_path / "calls.txt"
    gates.mkdir()
    (gates / f"{held}.hold").touch()
    env = {toys.GATE_ENV: str(gates), toys.CALLS_ENV: str(calls)}
    exp = toys.toy_experiment()
    expected = reference["toy"]["artefacts"]

    def a_run(log: Path):
        def body():
            with log.open("w", buffering=1) as f:
                result = runner.run(exp, console=Console(file=f, width=200))
            assert result.artefacts == expected

        return body

    a = toys.start_child(a_run(tmp_path / "a.log"), env)
    toys.wait_for(gates / f"{held}.started")
    (tmp_path / "b-gates").mkdir()
    b = toys.start_child(a_run(tmp_path / "b.log"), {**env, toys.GATE_ENV: str(tmp_path / "b-gates")})
    _wait_for_text(tmp_path / "b.log", "waiting: another run is computing it", b)
    (gates / f"{held}.hold").unlink()
    assert toys.finish(a) == 0 and toys.finish(b) == 0
    assert _calls(calls) == {"make": 1, "scale": 1, "report": 1, "recording": 1}
    held_stage = "report" if held == "recording" else held
    assert f"✓ {held_stage:<6}  cached" in (tmp_path / "b.log").read_text()
    rdir = tmp_path / "reports" / "toy"
    assert (rdir / "run.rrd").read_bytes() == toys.RECORDING and _report_dotfiles(tmp_path) == []
    assert all(st.fresh for st in runner.status(exp))


def test_two_pipeline_commands_on_one_cache_compute_each_stage_once(tmp_path):
    env = {**os.environ, "PIPELINE_CACHE_DIR": str(tmp_path / "cache"),
           "PIPELINE_REPORTS_DIR": str(tmp_path / "reports"), "COLUMNS": "200"}
    env.pop(faults.FAULT_ENV, None)
    cmd = [sys.executable, "-m", "pipeline.cli", "run", toys.QUICK, "--until", "reduce"]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    text = "".join(o for o, _ in outs)
    assert text.count("▶ import") == 1 and text.count("▶ reduce") == 1, text
    assert "Traceback" not in "".join(e for _, e in outs)


@pytest.mark.parametrize("everything", [False, True])
def test_clean_during_a_run_waits_for_it_and_deletes_nothing_in_flight(everything, reference, tmp_path):
    """Run A is held with ``scale``'s artefact half written (its temp file on disk, not renamed);
    ``clean`` (or ``clean --all``) started then waits for A, and A ends with the right results."""
    store = toys.use_dirs(tmp_path)
    gates = tmp_path / "gates"
    gates.mkdir()
    (gates / "write.hold").touch()
    exp = toys.toy_experiment()
    expected = reference["toy"]["artefacts"]

    def held_writer():
        from pipeline.engine import codec

        real = codec.write

        def write(encoded, f):
            real(encoded, f)
            f.flush()
            if '"label":"scale"' in encoded.meta:
                toys.gate("write")

        codec.write = write
        assert toys.quiet_run(exp).artefacts == expected

    a = toys.start_child(held_writer, {toys.GATE_ENV: str(gates)})
    toys.wait_for(gates / "write.started")
    assert len(store.temp_files()) == 1
    c = toys.start_child(lambda: (store.clean(everything=everything,
                                              waiting=lambda: (gates / "clean.waiting").touch()),
                                  runner.clean_reports(store=store)))
    toys.wait_for(gates / "clean.waiting")
    time.sleep(0.2)
    assert toys.alive(c) and len(store.temp_files()) == 1  # clean is waiting, the temp file is there
    (gates / "write.hold").unlink()
    assert toys.finish(a) == 0 and toys.finish(c) == 0
    assert store.temp_files() == []
    statuses = runner.status(exp)
    if everything:
        assert not store.objects.exists() and [st.fresh for st in statuses] == [False] * 3
    else:
        assert all(st.fresh for st in statuses)
    assert toys.quiet_run(exp).artefacts == expected
