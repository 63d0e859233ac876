"""Interrupts held while native extensions initialize.

A signal that arrives while a C extension module initializes (Numba, pyarrow, matplotlib
are imported lazily, after a run has started) leaves the module half-made: Python reports
"ImportError: initialization failed" instead of the interrupt, and a half-made Numba can
abort the interpreter at exit. Holding SIGINT/SIGTERM/SIGHUP around such imports delivers
them right after, where they are an ordinary KeyboardInterrupt or termination.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

HELD = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextmanager
def signals_deferred():
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
