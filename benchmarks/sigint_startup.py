"""Ctrl-C in the first instants of the command line (issue 27): SIGINT sent 0..200 ms after
spawning `platoonlab validate lpf-trapezoid`, every 4 ms, and what the user saw. The
reference in the same run is the entry point as it was before the start-up handler (the
source of ``--before REV`` extracted beside, imported first), interleaved with the current
one so that both see the same load.

    .venv/bin/python benchmarks/sigint_startup.py [--repeats 2] [--before 0b1c579]
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def launcher(folder: Path, src: Path | None) -> Path:
    """A console script like the installer's, importing platoonlab from ``src`` if given."""
    path = folder / ("platoonlab-before" if src else "platoonlab-after")
    insert = f"sys.path.insert(0, {str(src)!r})\n" if src else ""
    path.write_text(f"#!{sys.executable}\nimport sys\n{insert}from platoonlab.__main__ import main\n"
                    "if __name__ == '__main__':\n    sys.exit(main())\n")
    path.chmod(0o755)
    return path


def outcome(code: int, err: str) -> str:
    lines = err.strip().splitlines()
    if "Traceback" in err or "Fatal Python error" in err:
        ours = any("/platoonlab/" in line and "File" in line for line in err.splitlines())
        return "traceback in platoonlab's code" if ours else "traceback in the interpreter's start-up"
    if not lines:
        return "killed by the signal, silent (before any handler)" if code == -signal.SIGINT else f"exit {code}, silent"
    if lines == ["interrupted"] and code == 130:
        return "one line 'interrupted', exit 130"
    return f"exit {code}: {lines[-1][:60]}"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--before", default="0b1c579", help="the revision of the reference")
    opts = parser.parse_args()
    # A shell's background job ignores SIGINT, and its children inherit that: the children of a
    # process with a handler start with the default disposition instead.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    env = {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-") as tmp:
        tmp = Path(tmp)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", opts.before, "src/platoonlab"],
                                 capture_output=True, check=True).stdout
        tarfile.open(fileobj=BytesIO(archive)).extractall(tmp / "before")
        scripts = {"before": launcher(tmp, tmp / "before" / "src"), "after": launcher(tmp, None)}
        counts = {name: collections.Counter() for name in scripts}
        for _ in range(opts.repeats):
            for ms in range(0, 201, 4):
                for name, script in scripts.items():
                    proc = subprocess.Popen([str(script), "validate", "lpf-trapezoid"], stdout=subprocess.PIPE,
                                            stderr=subprocess.PIPE, env=env, cwd=tmp)
                    time.sleep(ms / 1000)
                    proc.send_signal(signal.SIGINT)
                    _, err = proc.communicate()
                    counts[name][outcome(proc.returncode, err.decode(errors="replace"))] += 1
    load = os.getloadavg()[0]
    result = {"date": time.strftime("%Y-%m-%d"), "load": round(load, 1), "reference": opts.before,
              "signals_per_variant": 51 * opts.repeats, **{k: dict(v.most_common()) for k, v in counts.items()}}
    print(json.dumps(result, indent=2))
    (HERE / "results" / "sigint_startup.json").write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
