"""Interrupts held while native extensions initialize.

A signal that arrives while a C extension module initializes (Numba, pyarrow, matplotlib
are imported lazily, after a run has started) leaves the module half-made: Python reports
"ImportError: initialization failed" instead of the interrupt, and a half-made Numba can
abort the interpreter at exit. Holding SIGINT/SIGTERM/SIGHUP around such imports delivers
them right after, where they are an ordinary KeyboardInterrupt or termination. The run
folder protocol (run/folders.py) holds them around each of its steps the same way.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

HELD = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextmanager
def signals_deferred():
    """Hold SIGINT, SIGTERM and SIGHUP until the block is done, then act on them. The Python
    handlers are swapped (not the thread's signal mask: the kernel hands a signal to any
    thread that does not block it, and Python then runs the handler in the main thread all
    the same). Main thread only; elsewhere signals are not handled by Python anyway."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = {s: signal.getsignal(s) for s in HELD}
    for s, handler in previous.items():
        if handler is not None:  # None: installed from C, left alone
            signal.signal(s, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        for s, handler in previous.items():
            if handler is not None:
                signal.signal(s, handler)
        for s in dict.fromkeys(pending):
            signal.raise_signal(s)
