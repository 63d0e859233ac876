"""Leftovers of the pid-named folder protocol (before the OS locks: run/legacy.py), swept by
the next run into the same parent when their writer is dead and they hold only what that
protocol wrote: complete results put in place, a replacement cut between its renames
completed or undone, the rest removed; a live writer's, another host's or a user's stays."""

from __future__ import annotations

import json
import os
import socket
import subprocess
from pathlib import Path

from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.run import folders
from platoonlab.run.folders import INDEX, sweep_partials
from platoonlab.run.legacy import OWNER

runner = CliRunner()


def dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def run_folder(path: Path, content: str) -> Path:
    """A folder as platoonlab wrote it: its files and their index."""
    path.mkdir(parents=True)
    (path / "metrics.json").write_text(content)
    (path / "plots").mkdir()
    (path / "plots" / "a.png").write_bytes(b"png")
    folders._write_index(path)
    return path


def owner_file(folder: Path, pid: int, host: str | None = None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / OWNER).write_text(json.dumps({"pid": pid, "start": None, "host": host or socket.gethostname()}))


def listing(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir())


def test_a_force_cut_between_its_renames_is_completed_by_the_next_run_into_the_parent(tmp_path: Path):
    pid = dead_pid()
    run_folder(tmp_path / f".r.partial-{pid}", "new")
    run_folder(tmp_path / f".r.partial-{pid}-old", "old")
    result = runner.invoke(app, ["run", "lpf-trapezoid", "--no-report", "--set", "simulation.duration=0.3",
                                 "--set", "simulation.engine=numpy", "--out", str(tmp_path / "another")])
    assert result.exit_code == 0, result.output
    assert listing(tmp_path) == ["another", "r"]
    assert (tmp_path / "r" / "metrics.json").read_text() == "new"
    assert folders.foreign_entry(tmp_path / "r") is None


def test_an_incomplete_replacement_is_undone(tmp_path: Path):
    pid = dead_pid()
    owner_file(tmp_path / f".r.partial-{pid}", pid)  # still being written: its owner file in it
    (tmp_path / f".r.partial-{pid}" / "timeseries.parquet").write_bytes(b"half")
    run_folder(tmp_path / f".r.partial-{pid}-old", "old")
    assert sweep_partials(tmp_path) == [tmp_path / "r"]
    assert listing(tmp_path) == ["r"]
    assert (tmp_path / "r" / "metrics.json").read_text() == "old"


def test_complete_results_take_the_place_of_their_empty_claim(tmp_path: Path):
    pid = dead_pid()
    (tmp_path / "r").mkdir()  # the claim, its owner file already removed
    run_folder(tmp_path / f".r.partial-{pid}", "new")
    sweep_partials(tmp_path)
    assert listing(tmp_path) == ["r"] and (tmp_path / "r" / "metrics.json").read_text() == "new"


def test_a_partial_beside_a_finished_folder_is_removed_and_the_folder_kept(tmp_path: Path):
    pid = dead_pid()
    run_folder(tmp_path / "r", "kept")
    owner_file(tmp_path / f".r.partial-{pid}", pid)
    run_folder(tmp_path / f".r.partial-{pid}-old", "replaced")  # the rmtree after the second rename was cut
    sweep_partials(tmp_path)
    assert listing(tmp_path) == ["r"] and (tmp_path / "r" / "metrics.json").read_text() == "kept"


def test_a_dead_runs_claim_is_removed(tmp_path: Path):
    owner_file(tmp_path / "r", dead_pid())
    sweep_partials(tmp_path)
    assert listing(tmp_path) == []


def test_what_a_live_writer_another_host_or_a_user_owns_stays(tmp_path: Path):
    pid = dead_pid()
    owner_file(tmp_path / f".live.partial-{os.getpid()}", os.getpid())  # this process: alive
    run_folder(tmp_path / f".live.partial-{os.getpid()}-old", "old")
    owner_file(tmp_path / f".far.partial-{pid}", pid, host="another-host.invalid")
    owner_file(tmp_path / f".mine.partial-{pid}", pid)
    (tmp_path / f".mine.partial-{pid}" / "notes.txt").write_text("a user's")  # no index: whose?
    (tmp_path / f".mine.partial-{pid}" / OWNER).unlink()
    run_folder(tmp_path / f".edited.partial-{pid}-old", "old")
    (tmp_path / f".edited.partial-{pid}-old" / "metrics.json").write_text("edited by hand")
    owner_file(tmp_path / "claimed", pid)
    (tmp_path / "claimed" / "mine.csv").write_text("1,2")
    owner_file(tmp_path / "other", os.getpid())
    (tmp_path / f".{'x' * 10}.partial-12abc").mkdir()  # not a pid
    before = listing(tmp_path)
    assert sweep_partials(tmp_path) == []
    assert listing(tmp_path) == before
    assert (tmp_path / f".edited.partial-{pid}-old" / "metrics.json").read_text() == "edited by hand"


def test_the_pid_protocol_never_runs_over_a_live_run_of_the_locks(tmp_path: Path):
    from platoonlab.run.locks import Lock

    pid = dead_pid()
    run_folder(tmp_path / f".r.partial-{pid}-old", "old")
    lock = Lock.acquire(folders.lock_path(tmp_path / "r"), {"pid": os.getpid()})
    try:
        assert sweep_partials(tmp_path) == []
        assert (tmp_path / f".r.partial-{pid}-old").is_dir()
    finally:
        lock.release()
    assert sweep_partials(tmp_path) == [tmp_path / "r"]
    assert (tmp_path / "r" / "metrics.json").read_text() == "old" and INDEX in os.listdir(tmp_path / "r")
