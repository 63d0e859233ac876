"""``--force`` and user files: of runs started together on one ``--out`` exactly one wins and
the others exit 2 at once; ``--force`` never deletes or overwrites what a user put in a run,
compare or campaign folder; Ctrl-C at any moment of a command is one line and exit 130."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.run.folders import INDEX, atomic_folder

runner = CliRunner()
RUN = ["run", "lpf-trapezoid", "--set", "simulation.duration=60", "--no-report"]
SWEEP = ["sweep", "lpf-trapezoid", "--vary", "network.period=0.1,0.2", "--runs", "2", "--jobs", "1",
         "--set", "simulation.duration=2", "--set", "leader.t_start=0.5"]


def env() -> dict:
    return {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}


def console_script() -> list[str]:
    script = Path(sys.executable).with_name("platoonlab")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "platoonlab"]


def tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))}


# --------------------------------------------------------------------------- races
@pytest.mark.slow
def test_five_runs_with_force_on_one_out_one_wins_and_its_results_are_the_folder(tmp_path: Path):
    out = tmp_path / "race"
    first = runner.invoke(app, [*RUN, "--set", "simulation.duration=5", "--out", str(out)])
    assert first.exit_code == 0, first.output
    procs = {seed: subprocess.Popen([*console_script(), *RUN, "--out", str(out), "--force", "--set", f"seed={seed}"],
                                    cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for seed in range(11, 16)}
    results = {seed: p.communicate(timeout=300) + (p.returncode,) for seed, p in procs.items()}
    winners = [seed for seed, (_, _, code) in results.items() if code == 0]
    assert len(winners) == 1, {s: (c, e) for s, (_, e, c) in results.items()}
    for seed, (_, stderr, code) in results.items():
        if seed not in winners:
            assert code == 2 and len(stderr.strip().splitlines()) == 1, stderr
            assert "being written by another run" in stderr and str(out) in stderr
    assert json.loads((out / "manifest.json").read_text())["seed"] == winners[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["race"]


# --------------------------------------------------------------------------- user files
def a_run_folder(out: Path) -> None:
    with atomic_folder(out) as tmp:
        (tmp / "scenario.toml").write_text("name = 'x'\n")
        (tmp / "plots").mkdir()
        (tmp / "plots" / "fig.png").write_bytes(b"png" * 100)


USER_CHANGES = {
    "a file of the user's": (lambda d: (d / "my_measurements.parquet").write_bytes(b"PAR1"),
                             "holds my_measurements.parquet, which platoonlab did not write"),
    "a file in a subfolder": (lambda d: (d / "plots" / "fig1.png").write_bytes(b"x"),
                              "holds plots/fig1.png, which platoonlab did not write"),
    "an edited file of the same size": (lambda d: (d / "scenario.toml").write_text("name = 'y'\n"),
                                        "holds scenario.toml, changed since platoonlab wrote it"),
    "an edited file": (lambda d: (d / "scenario.toml").write_text("name = 'mine'\n"),
                       "holds scenario.toml, changed since platoonlab wrote it"),
    "an empty folder": (lambda d: (d / "runs").mkdir(), "holds the folder runs/, which platoonlab did not make"),
    "a link": (lambda d: (d / "data").symlink_to("/etc"), "holds data, a link platoonlab did not make"),
    "no index": (lambda d: (d / INDEX).unlink(), "holds plots, which platoonlab did not write (no index .platoonlab here)"),
}


@pytest.mark.parametrize("change", list(USER_CHANGES))
def test_force_refuses_a_run_folder_holding_what_platoonlab_did_not_write(change: str, tmp_path: Path):
    out = tmp_path / "r"
    a_run_folder(out)
    make, reason = USER_CHANGES[change]
    make(out)
    before = tree(out)
    with pytest.raises(Exception) as refused:
        with atomic_folder(out, force=True) as tmp:
            (tmp / "scenario.toml").write_text("new\n")
    assert reason in str(refused.value) and "refusing to replace it" in str(refused.value)
    assert tree(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_force_refuses_a_file_put_in_the_folder_while_the_run_wrote(tmp_path: Path):
    out = tmp_path / "r"
    a_run_folder(out)
    with pytest.raises(Exception, match="holds notes.txt, which platoonlab did not write .since the run started."):
        with atomic_folder(out, force=True) as tmp:
            (out / "notes.txt").write_text("mine")
            (tmp / "scenario.toml").write_text("new\n")
    assert (out / "notes.txt").read_text() == "mine" and (out / "plots" / "fig.png").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_force_replaces_what_platoonlab_wrote_even_copied_elsewhere(tmp_path: Path):
    # A copy (new times, same bytes) is still platoonlab's: recognised by the files' sha256.
    import shutil

    a_run_folder(tmp_path / "orig")
    shutil.copytree(tmp_path / "orig", tmp_path / "r", copy_function=shutil.copy)
    os.utime(tmp_path / "r" / "scenario.toml", (1, 1))
    with atomic_folder(tmp_path / "r", force=True) as tmp:
        (tmp / "scenario.toml").write_text("new\n")
    assert (tmp_path / "r" / "scenario.toml").read_text() == "new\n" and not (tmp_path / "r" / "plots").exists()


def test_force_on_a_compare_folder_with_a_user_file_refuses_it(tmp_path: Path):
    out = tmp_path / "cmp"
    args = ["compare", "lpf-trapezoid", "-c", "scenario", "--out", str(out), "--set", "simulation.duration=2"]
    assert runner.invoke(app, args).exit_code == 0
    (out / "runs" / "trial1.txt").write_text("mine")
    result = runner.invoke(app, [*args, "--force"])
    assert result.exit_code == 2 and "runs/trial1.txt" in result.stderr, result.output
    assert (out / "runs" / "trial1.txt").read_text() == "mine"


@pytest.mark.parametrize("where", ["plots/annotated.png", "units/notes.csv", "timeseries/mine.parquet",
                                   "my_notes.md"])
def test_force_on_a_campaign_folder_with_a_user_file_refuses_it(where: str, tmp_path: Path):
    out = tmp_path / "c"
    done = runner.invoke(app, [*SWEEP, "--out", str(out)])
    assert done.exit_code == 0, done.output
    assert any((out / "plots").glob("*.png"))
    (out / where).parent.mkdir(exist_ok=True)
    (out / where).write_text("mine")
    before = tree(out)
    other = runner.invoke(app, [*SWEEP, "--out", str(out), "--runs", "3", "--force"])  # another campaign
    assert other.exit_code == 2 and where in other.stderr and "refusing to replace it" in other.stderr, other.output
    assert len(other.stderr.strip().splitlines()) == 1
    assert tree(out) == before
    (out / where).unlink()  # without it, --force replaces the campaign
    replaced = runner.invoke(app, [*SWEEP, "--out", str(out), "--runs", "3", "--force"])
    assert replaced.exit_code == 0, replaced.output
    assert json.loads((out / "campaign.json").read_text())["runs"] == 3


def test_sweep_resume_into_a_new_folder_creates_nothing(tmp_path: Path):
    out = tmp_path / "a" / "b" / "new"
    result = runner.invoke(app, [*SWEEP, "--out", str(out), "--resume"])
    assert result.exit_code == 2 and "nothing to resume" in result.stderr, result.output
    assert list(tmp_path.iterdir()) == []


def test_two_sweeps_on_one_folder_one_is_refused_at_once(tmp_path: Path):
    out = tmp_path / "c"
    slow = subprocess.Popen([*console_script(), *SWEEP, "--set", "simulation.duration=60", "--out", str(out)],
                            cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(3000):
            if (out / "campaign.json").exists() or slow.poll() is not None:
                break
            time.sleep(0.01)
        second = runner.invoke(app, [*SWEEP, "--out", str(out), "--force"])
        assert second.exit_code == 2 and "being written by another sweep" in second.stderr, second.output
    finally:
        slow.kill()
        slow.wait()


# --------------------------------------------------------------------------- Ctrl-C
_rng = random.Random(27)
#: From 0.1 s: before that the interpreter itself starts (site.py, ~40-60 ms here), where no
#: code of platoonlab can answer Ctrl-C yet. Up to the end of the run (~1.5-3 s) and its exit.
MOMENTS = sorted(round(_rng.uniform(0.1, 3.0), 3) for _ in range(10))


@pytest.mark.slow
@pytest.mark.parametrize("at", MOMENTS)
def test_ctrl_c_at_any_moment_is_one_line_and_exit_130(at: float, tmp_path: Path):
    out = tmp_path / "runs" / "r"
    proc = subprocess.Popen([*console_script(), *RUN, "--out", str(out)], cwd=tmp_path, env=env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(at)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    if proc.returncode == 0:
        return
    # One line for the interrupt; before it, piped, only the lines of the phases that had
    # ended ("simulating lpf-trapezoid (1 run) ... 1.1 s": cli.py, one line per long phase).
    lines = stderr.strip().splitlines()
    assert proc.returncode == 130 and lines[-1:] == ["interrupted"], (proc.returncode, stderr)
    assert all(re.fullmatch(r".+ \.\.\. \d+\.\d s", line) for line in lines[:-1]), stderr
    assert not (tmp_path / "runs").exists() or list((tmp_path / "runs").iterdir()) == []
