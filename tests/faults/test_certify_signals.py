"""certify stops at a signal while a solver works (issue 27: a per-link LMI ignored SIGTERM for
47 min): the wait for a solve is interruptible, and the folder is complete or absent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from platoonlab.analysis.lmi import solve_in_child


class _Alarm(Exception):
    pass


def _small_lmi():
    import cvxpy as cp

    P = cp.Variable((2, 2), symmetric=True)
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    return cp.Problem(cp.Minimize(0), [P >> np.eye(2), A.T @ P + P @ A << -np.eye(2)]), P


def test_a_solve_in_a_child_gives_the_same_matrices_as_one_in_process():
    problem, P = _small_lmi()
    status = solve_in_child(problem, "CLARABEL")
    assert status == "optimal"
    child = P.value.copy()
    problem.solve(solver="CLARABEL")
    np.testing.assert_allclose(child, P.value, atol=1e-8)


def test_a_signal_kills_the_solving_child_and_reaches_the_caller(monkeypatch):
    """The child is held in a solve that does not return; the handler's exception reaches the
    caller, and the child is gone (killed and reaped) when it does."""
    import cvxpy as cp

    problem, _ = _small_lmi()
    children = []
    fork = os.fork

    def recording_fork():
        pid = fork()
        if pid:
            children.append(pid)
        return pid
    monkeypatch.setattr(os, "fork", recording_fork)
    monkeypatch.setattr(cp.Problem, "solve", lambda self, **kw: time.sleep(3600))  # in the child only

    def alarm(signum, frame):
        raise _Alarm

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, 0.3)
    try:
        with pytest.raises(_Alarm):
            solve_in_child(problem, "CLARABEL")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert len(children) == 1
    with pytest.raises(ChildProcessError):  # reaped already: no such child
        os.waitpid(children[0], os.WNOHANG)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_certify_stopped_inside_the_reference_lmi_leaves_no_folder(sig, tmp_path: Path):
    """common delays on lpf-trapezoid with 4 followers (the largest common LMI certify accepts:
    390 variables, 36 rows, ~20 s for the whole step here); the signal arrives two seconds into
    the reference LMI step (after the collocation line)."""
    out = tmp_path / "certs" / "c"
    env = {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}
    proc = subprocess.Popen([sys.executable, "-m", "platoonlab.cli", "certify", "lpf-trapezoid", "--grouping",
                             "common", "--set", "platoon.followers=4", "--horizon", "20", "--out", str(out)], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if "spectral collocation" in line:
            break
    assert any("spectral collocation" in line for line in seen), (seen, proc.stderr.read())
    time.sleep(2.0)
    start = time.perf_counter()
    proc.send_signal(sig)
    rest, stderr = proc.communicate(timeout=60)
    stopped = time.perf_counter() - start
    print(f"stopped {stopped:.2f} s after {sig.name}")
    assert proc.returncode == (130 if sig == signal.SIGINT else 128 + sig), (proc.returncode, stderr)
    assert "Traceback" not in stderr, stderr
    assert "reference (Jensen LK)" not in rest  # stopped inside the first class's bisection
    assert not out.exists()
    parent = out.parent
    assert not parent.exists() or list(parent.iterdir()) == [], list(parent.iterdir())
