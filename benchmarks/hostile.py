"""Issue 27's hostile trials, re-run as a user would run them, and its property test in full.

    .venv/bin/python benchmarks/hostile.py --trials              # every case of the issue, as processes
    .venv/bin/python benchmarks/hostile.py --trials force-race   # some of them, by name
    .venv/bin/python benchmarks/hostile.py --property 2100       # generated cases 0..2099, in-process

``--trials`` starts `platoonlab` as separate processes (the console script of this
interpreter's environment), in a fresh temporary folder each, and checks what the issue
asks of each case: exit codes, the one error line, what is left on the disk, peak memory
(from /proc, the process and its children), the time it took. Each trial prints one line,
``held`` or ``MISBEHAVES``, with its evidence; results/hostile_trials.json keeps them.

``--property N`` runs generated cases 0..N-1 of tests/property/generate.py through the
command line in this process, with tests/property/checks.py's checks (0 tracebacks, exit 0
or 2 with one line, nothing half-written, no hang of 60 s, no exit-0 result with a
non-finite or meaningless metric), and writes the counts, the exit codes, the slowest cases
and every fault to results/hostile_property.json. Its reference is the warm-up in the same
run (every base scenario once, 0.3 s), whose time is reported beside the cases'.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
sys.path.insert(0, str(ROOT))


def load_average() -> float:
    return os.getloadavg()[0]


# --------------------------------------------------------------------------- property
def property_run(count: int, start: int = 0) -> dict:
    import pytest

    from tests.property.generate import case
    from tests.property.test_command_lines import run_case, warm_up

    began = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hostile-warm-") as warm:
        warm_up(Path(warm))
    warm_s = time.perf_counter() - began
    print(f"warm-up (every base once, 0.3 s): {warm_s:.1f} s", flush=True)
    kinds, commands, exits, faults, times = Counter(), Counter(), Counter(), [], []
    loads = []
    t0 = time.perf_counter()
    for index in range(start, start + count):
        c = case(index)
        kinds[c.kind] += 1
        commands[c.command] += 1
        with tempfile.TemporaryDirectory(prefix="hostile-case-") as folder, pytest.MonkeyPatch.context() as mp:
            t, seen = time.perf_counter(), {}
            found = run_case(index, Path(folder), mp, seen)
            exits[(c.command, seen.get("exit", "hung"))] += 1
            times.append((time.perf_counter() - t, index, c.kind, c.command))
        if found:
            faults.append({"case": index, "faults": found})
            print(f"case {index}: FAULT {found[0][:300]}", flush=True)
        if (index - start + 1) % 100 == 0:
            loads.append(load_average())
            print(f"{index - start + 1} cases, {len(faults)} with faults, {time.perf_counter() - t0:.0f} s, "
                  f"load {loads[-1]:.1f}", flush=True)
    took = time.perf_counter() - t0
    hangs = [f for f in faults if any("hung" in x or "a hang" in x for x in f["faults"])]
    tracebacks = [f for f in faults if any("traceback" in x or "raised" in x for x in f["faults"])]
    times.sort(reverse=True)
    ran = sum(n for (cmd, code), n in exits.items() if code == 0 and cmd in ("run", "sweep", "certify", "compare"))
    return {"cases": count, "first": start, "kinds": dict(kinds), "commands": dict(commands),
            "exit_codes": {f"{cmd} {code}": n for (cmd, code), n in sorted(exits.items(), key=str)},
            "ran_to_exit_0": ran,
            "with_faults": len(faults), "hangs": len(hangs), "tracebacks": len(tracebacks),
            "seconds": round(took, 1), "seconds_per_case": round(took / max(count, 1), 3),
            "warm_up_seconds": round(warm_s, 1), "load_min_max": [min(loads, default=None), max(loads, default=None)],
            "slowest": [{"seconds": round(s, 1), "case": i, "kind": k, "command": cmd} for s, i, k, cmd in times[:10]],
            "faults": faults}


# --------------------------------------------------------------------------- trials
def console() -> list[str]:
    script = Path(sys.executable).with_name("platoonlab")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "platoonlab"]


def env(**extra) -> dict:
    e = {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}
    e.update(extra)
    return e


def _tree_rss(pid: int) -> int:
    """Resident bytes of ``pid`` and its descendants (from /proc)."""
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/statm") as fh:
                total += int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
            with open(f"/proc/{p}/task/{p}/children") as fh:
                todo += [int(x) for x in fh.read().split()]
        except (OSError, ValueError):
            pass
    return total


class Proc:
    """A platoonlab process: its output, exit code, wall time and peak memory (sampled)."""

    def __init__(self, args: list[str], cwd: Path, **kw):
        self.start = time.perf_counter()
        # SIGINT as a terminal's Ctrl-C finds it: a shell starts background jobs with SIGINT
        # ignored, and Python keeps an ignored SIGINT ignored (this script may run under nohup &).
        self.p = subprocess.Popen([*console(), *args], cwd=cwd, env=kw.pop("env", env()), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, start_new_session=True,
                                  preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kw)
        self.peak = 0
        self._watch = threading.Thread(target=self._sample, daemon=True)
        self._watch.start()

    def _sample(self):
        while self.p.poll() is None:
            self.peak = max(self.peak, _tree_rss(self.p.pid))
            time.sleep(0.05)

    def wait(self, timeout: float = 600):
        try:
            self.out, self.err = self.p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.p.pid, signal.SIGKILL)
            self.out, self.err = self.p.communicate()
            self.err += f"\n<killed after {timeout} s>"
        self.took = time.perf_counter() - self.start
        self.code = self.p.returncode
        return self


def cli(args: list[str], cwd: Path, timeout: float = 600, **kw) -> Proc:
    return Proc(args, cwd, **kw).wait(timeout)


def one_line(p: Proc, code: int = 2, *expect: str) -> list[str]:
    """Faults of a process that should exit ``code`` with one 'error: ' line holding ``expect``."""
    faults = []
    lines = p.err.strip().splitlines()
    if p.code != code:
        faults.append(f"exit {p.code}, expected {code}")
    if "Traceback" in p.err:
        faults.append("a traceback")
    if code != 0 and not (len(lines) == 1 and lines[0].startswith(("error: ", "stopped", "interrupted"))):
        faults.append(f"stderr of {len(lines)} lines: {p.err.strip()[-300:]!r}")
    for part in expect:
        if part not in p.err:
            faults.append(f"{part!r} not said")
    return faults


def listing(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


TRIALS = {}


def trial(name: str):
    def register(fn):
        TRIALS[name] = fn
        return fn
    return register


RUN = ["run", "lpf-trapezoid", "--no-report"]
SWEEP = ["sweep", "lpf-trapezoid", "--vary", "network.period=0.1,0.2", "--runs", "2", "--jobs", "1",
         "--set", "simulation.duration=2"]


@trial("1 force-race")
def force_race(w: Path):
    out = w / "runs" / "race"
    first = cli([*RUN, "--set", "simulation.duration=5", "--out", str(out)], w)
    procs = {seed: Proc([*RUN, "--set", "simulation.duration=60", "--out", str(out), "--force", "--set",
                         f"seed={seed}"], w) for seed in range(11, 16)}
    done = {seed: p.wait() for seed, p in procs.items()}
    winners = [s for s, p in done.items() if p.code == 0]
    faults = [] if first.code == 0 else [f"first run exit {first.code}"]
    if len(winners) != 1:
        faults.append(f"{len(winners)} winners")
    for s, p in done.items():
        if s not in winners:
            faults += one_line(p, 2, "being written by another run")
            if p.took > 30:
                faults.append(f"a loser took {p.took:.0f} s")
    seed = json.loads((out / "manifest.json").read_text()).get("seed") if (out / "manifest.json").is_file() else None
    if winners and seed != winners[0]:
        faults.append(f"folder holds seed {seed}, winner {winners[0]}")
    losers = [round(p.took, 1) for s, p in done.items() if s not in winners]
    return faults, (f"5 x --force: exit codes {sorted(p.code for p in done.values())}, folder seed {seed} = winner "
                    f"{winners}, losers refused after {losers} s; left {listing(out.parent)[:3]}")


def _user_folder(out: Path):
    (out / "plots").mkdir(parents=True)
    (out / "runs").mkdir()
    files = {"my_measurements.parquet": b"PAR1 mine", "plots/fig1.png": b"png", "runs/trial1.txt": b"notes",
             "report.html": b"<html>mine</html>"}
    for name, data in files.items():
        (out / name).write_bytes(data)
    return files


@trial("2a force-user-folder")
def force_user_folder(w: Path):
    out = w / "mine"
    files = _user_folder(out)
    p = cli([*RUN, "--set", "simulation.duration=2", "--out", str(out), "--force"], w)
    faults = one_line(p, 2, "which platoonlab did not write")
    gone = [n for n, d in files.items() if not (out / n).is_file() or (out / n).read_bytes() != d]
    faults += [f"{gone} lost"] if gone else []
    left = sorted(set(listing(w)) - {"mine", *(f"mine/{n}" for n in files), "mine/plots", "mine/runs"})
    faults += [f"left {left}"] if left else []
    return faults, f"exit {p.code}: {p.err.strip()[:160]}; the user's 4 files intact: {not gone}"


@trial("2b force-campaign-user-files")
def force_campaign(w: Path):
    out = w / "c"
    first = cli([*SWEEP, "--out", str(out)], w)
    (out / "plots").mkdir(exist_ok=True)
    (out / "plots" / "annotated.png").write_bytes(b"mine")
    (out / "units" / "notes.csv").write_text("mine\n")
    p = cli(["sweep", "lpf-trapezoid", "--vary", "leader.v_cruise=25,28", "--runs", "2", "--jobs", "1", "--set",
             "simulation.duration=2", "--out", str(out), "--force"], w)
    faults = ([] if first.code == 0 else [f"first sweep exit {first.code}: {first.err[-200:]}"])
    faults += one_line(p, 2, "did not write")
    kept = (out / "plots" / "annotated.png").is_file() and (out / "units" / "notes.csv").is_file()
    faults += [] if kept else ["a user's file was deleted"]
    return faults, f"exit {p.code}: {p.err.strip()[:160]}; annotated.png, notes.csv kept: {kept}"


@trial("2c force-indexed-run-folder")
def force_indexed(w: Path):
    faults, said = [], []
    for change in ("edited scenario.toml", "empty user subfolder"):
        out = w / change.replace(" ", "-")
        first = cli([*RUN, "--set", "simulation.duration=2", "--out", str(out)], w)
        if change.startswith("edited"):
            (out / "scenario.toml").write_text((out / "scenario.toml").read_text() + "# my note\n")
        else:
            (out / "mine").mkdir()
        before = listing(out)
        p = cli([*RUN, "--set", "simulation.duration=2", "--out", str(out), "--force"], w)
        faults += [] if first.code == 0 else [f"first run exit {first.code}"]
        faults += one_line(p, 2, "refusing to replace it")
        if listing(out) != before or (change.startswith("edited") and "# my note" not in
                                      (out / "scenario.toml").read_text()):
            faults.append(f"{change}: the folder changed")
        said.append(f"{change}: exit {p.code} ({p.err.strip()[7:90]})")
    return faults, "; ".join(said)


@trial("2d force-replaces-platoonlab-folders")
def force_replaces(w: Path):
    """--force still replaces what platoonlab wrote: a run, a compare and a sweep folder."""
    faults, said = [], []
    cases = {"run": [*RUN, "--set", "simulation.duration=2"],
             "compare": ["compare", "lpf-trapezoid", "-c", "acc", "-c", "cacc", "--set", "simulation.duration=2"],
             "sweep": SWEEP}
    for name, args in cases.items():
        out = w / name
        first = cli([*args, "--out", str(out)], w)
        again = cli([*args, "--out", str(out), "--force"], w)
        if first.code != 0 or again.code != 0:
            faults.append(f"{name}: exit {first.code} then {again.code} with --force: {again.err.strip()[-200:]}")
        said.append(f"{name}: {first.code} then --force {again.code}")
    return faults, "; ".join(said)


def _start_and_signal(w: Path, args: list[str], at: float, sig: int) -> Proc:
    p = Proc(args, w)
    time.sleep(at)
    try:
        os.kill(p.p.pid, sig)
    except ProcessLookupError:
        pass
    return p.wait(120)


@trial("3a kill-9-leftovers")
def kill_leftovers(w: Path):
    """kill -9 while the run writes: the next run into the same parent (another --out) leaves
    nothing of it; SIGTERM and SIGINT leave nothing at once."""
    faults, said = [], []
    parent = w / "runs" / "kill"
    for at in (0.8, 1.5, 2.5, 4.0):
        p = _start_and_signal(w, [*RUN, "--set", "simulation.duration=2000", "--out", str(parent / f"k{at}")], at,
                              signal.SIGKILL)
        left = listing(parent) if parent.exists() else []
        other = cli([*RUN, "--set", "simulation.duration=1", "--out", str(parent / f"other{at}")], w)
        after = [x for x in listing(parent) if f"k{at}" in x.split("/")[0]]  # what is left of this run
        if other.code != 0:
            faults.append(f"the next run exit {other.code}")
        if after and p.code != 0:  # (exit 0: the run had ended, its folder is complete)
            faults.append(f"kill -9 at {at} s: left {after} after the next run")
        said.append(f"at {at}s: the run had ended (exit 0), its folder complete" if p.code == 0 else
                    f"at {at}s: {len(left)} entries left, {len(after)} after the next run")
    for sig in (signal.SIGTERM, signal.SIGINT):
        for at in (0.3, 1.0, 2.5):
            out = w / "runs" / f"sig{sig}-{at}"
            p = _start_and_signal(w, [*RUN, "--set", "simulation.duration=2000", "--out", str(out)], at, sig)
            expect = 130 if sig == signal.SIGINT else 128 + sig
            left = [x for x in listing(w / "runs") if x.startswith(f"sig{sig}-{at}") or x.startswith(f".sig{sig}-{at}")]
            if p.code == 0:  # the run had ended before the signal: a complete folder is right
                continue
            if p.code not in (expect, -sig) or "Traceback" in p.err or len(p.err.strip().splitlines()) > 1:
                faults.append(f"{signal.Signals(sig).name} at {at} s: exit {p.code}, stderr {p.err.strip()[-200:]!r}")
            if left:
                faults.append(f"{signal.Signals(sig).name} at {at} s left {left}")
    said.append("SIGTERM/SIGINT at 0.3/1.0/2.5 s: " + ("clean" if not any("SIG" in f for f in faults) else "faults"))
    return faults, "; ".join(said)


@trial("3b kill-between-renames-of-force")
def kill_renames(w: Path):
    """tests/faults/folder_child.py cuts the --force protocol at each step (the exchange, and the
    fallback's two renames) with SIGKILL: --out is the old or the new complete folder (or, only
    between the fallback's renames, restored by the next holder), and nothing stays."""
    sys.path.insert(0, str(ROOT))
    child = ROOT / "tests" / "faults" / "folder_child.py"
    faults, said = [], []
    steps = [(s, False) for s in ("claimed", "writing", "indexed", "swapped", "released")] + \
            [(s, True) for s in ("indexed", "first-rename", "second-rename", "released")]
    code = ("import sys; from pathlib import Path; from platoonlab.run.folders import atomic_folder\n"
            "with atomic_folder(Path(sys.argv[1]), force=sys.argv[2] == 'force') as tmp:\n"
            "    (tmp / 'result.txt').write_text(sys.argv[3] + '\\n')\n")
    for step, fallback in steps:
        base = w / f"{step}{'-fb' if fallback else ''}"
        base.mkdir()
        out = base / "r"
        subprocess.run([sys.executable, "-c", code, str(out), "new", "old"], check=True)
        subprocess.run([sys.executable, str(child), str(out), step, "SIGKILL"] + (["fallback"] if fallback else []),
                       capture_output=True, timeout=120)
        present = out.is_dir() and (out / ".platoonlab").is_file()
        subprocess.run([sys.executable, "-c", code, str(base / "other"), "new", "x"], check=True)
        content = (out / "result.txt").read_text().split()[0] if (out / "result.txt").is_file() else None
        rest = sorted(set(os.listdir(base)) - {"r", "other"})
        if content not in ("old", "new") or rest:
            faults.append(f"{step}{' (fallback)' if fallback else ''}: --out holds {content}, left {rest}")
        said.append(f"{step}{'*' if fallback else ''}:{content}{'' if present else '(restored)'}")
    return faults, "kill -9 at each step -> --out after the next run: " + ", ".join(said) + " (* two-rename fallback)"


@trial("3c sigint-any-moment")
def sigint_any_moment(w: Path):
    import random

    rng = random.Random(27)
    faults, codes = [], Counter()
    for i in range(30):
        at = rng.uniform(0.0, 4.0) if i >= 6 else [0.0, 0.02, 0.05, 0.1, 0.2, 0.5][i]
        out = w / "runs" / f"i{i}"
        p = _start_and_signal(w, [*RUN, "--set", "simulation.duration=100", "--out", str(out)], at, signal.SIGINT)
        codes[p.code] += 1
        lines = p.err.strip().splitlines()
        # -SIGINT with nothing said: the interpreter's default action, before any code of ours
        # runs (its start-up's first milliseconds); a shell reports it as 130
        silent = p.code == -signal.SIGINT and not lines
        if (p.code not in (130, 0) and not silent) or "Traceback" in p.err or len(lines) > 1:
            # a traceback with no frame of platoonlab's: the interpreter's start-up (site, its
            # .pth files, os), before the entry point's first statement
            ours = "/platoonlab/" in p.err
            where = "in platoonlab" if ours else "in the interpreter's start-up, no platoonlab frame"
            faults.append(f"SIGINT at {at:.3f} s ({where}): exit {p.code}, {len(lines)} lines: "
                          f"{p.err.strip()[-200:]!r}")
        left = [x for x in (listing(w / "runs") if (w / "runs").exists() else []) if f"i{i}" in x.split("/")[0]]
        if p.code != 0 and left:
            faults.append(f"SIGINT at {at:.3f} s left {left}")
    return faults, f"30 SIGINTs at 0-4 s (6 in the first 0.5 s): exit codes {dict(codes)}"


def _refused(w: Path, args: list[str], *expect: str, memory_bound: int = 400 << 20, time_bound: float = 30):
    p = cli(args, w)
    faults = one_line(p, 2, *expect)
    if p.peak > memory_bound:
        faults.append(f"peak {p.peak / 2**20:.0f} MiB")
    if p.took > time_bound:
        faults.append(f"took {p.took:.0f} s")
    left = listing(w)
    faults += [f"left {left[:4]}"] if left else []
    return faults, f"exit {p.code} in {p.took:.1f} s, peak {p.peak / 2**20:.0f} MiB: {p.err.strip()[:170]}"


@trial("4a too-big-2000-followers-1e5-s")
def too_big_followers(w):
    return _refused(w, ["run", "lpf-trapezoid", "--set", "platoon.followers=2000", "--set",
                        "simulation.duration=1e5", "--out", str(w / "r")], "GiB")


@trial("4b too-big-dmpc-horizon-1e6")
def too_big_horizon(w):
    return _refused(w, ["run", "dmpc-paper", "--set", "controller.horizon=1000000", "--out", str(w / "r")],
                    "controller.horizon")


@trial("4c too-big-junction-runs-1e9")
def too_big_junction(w):
    return _refused(w, ["run", "junction-seed-5g", "--set", "runs=1000000000", "--out", str(w / "r")], "runs")


@trial("4d too-big-sweep-runs-1e9")
def too_big_sweep(w):
    return _refused(w, [*SWEEP[:4], "--runs", "1000000000", "--jobs", "1", "--out", str(w / "c")], "--runs")


@trial("4e sweep-timeseries-into-a-small-disk")
def small_disk(w: Path):
    """A 64 MiB tmpfs (root) as the small disk; elsewhere the real disk with runs enough to fill it."""
    disk = w / "small"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(disk)],
                             capture_output=True).returncode == 0
    try:
        runs = "200" if mounted else "100000"
        args = ["sweep", "lpf-trapezoid", "--vary", "network.period=0.1,0.2", "--runs", runs, "--jobs", "1",
                "--timeseries", "0.01", "--out", str(disk / "c")]
        p = cli(args, w)
        faults = one_line(p, 2, "on the disk")
        if p.took > 30:
            faults.append(f"took {p.took:.0f} s (refused after units ran?)")
        left = listing(disk)
        faults += [f"left {left[:4]}"] if left else []
        return faults, (f"{'64 MiB tmpfs' if mounted else 'the real disk'}, --runs {runs} --timeseries 0.01: exit "
                        f"{p.code} in {p.took:.1f} s: {p.err.strip()[:170]}")
    finally:
        if mounted:
            subprocess.run(["umount", str(disk)])


