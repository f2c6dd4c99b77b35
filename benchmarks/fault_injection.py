"""Fault injection on the cache and the reports, counted: kills (just before every atomic rename,
and kill -9 at random instants of real `pipeline run` commands), single-byte flips over every file
a run reads, concurrent runs of one experiment on one cache, and `pipeline clean` during a run.
Each trial is judged against a clean reference run: a *crash* is any traceback or unexpected exit
status, a *wrong result* is an artefact that differs from the reference or a report file that does
not match its manifest after the recovery run.

    .venv/bin/python benchmarks/fault_injection.py [--random-kills 20] [--cli-pairs 5] [--flip-sample 300]

The chains: the real `import` → `reduce` (and, through the CLI, `optimise`) of
`tapdance-small-quick`, and the toy chain of `tests/fault_toys.py` whose sink writes through the
real `publish`. Writes `reports/benchmarks/fault_injection.md` and prints it.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

import fault_toys as toys  # noqa: E402
from pipeline.engine import faults, runner  # noqa: E402
from pipeline.engine.store import ArtefactStore, IndexEntry  # noqa: E402
from pipeline.errors import CacheCorruption  # noqa: E402
from pipeline.experiment import load_experiment  # noqa: E402

CHAINS = {"toy": toys.toy_experiment, "quick": toys.quick_experiment}


class Tally:
    """Trials, crashes and wrong results per fault kind."""

    def __init__(self):
        self.rows: dict[str, Counter] = {}

    def add(self, kind: str, crashed: bool = False, wrong: bool = False, **extra: int) -> None:
        row = self.rows.setdefault(kind, Counter())
        row["trials"] += 1
        row["crashes"] += int(crashed)
        row["wrong"] += int(wrong)
        row.update(extra)


def _fresh_status(exp, expected: dict) -> tuple[bool, bool]:
    """(all fresh, any fresh stage with another artefact than the reference)."""
    sts = runner.status(exp)
    return all(s.fresh for s in sts), any(s.fresh and s.artefact != expected[s.stage] for s in sts)


def kills_at_each_rename(work: Path, reference: dict, tally: Tally) -> None:
    for name, make in CHAINS.items():
        exp = make()
        for k, target in enumerate(reference[name]["targets"], 1):
            store = toys.use_dirs(work / f"rename-{name}-{k}")
            status = toys.in_child(lambda: toys.quiet_run(exp), {faults.FAULT_ENV: f"kill-before-rename:{k}"})
            crashed = status != faults.KILL_EXIT
            wrong = False
            try:
                wrong |= _fresh_status(exp, reference[name]["artefacts"])[1]
                result = toys.quiet_run(exp)
                wrong |= result.artefacts != reference[name]["artefacts"]
                fresh, bad = _fresh_status(exp, reference[name]["artefacts"])
                wrong |= bad or not fresh
                store.clean()
                wrong |= bool(store.temp_files())
            except Exception:  # noqa: BLE001 - counted
                crashed = True
            tally.add("kill before each atomic rename (forked run)", crashed, wrong)


def _cli(args: list[str], env: dict, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pipeline.cli", *args], env=env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def _cli_env(root: Path, **extra: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != faults.FAULT_ENV}
    env.update({"PIPELINE_CACHE_DIR": str(root / "cache"), "PIPELINE_REPORTS_DIR": str(root / "reports"),
                "COLUMNS": "200", **extra})
    return env


def _cli_outcome(proc: subprocess.Popen, timeout: float = 300) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _same_content(store_a: ArtefactStore, a: str, store_b: ArtefactStore, b: str | None) -> bool:
    """The same artefact, or the same but for wall-clock series (``history.time_s``: the optimise
    artefact holds them until they leave cached content)."""
    if b is None:
        return False
    if a == b:
        return True
    x, y = store_a.read_encoded(a), store_b.read_encoded(b)
    if x.meta != y.meta or set(x.arrays) != set(y.arrays):
        return False
    return all(k.endswith("history.time_s") or (x.arrays[k].dtype == y.arrays[k].dtype and
                                                np.array_equal(x.arrays[k], y.arrays[k], equal_nan=True))
               for k in x.arrays)


def cli_kills(work: Path, tally: Tally, random_kills: int, rng: random.Random) -> dict:
    """`pipeline run tapdance-small-quick --until optimise`: killed before each rename, and kill -9
    at random instants; then rerun and compared with a clean run."""
    exp = load_experiment(toys.QUICK)
    ref_root = work / "cli-reference"
    t0 = time.perf_counter()
    rc, out, err = _cli_outcome(_cli(["run", toys.QUICK, "--until", "optimise"], _cli_env(ref_root)))
    duration = time.perf_counter() - t0
    assert rc == 0, err
    ref_store = toys.use_dirs(ref_root)
    expected = {s.stage: s.artefact for s in runner.plan(exp, until="optimise")}
    chain = [s.name for s in exp.stages]
    chain = chain[: chain.index("optimise") + 1]
    renames = 3 * len(chain)  # per stage: its object, its index entry, its run record

    def judge(root: Path, kind: str, killed_ok) -> None:
        crashed = not killed_ok
        rc, out, err = _cli_outcome(_cli(["run", toys.QUICK, "--until", "optimise"], _cli_env(root)))
        crashed |= rc != 0 or "Traceback" in out + err
        store = toys.use_dirs(root)
        sts = runner.plan(exp, until="optimise")
        wrong = any(not s.fresh or not _same_content(ref_store, expected[s.stage], store, s.artefact)
                    for s in sts)
        tally.add(kind, crashed, wrong)

    for k in range(1, renames + 1):
        root = work / f"cli-rename-{k}"
        rc, _, err = _cli_outcome(_cli(["run", toys.QUICK, "--until", "optimise"],
                                       _cli_env(root, **{faults.FAULT_ENV: f"kill-before-rename:{k}"})))
        judge(root, "kill before each atomic rename (pipeline command)",
              rc == faults.KILL_EXIT and "Traceback" not in err)
    for i in range(random_kills):
        root = work / f"cli-random-{i}"
        proc = _cli(["run", toys.QUICK, "--until", "optimise"], _cli_env(root))
        time.sleep(rng.uniform(0.0, duration))
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=60)
        judge(root, "kill -9 at a random instant (pipeline command)", True)
    return {"cli_run_s": duration}


def byte_flips_every_byte(reference: dict, tally: Tally, stride: int = 1) -> None:
    """Every byte (every ``stride``-th) of every artefact and index entry of the reference caches,
    read back as a run reads it."""
    rng = np.random.default_rng(1)
    for name in CHAINS:
        store = ArtefactStore(reference[name]["root"] / "cache")
        stages = {s.name: s for s in CHAINS[name]().stages}
        for entry in store.entries():
            for path, kind in ((store.object_path(entry.artefact), "artefact (.npz)"),
                               (store.entry_path(entry.cache_key), "index entry (.json)")):
                original = path.read_bytes()
                fields = json.loads(original) if kind.startswith("index") else None
                try:
                    for offset in range(0, len(original), stride):
                        damaged = bytearray(original)
                        damaged[offset] ^= int(rng.integers(1, 256))
                        path.write_bytes(bytes(damaged))
                        crashed = wrong = False
                        outcome = "detected"
                        try:
                            if fields is None:
                                outcome = toys.check_artefact_read(store, entry.artefact,
                                                                   stages[entry.stage].output)
                            else:
                                try:
                                    got = store.read_entry(entry.cache_key)
                                    same = got == IndexEntry(**{k: v for k, v in fields.items() if k != "check"})
                                    outcome = "intact" if same else "wrong"
                                except CacheCorruption:
                                    outcome = "detected"
                        except Exception:  # noqa: BLE001 - counted
                            crashed = True
                        wrong = outcome == "wrong"
                        tally.add(f"byte flip, read back: {kind}", crashed, wrong,
                                  detected=int(outcome == "detected"), harmless=int(outcome == "intact"))
                finally:
                    path.write_bytes(original)


def byte_flips_then_run(work: Path, reference: dict, tally: Tally, sample: int) -> None:
    """Random single-byte flips over every file a run reads (objects, entries, run records, report
    files), each followed by `status` and `run`, which must end with the reference artefacts."""
    rng = random.Random(2)
    for name in CHAINS:
        exp = CHAINS[name]()
        root = work / f"flip-run-{name}"
        shutil.copytree(reference[name]["root"], root)
        toys.use_dirs(root)
        files = [p for p in root.rglob("*") if p.is_file() and "locks" not in p.parts and p.name != "run.log"]
        for _ in range(sample):
            path = rng.choice(files)
            pristine = path.read_bytes()
            toys.flip(path, rng.randrange(len(pristine)), rng.randrange(1, 256))
            crashed = wrong = False
            try:
                runner.status(exp)
                result = toys.quiet_run(exp)
                wrong = result.artefacts != reference[name]["artefacts"] or not all(
                    s.fresh for s in runner.status(exp))
            except Exception:  # noqa: BLE001 - counted
                crashed = True
            tally.add("byte flip anywhere, then status + run", crashed, wrong,
                      recomputed=int(not crashed and bool(result.recomputed)))
            if path.exists() and path.read_bytes() != pristine and not crashed:
                path.write_bytes(pristine)


def concurrent_pairs(work: Path, reference: dict, tally: Tally, cli_pairs: int) -> None:
    """Two runs of one experiment on one cache: forked pairs with run A held inside a stage (so that
    they overlap for sure), and pairs of `pipeline run` commands started together."""
    expected = reference["toy"]["artefacts"]
    for held in ("make", "scale", "report", "recording") * 3:
        root = work / f"pair-{held}-{time.monotonic_ns()}"
        toys.use_dirs(root)
        gates, calls = root / "gates", root / "calls.txt"
        gates.mkdir(parents=True)
        (root / "b-gates").mkdir()
        (gates / f"{held}.hold").touch()
        exp = toys.toy_experiment()

        def body():
            assert toys.quiet_run(exp).artefacts == expected

        a = toys.start_child(body, {toys.GATE_ENV: str(gates), toys.CALLS_ENV: str(calls)})
        toys.wait_for(gates / f"{held}.started")
        b = toys.start_child(body, {toys.GATE_ENV: str(root / "b-gates"), toys.CALLS_ENV: str(calls)})
        time.sleep(0.3)
        (gates / f"{held}.hold").unlink()
        codes = (toys.finish(a), toys.finish(b))
        counts = Counter(calls.read_text().split())
        duplicated = any(v > 1 for v in counts.values())
        fresh, bad = _fresh_status(exp, expected)
        wrong = bad or not fresh or (root / "reports" / "toy" / "run.rrd").read_bytes() != toys.RECORDING
        tally.add("two concurrent runs (forked, one held in a stage)", codes != (0, 0), wrong,
                  duplicated=int(duplicated))
    for i in range(cli_pairs):
        root = work / f"cli-pair-{i}"
        procs = [_cli(["run", toys.QUICK, "--until", "optimise"], _cli_env(root)) for _ in range(2)]
        outs = [_cli_outcome(p) for p in procs]
        text = "".join(o for _, o, _ in outs)
        crashed = any(rc != 0 or "Traceback" in o + e for rc, o, e in outs)
        duplicated = any(text.count(f"▶ {s.name} ") > 1 for s in load_experiment(toys.QUICK).stages)
        toys.use_dirs(root)
        wrong = not all(s.fresh for s in runner.plan(load_experiment(toys.QUICK), until="optimise"))
        tally.add("two concurrent `pipeline run` commands", crashed, wrong, duplicated=int(duplicated))


def clean_during_runs(work: Path, reference: dict, tally: Tally) -> None:
    """`clean` (and `clean --all`) started while a run holds a half-written artefact."""
    expected = reference["toy"]["artefacts"]
    for everything in (False, True) * 5:
        root = work / f"clean-{everything}-{time.monotonic_ns()}"
        store = toys.use_dirs(root)
        gates = root / "gates"
        gates.mkdir(parents=True)
        (gates / "write.hold").touch()
        exp = toys.toy_experiment()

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
        c = toys.start_child(lambda: (store.clean(everything=everything), runner.clean_reports(store=store)))
        time.sleep(0.3)
        in_flight_kept = len(store.temp_files()) == 1
        (gates / "write.hold").unlink()
        codes = (toys.finish(a), toys.finish(c))
        crashed = codes != (0, 0)
        try:
            result = toys.quiet_run(exp)
            wrong = result.artefacts != expected or not in_flight_kept or bool(store.temp_files())
        except Exception:  # noqa: BLE001 - counted
            crashed, wrong = True, False
        tally.add(f"`clean{' --all' if everything else ''}` during a run (forked)", crashed, wrong)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random-kills", type=int, default=20, help="kill -9 trials at random instants")
    ap.add_argument("--cli-pairs", type=int, default=5, help="pairs of concurrent `pipeline run` commands")
    ap.add_argument("--flip-sample", type=int, default=300, help="flips followed by a run, per chain")
    ap.add_argument("--flip-stride", type=int, default=1, help="flip every n-th byte when reading back")
    args = ap.parse_args()
    saved = {k: os.environ.get(k) for k in ("PIPELINE_CACHE_DIR", "PIPELINE_REPORTS_DIR")}
    tally = Tally()
    figures = {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fault-injection-") as tmp:
        work = Path(tmp)
        reference = {}
        for name, make in CHAINS.items():
            targets = toys.rename_targets(make(), work / f"reference-{name}")
            result = toys.quiet_run(make())
            reference[name] = {"targets": targets, "artefacts": result.artefacts,
                               "root": work / f"reference-{name}"}
        kills_at_each_rename(work, reference, tally)
        byte_flips_every_byte(reference, tally, args.flip_stride)
        byte_flips_then_run(work, reference, tally, args.flip_sample)
        concurrent_pairs(work, reference, tally, args.cli_pairs)
        clean_during_runs(work, reference, tally)
        figures.update(cli_kills(work, tally, args.random_kills, random.Random(3)))
    extras = ("detected", "harmless", "recomputed", "duplicated")
    lines = ["# Fault injection", "",
             f"{time.perf_counter() - t0:.0f} s on this machine; a `pipeline run tapdance-small-quick --until "
             f"optimise` took {figures['cli_run_s']:.1f} s.", "",
             "| fault | trials | crashes | wrong results | " + " | ".join(extras) + " |",
             "|---|---|---|---|" + "---|" * len(extras)]
    for kind, row in tally.rows.items():
        lines.append(f"| {kind} | {row['trials']} | {row['crashes']} | {row['wrong']} | "
                     + " | ".join(str(row[e]) if e in row else "" for e in extras) + " |")
    total = Counter()
    for row in tally.rows.values():
        total.update(row)
    lines += ["", f"total: {total['trials']} trials, {total['crashes']} crashes, {total['wrong']} wrong results"]
    text = "\n".join(lines) + "\n"
    for k, v in saved.items():
        os.environ.pop(k, None) if v is None else os.environ.__setitem__(k, v)
    out = runner.reports_root() / "benchmarks" / "fault_injection.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
