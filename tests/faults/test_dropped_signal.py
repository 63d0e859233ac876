"""A Ctrl-C that lands inside a callback from C (LLVM calls numba's object-cache hook through
ctypes while a kernel compiles): the interpreter prints the KeyboardInterrupt as "Exception
ignored" and drops it, and the run went on to exit 0 with a traceback (benchmarks/hostile.py,
2 of 30 SIGINTs). The CLI sends the signal again once the callback has returned."""

from __future__ import annotations

import subprocess
import sys

import pytest

CHILD = """
import ctypes, os, signal, sys, time
from platoonlab import cli

signal.signal(signal.SIGINT, cli._on_interrupt)
if sys.argv[1] == "kept":
    cli._keep_dropped_signals()


@ctypes.CFUNCTYPE(None)
def compiled(): # as llvmlite's notify hook: Python called from C
    os.kill(os.getpid(), signal.SIGINT)
    total = 0
    for i in range(100000):  # the handler runs here, inside the callback
        total += i


try:
    compiled()
    time.sleep(3)
except KeyboardInterrupt:
    print("interrupted")
    sys.exit(130)
print("ran on")
"""


@pytest.mark.parametrize("mode", ["kept", "plain"])
def test_a_signal_dropped_inside_a_callback_from_c_is_delivered_again(mode: str):
    proc = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, timeout=60)
    if mode == "kept":
        assert proc.returncode == 130 and proc.stdout.strip() == "interrupted", (proc.stdout, proc.stderr)
        assert proc.stderr == "", proc.stderr
    else:  # the interpreter's own behaviour, which the CLI's hook corrects: the test can fail
        assert proc.returncode == 0 and proc.stdout.strip() == "ran on", (proc.stdout, proc.stderr)
        assert "KeyboardInterrupt" in proc.stderr
