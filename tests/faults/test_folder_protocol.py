"""The run-folder protocol (run/folders.py) cut at each of its steps: by SIGKILL (nothing can
be held: the next run into the same parent folder puts things right) and by SIGINT or
SIGTERM (held until the step is done). Whatever the step, ``--out`` is the old complete
folder or the new complete one, never missing, never partial; afterwards nothing is left."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from platoonlab.run import folders
from platoonlab.run.folders import INDEX, atomic_folder, sweep_partials
from platoonlab.run.locks import Held, Lock

CHILD = Path(__file__).with_name("folder_child.py")
STEPS = ["claimed", "writing", "indexed", "swapped", "released"]
FALLBACK_STEPS = ["indexed", "first-rename", "second-rename", "released"]
#: The steps after which the new folder is the one in place.
NEW_FROM = {"swapped", "second-rename", "released"}


def old_folder(out: Path) -> None:
    with atomic_folder(out) as tmp:
        (tmp / "result.txt").write_text("old\n")


def content(out: Path) -> str:
    assert (out / INDEX).is_file(), f"{out} is not a complete folder: {sorted(p.name for p in out.iterdir())}"
    return (out / "result.txt").read_text().split()[0]


def run_child(out: Path, step: str, sig: signal.Signals, fallback: bool) -> int:
    proc = subprocess.run([sys.executable, str(CHILD), str(out), step, sig.name] + (["fallback"] if fallback else []),
                          capture_output=True, text=True, timeout=120)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.returncode


CASES = [(s, False) for s in STEPS] + [(s, True) for s in FALLBACK_STEPS]


@pytest.mark.parametrize("step,fallback", CASES, ids=[f"{s}{'-fallback' if f else ''}" for s, f in CASES])
def test_sigkill_at_a_step_never_loses_the_old_folder_and_the_next_run_cleans_up(step, fallback, tmp_path: Path):
    out = tmp_path / "r"
    old_folder(out)
    assert run_child(out, step, signal.SIGKILL, fallback) == -signal.SIGKILL
    expected = "new" if step in NEW_FROM else "old"
    if not os.path.lexists(out):  # only between the fallback's two renames
        assert step == "first-rename"
    else:
        assert content(out) == expected
    # A run into the same parent folder (another --out) restores --out and removes the rest.
    with atomic_folder(tmp_path / "other") as tmp:
        (tmp / "x").write_text("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other", "r"]
    assert content(out) == ("new" if step in NEW_FROM | {"first-rename"} else "old")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
@pytest.mark.parametrize("step,fallback", CASES, ids=[f"{s}{'-fallback' if f else ''}" for s, f in CASES])
def test_sigint_or_sigterm_at_a_step_leaves_one_complete_folder_and_nothing_else(step, fallback, sig, tmp_path: Path):
    out = tmp_path / "r"
    old_folder(out)
    code = run_child(out, step, sig, fallback)
    # Held from the index to the folder in place: a signal while the run writes undoes it,
    # one in the final step lets it finish (and the process still stops with 130).
    assert code == 130
    assert content(out) == ("old" if step in ("claimed", "writing") else "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]  # no partial, no lock file


def test_of_many_claims_on_one_out_exactly_one_holds_it(tmp_path: Path):
    out = tmp_path / "r"
    holders = [subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
               for _ in range(6)]
    said = [p.communicate(timeout=60)[0].strip() for p in holders]
    assert sorted(said) == ["held"] * 5 + ["won"], said


HOLD = """
import sys, time
from pathlib import Path
from platoonlab.run.folders import lock_path
from platoonlab.run.locks import Held, Lock
out = Path(sys.argv[1])
time.sleep(1.0 - time.time() % 1.0)  # all start at the same instant
try:
    lock = Lock.acquire(lock_path(out), {"pid": 0})
except Held:
    print("held")
else:
    time.sleep(3)
    print("won")
"""


def test_a_live_claim_is_refused_and_a_dead_ones_is_free(tmp_path: Path):
    out = tmp_path / "r"
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom pathlib import Path\n"
                               "from platoonlab.run.folders import claim\nlock = claim(Path(sys.argv[1]))\n"
                               "print('ok', flush=True)\ntime.sleep(60)", str(out)],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "ok"
    try:
        with pytest.raises(folders.InputError, match=rf"being written by another run \(pid {holder.pid} "):
            with atomic_folder(out):
                pass
        assert sweep_partials(tmp_path) == [] and folders.lock_path(out).exists()  # a live run's lock stays
    finally:
        holder.kill()
        holder.wait()
    with atomic_folder(out) as tmp:  # its lock died with it
        (tmp / "x").write_text("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_a_sweeper_at_work_makes_a_claim_wait_not_fail(tmp_path: Path):
    # A sweeper holds a lock without a note for as long as it removes a dead run's leftovers:
    # a run claiming that folder meanwhile waits for it instead of being refused.
    out = tmp_path / "r"
    sweeper = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom pathlib import Path\n"
                                "from platoonlab.run.locks import Lock\nlock = Lock.acquire(Path(sys.argv[1]))\n"
                                "print('ok', flush=True)\ntime.sleep(0.5)\nlock.release()",
                                str(folders.lock_path(out))], stdout=subprocess.PIPE, text=True)
    assert sweeper.stdout.readline().strip() == "ok"
    lock = folders.claim(out)
    lock.release()
    sweeper.wait(timeout=30)
    with pytest.raises(Held):  # held with a note: refused at once
        mine = Lock.acquire(folders.lock_path(out), {"pid": 1})
        try:
            Lock.acquire(folders.lock_path(out), {"pid": 2})
        finally:
            mine.release()
