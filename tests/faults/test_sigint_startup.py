"""Ctrl-C before the CLI's handlers are in place (issue 27: a 23-42 line KeyboardInterrupt
traceback, exit -2): from the first line of platoonlab.__main__ on, one line and exit 130.
(The interpreter's own start-up before it, site's .pth files included, is measured in
benchmarks/sigint_startup.py, not ours to handle.)"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

ENV = {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}


def python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=120)


@pytest.mark.parametrize("where", [
    # right after the entry point's module is imported, before main() runs
    "import platoonlab.__main__ as m; os.kill(os.getpid(), signal.SIGINT); time.sleep(30)",
    # while main() imports the CLI (typer, rich ...), before the CLI installs its handlers
    "import builtins, platoonlab.__main__ as m\n"
    "real = builtins.__import__\n"
    "def hook(name, *a, **k):\n"
    "    if name == 'cli' or name.endswith('.cli'): os.kill(os.getpid(), signal.SIGINT); time.sleep(30)\n"
    "    return real(name, *a, **k)\n"
    "builtins.__import__ = hook\n"
    "m.main()",
])
def test_sigint_before_the_cli_handlers_is_one_line_and_exit_130(where: str):
    proc = python("import os, signal, time\n" + where)
    assert proc.returncode == 130, (proc.returncode, proc.stderr)
    assert proc.stderr == "interrupted\n"


def test_the_entry_point_hands_sigint_to_the_cli_and_leaves_an_ignored_one_ignored():
    proc = python("import signal, platoonlab.__main__ as m, platoonlab.cli as cli\n"
                  "assert signal.getsignal(signal.SIGINT) is m._interrupted_at_startup\n"
                  "cli.main = lambda: print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)\n"
                  "m.main()")
    assert proc.returncode == 0 and proc.stdout.strip() == "True", proc.stderr
    proc = python("import signal; signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                  "import platoonlab.__main__\n"
                  "print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)")
    assert proc.stdout.strip() == "True", proc.stderr


def test_importing_the_package_installs_no_handler():
    proc = python("import signal, platoonlab; print(platoonlab.__version__, "
                  "signal.getsignal(signal.SIGINT) is signal.default_int_handler)")
    assert proc.stdout.split() == ["0.1.0", "True"], proc.stderr
