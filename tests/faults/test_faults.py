"""Faults injected into real `platoonlab run` processes: signals at random points, two runs
on one --out, a full disk. Afterwards a run folder is complete or absent, nothing partial
is left (or, after SIGKILL, the next run removes it), and the next run works."""

from __future__ import annotations

import errno
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.run.folders import INDEX, lock_path, partial_path

RUN = ["run", "lpf-trapezoid", "--set", "simulation.duration=60"]  # ~2-4 s: simulate, write, plot


def start(out: Path, *extra: str, cwd: Path) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}
    return subprocess.Popen([sys.executable, "-m", "platoonlab.cli", *RUN, "--out", str(out), *extra], cwd=cwd,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def complete(folder: Path) -> bool:
    index = json.loads((folder / INDEX).read_text())
    return all((folder / name).is_file() for name in index["files"]) and (folder / "manifest.json").is_file()


def leftovers(parent: Path, out: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name != out.name)


# Points in the run (seconds after it claimed --out) at which the signal arrives: during the
# simulation, the Parquet writing and the plotting. Drawn once, reproducibly.
_rng = random.Random(20261214)
POINTS = sorted(round(_rng.uniform(0.0, 3.0), 2) for _ in range(4))


@pytest.mark.slow
@pytest.mark.parametrize("at", POINTS)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name)
def test_a_signal_at_any_point_leaves_a_complete_folder_or_nothing(sig, at: float, tmp_path: Path):
    runs = tmp_path / "runs"
    out = runs / "r"
    proc = start(out, cwd=tmp_path)
    for _ in range(1200):  # the run has begun once it claimed --out (imports done, input checked)
        if lock_path(out).exists() or proc.poll() is not None:
            break
        time.sleep(0.01)
    time.sleep(at)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    if proc.returncode == 0:  # finished before the signal
        assert complete(out)
    else:
        assert proc.returncode in (130, 128 + sig, -sig), (proc.returncode, stderr)
        assert "Traceback" not in stderr
        if out.exists():  # killed once in place; --out never names a partial folder
            assert complete(out)
        if sig != signal.SIGKILL:
            assert leftovers(runs, out) == [] if runs.exists() else True, leftovers(runs, out)
    # The next run on the same --out works and leaves nothing else behind.
    again = start(out, "--force", cwd=tmp_path)
    _, stderr = again.communicate(timeout=120)
    assert again.returncode == 0, stderr
    assert complete(out) and leftovers(runs, out) == []


@pytest.mark.slow
def test_two_runs_on_one_out_one_wins_the_other_is_refused_at_once(tmp_path: Path):
    out = tmp_path / "shared"
    first, second = start(out, cwd=tmp_path), start(out, cwd=tmp_path)
    results = [p.communicate(timeout=120) + (p.returncode,) for p in (first, second)]
    codes = sorted(code for _, _, code in results)
    assert codes == [0, 2], results
    loser = next(err for _, err, code in results if code == 2)
    assert str(out) in loser and "--out" in loser and len(loser.strip().splitlines()) == 1
    assert complete(out) and leftovers(tmp_path, out) == []
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["scenario_name"] == "lpf-trapezoid"


@pytest.mark.slow
def test_a_run_killed_outright_is_cleaned_up_by_the_next_one(tmp_path: Path):
    runs = tmp_path / "runs"
    victim = start(runs / "a", "--set", "simulation.duration=300", cwd=tmp_path)
    for _ in range(600):  # wait until its partial folder exists
        if partial_path(runs / "a").exists():
            break
        time.sleep(0.05)
    victim.kill()
    victim.wait()
    assert partial_path(runs / "a").exists() and lock_path(runs / "a").exists()
    other = start(runs / "b", cwd=tmp_path)  # a run into the same parent folder
    _, stderr = other.communicate(timeout=120)
    assert other.returncode == 0, stderr
    assert sorted(p.name for p in runs.iterdir()) == ["b"]  # its partial folder and lock file are gone
    # Nothing of the killed run's claim on runs/a is left: a new run takes it without --force.
    third = start(runs / "a", cwd=tmp_path)
    assert third.communicate(timeout=120) and third.returncode == 0


def _small_disk(path: Path) -> bool:
    if os.geteuid() != 0:
        return False
    path.mkdir()
    return subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def test_a_full_disk_exits_2_with_one_line_and_leaves_nothing(tmp_path: Path, monkeypatch):
    import platoonlab.core.resources as resources

    disk = tmp_path / "disk"
    mounted = _small_disk(disk)
    try:
        # Refused before any work: the estimate of the folder does not fit.
        result = CliRunner().invoke(app, [*RUN, "--out", str(disk / "x")])
        if mounted:
            assert result.exit_code == 2, result.output
            lines = result.stderr.strip().splitlines()
            assert len(lines) == 1 and "would take" in lines[0] and "free" in lines[0], result.stderr
            assert list(disk.iterdir()) == []
        # The estimate passes (as a smaller one could) but the disk fills while writing.
        monkeypatch.setattr(resources, "PARQUET_RATIO", 0.0)
        monkeypatch.setattr(resources, "REPORT_BYTES", 0)
        if not mounted:  # not root, or no mount here: inject the OSError a full disk raises
            from platoonlab.run.sink import ParquetSink

            def full(*args, **kwargs):
                raise OSError(errno.ENOSPC, "No space left on device", str(disk / "x" / "timeseries.parquet"))

            monkeypatch.setattr(ParquetSink, "write", full)
            disk.mkdir(exist_ok=True)
        result = CliRunner().invoke(app, [*RUN, "--out", str(disk / "x")])
        assert result.exit_code == 2, result.output
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "No space left on device" in lines[0], result.stderr
        assert list(disk.iterdir()) == []
    finally:
        if mounted:
            subprocess.run(["umount", str(disk)], check=False)