@trial("5 unstable-platoon-report-memory")
def unstable_report(w: Path):
    """The issue's platoon (linear consensus [1, 4, 2], a constant delay, limits lifted to
    1e6 m/s^2, 300 s, report drawn) at the issue's 0.25 s and at 0.6 s (beyond any margin:
    it diverges here), against the stable built-in: peak memory of the process."""
    def unstable(delay):
        return ["--set", 'controller.type="linear-consensus"', "--set", "controller.gains=[1.0, 4.0, 2.0]",
                "--set", "controller.zeta=[0.0, 0.0, 0.0]",
                "--set", f'network={{type="prescribed", delay={{type="constant", value={delay}}}}}',
                "--set", "platoon.u_min=-1e6", "--set", "platoon.u_max=1e6", "--set", 'safety.envelope="none"',
                "--set", "simulation.duration=300"]
    got, faults, spread = {}, [], {}
    for name, sets in (("stable", ["--set", "simulation.duration=300"]), ("0.25 s", unstable(0.25)),
                       ("0.6 s", unstable(0.6))):
        out = w / name.replace(" ", "")
        p = cli(["run", "lpf-trapezoid", *sets, "--out", str(out)], w, timeout=900)
        got[name] = p
        if p.code != 0:
            faults.append(f"{name}: exit {p.code}: {p.err.strip()[-300:]}")
        try:
            spread[name] = json.loads((out / "metrics.json").read_text())["overall"].get("spacing_error_max")
        except (OSError, ValueError, KeyError):
            spread[name] = None
    s = got["stable"].peak
    for name in ("0.25 s", "0.6 s"):
        if got[name].peak > 1.25 * s + (100 << 20):
            faults.append(f"{name}: peak {got[name].peak / 2**20:.0f} MiB vs stable {s / 2**20:.0f} MiB")
    return faults, "300 s with report: " + ", ".join(
        f"{n}: peak {p.peak / 2**20:.0f} MiB in {p.took:.0f} s, spacing error max {spread[n]:.3g} m"
        if spread[n] is not None else f"{n}: exit {p.code}" for n, p in got.items())


def _dask(*args: str) -> subprocess.Popen:
    return subprocess.Popen([str(Path(sys.executable).with_name("dask")), *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


DASK_SWEEP = ["sweep", "lpf-trapezoid", "--vary", "network.period=0.1,0.2,0.3", "--runs", "6", "--chunk", "1",
              "--set", "simulation.duration=20", "--set", "simulation.engine=numpy"]


@trial("6a dask-scheduler-lost")
def dask_lost(w: Path):
    port = _free_port()
    sched = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    time.sleep(4)
    worker = _dask("worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1", "--nthreads", "1", "--no-dashboard")
    out = w / "c"
    faults = []
    try:
        p = Proc([*DASK_SWEEP, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(out)], w)
        for _ in range(6000):
            done = len(list((out / "units").glob("p*.parquet"))) if (out / "units").is_dir() else 0
            if done >= 2 or p.p.poll() is not None:
                break
            time.sleep(0.05)
        os.killpg(sched.pid, signal.SIGKILL)
        p.wait(300)
    finally:
        for proc in (worker, sched):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    errors = [x for x in p.err.splitlines() if x.startswith("error:")]
    if p.code != 2 or len(errors) != 1 or "Traceback" in p.err:
        faults.append(f"exit {p.code}, {len(p.err.splitlines())} stderr lines: {p.err[-300:]!r}")
    line = errors[0] if errors else ""
    for part in ("lost the Dask scheduler", "are kept in", "run the same command again to resume"):
        if part not in line:
            faults.append(f"{part!r} not said")
    kept = len(list((out / "units").glob("p*.parquet"))) if (out / "units").is_dir() else 0
    again = cli([*DASK_SWEEP, "--jobs", "1", "--out", str(out)], w)
    if again.code != 0 or f"{kept} already done" not in again.out:
        faults.append(f"resume: exit {again.code}: {again.out[-200:]} {again.err[-200:]}")
    others = [x for x in p.err.strip().splitlines() if not x.startswith("error:")]
    return faults, (f"exit {p.code}, {len(p.err.strip().splitlines())} stderr line(s): {line[:300]}; the others: "
                    f"{others}; resume exit {again.code}")


@trial("6b dask-no-workers")
def dask_no_workers(w: Path):
    port = _free_port()
    sched = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    time.sleep(4)
    faults, first = [], None
    try:
        p = Proc([*DASK_SWEEP, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(w / "c")], w,
                 env=env(PYTHONUNBUFFERED="1"))
        lines = []

        def read():
            for line in p.p.stderr:
                lines.append((time.perf_counter() - p.start, line.rstrip()))
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        time.sleep(45)
        said = [(t, x) for t, x in lines if "no workers" in x]
        first = said[0][0] if said else None
        if first is None or first > 30:
            faults.append(f"no 'no workers' line within 30 s: {lines[-3:]}")
        counts = {x for _, x in said}
        if len(counts) < 2:
            faults.append("the waiting count does not move")
        worker = _dask("worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1", "--nthreads", "1", "--no-dashboard")
        try:
            p.p.wait(300)
            reader.join(5)
            p.code, p.took = p.p.returncode, time.perf_counter() - p.start
        finally:
            os.killpg(worker.pid, signal.SIGKILL)
    finally:
        os.killpg(sched.pid, signal.SIGKILL)
    if p.code != 0:
        faults.append(f"exit {p.code} once a worker came")
    return faults, (f"first 'no workers' line after {first and round(first, 1)} s, {len(counts)} distinct waiting "
                    f"lines in 45 s; a worker started: exit {p.code}")


@trial("6c dask-scheduler-garbage")
def dask_garbage(w):
    faults, said = [], []
    for address in ("garbage", "tcp://127.0.0.1:1", "tcp://no-such-host.invalid:8786"):
        f, s = _refused(w, [*DASK_SWEEP, "--scheduler", address, "--out", str(w / "c")], "--scheduler",
                        time_bound=5.0)
        faults += [f"{address}: {x}" for x in f]
        said.append(f"{address}: {s}")
    return faults, " | ".join(said)


#: The issue's bad inputs: (args, what the one error line must say).
BAD = {
    "u_max=-1": (["run", "lpf-trapezoid", "--set", "platoon.u_max=-1"], "platoon.u_max"),
    "v_initial=1e300": (["run", "lpf-trapezoid", "--set", "leader.v_initial=1e300"], "leader.v_initial"),
    "followers=true": (["run", "lpf-trapezoid", "--set", "platoon.followers=true"], "platoon.followers"),
    'followers="8"': (["run", "lpf-trapezoid", "--set", 'platoon.followers="8"'], "platoon.followers"),
    'dt="0.01"': (["run", "lpf-trapezoid", "--set", 'simulation.dt="0.01"'], "simulation.dt"),
    "coincident junction vehicles": (["run", "junction-seed-5g", "--set", 'vehicles.1.arm="S"'], "vehicles[1]"),
    "DMPC position_error=[1e9,...]": (["run", "dmpc-paper", "--set",
                                       "platoon.initial.position_error=[1e9, 2.0, 2.0, -2.0, 0.0]"],
                                      "platoon.initial.position_error"),
    "runs=<400 nines>": (["run", "lpf-trapezoid", "--set", "runs=" + "9" * 400], "runs"),
    "sweep --timeseries nan": ([*SWEEP, "--timeseries", "nan"], "--timeseries"),
    "manoeuvre record_period=2**63": (["run", "split", "--set", "simulation.record_period=9223372036854775808"],
                                      "simulation.record_period"),
    "certify --grouping common, 7 followers": (["certify", "lpf-trapezoid", "--grouping", "common"], "--grouping"),
    "deploy --plant ros2 at 30 m/s": (["deploy", "deploy-lpf-loopback", "--plant", "ros2", "--set",
                                       "platoon.followers=2"], "--plant"),
}


@trial("7 bad-inputs")
def bad_inputs(w: Path):
    faults, said = [], []
    for name, (args, field) in BAD.items():
        f, s = _refused(w, [*args, "--out", str(w / "r")], field)
        faults += [f"{name}: {x}" for x in f]
        said.append(f"{name}: {'ok' if not f else 'FAULT'} ({s.split(':', 1)[0]})")
    deep = w / "deep.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    p = cli(["run", str(deep), "--out", str(w / "r")], w)
    deep_faults = one_line(p, 2, "nested too deeply")
    faults += [f"TOML nested 5000 deep: {x}" for x in deep_faults]
    said.append(f"TOML array nested 5000 deep: {'FAULT' if deep_faults else 'ok'} (exit {p.code} in {p.took:.1f} s)")
    deep.unlink()
    new = w / "a" / "b" / "NEW"
    p = cli([*SWEEP, "--resume", "--out", str(new)], w)
    new_faults = one_line(p, 2, "--resume") + ([f"created {listing(w)}"] if (w / "a").exists() else [])
    faults += [f"sweep --resume --out NEW: {x}" for x in new_faults]
    said.append(f"sweep --resume --out NEW: {'FAULT' if new_faults else 'ok'} (exit {p.code}, nothing created)")
    return faults, "; ".join(said)


def run_trials(names: list[str]) -> list[dict]:
    rows = []
    for name, fn in TRIALS.items():
        if names and not any(n in name for n in names):
            continue
        with tempfile.TemporaryDirectory(prefix="hostile-") as folder:
            t = time.perf_counter()
            try:
                faults, evidence = fn(Path(folder))
            except Exception as exc:  # a trial that cannot be made is reported, not hidden
                faults, evidence = [f"the trial failed: {type(exc).__name__}: {exc}"], ""
            took = time.perf_counter() - t
        verdict = "held" if not faults else "MISBEHAVES"
        print(f"{name}: {verdict} ({took:.0f} s, load {load_average():.1f}): {evidence}", flush=True)
        for f in faults:
            print(f"    {f}", flush=True)
        rows.append({"trial": name, "verdict": verdict, "faults": faults, "evidence": evidence,
                     "seconds": round(took, 1)})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", nargs="*", help="run the issue's trials (all, or those whose name holds a word)")
    parser.add_argument("--property", type=int, metavar="N", help="run generated cases 0..N-1")
    parser.add_argument("--first", type=int, default=0, help="the first generated case (with --property)")
    opts = parser.parse_args()
    RESULTS.mkdir(exist_ok=True)
    stamp = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "host": platform.node(),
             "cpus": os.cpu_count(), "load_at_start": load_average()}
    if opts.trials is not None:
        rows = run_trials(opts.trials)
        name = "hostile_trials.json" if not opts.trials else "hostile_trials_some.json"
        (RESULTS / name).write_text(json.dumps({**stamp, "trials": rows}, indent=1) + "\n")
        print(f"{sum(r['verdict'] == 'held' for r in rows)} of {len(rows)} trials held")
    if opts.property:
        result = property_run(opts.property, opts.first)
        (RESULTS / "hostile_property.json").write_text(json.dumps({**stamp, **result}, indent=1) + "\n")
        print(f"{result['cases']} cases in {result['seconds']} s ({result['seconds_per_case']} s a case): "
              f"{result['with_faults']} with faults, {result['hangs']} hangs, {result['tracebacks']} tracebacks; "
              f"{result['ran_to_exit_0']} run/sweep/certify/compare cases exited 0 (their results checked); "
              f"kinds {result['kinds']}, commands {result['commands']}")


if __name__ == "__main__":
    main()
