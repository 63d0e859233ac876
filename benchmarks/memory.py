"""Peak memory and folder size of large Monte Carlo runs (issue 12's targets).

Each case runs `platoonlab run` as a separate process under `/usr/bin/time -v` (peak RSS
of the process) and measures the folder it wrote. The reference, in the same run, is the
same scenario in one batch (every run held in memory at once, as before chunking), at the
smaller size only (1000 runs in one batch would need ~30 GB).

    .venv/bin/python benchmarks/memory.py [--runs 200 1000] [--no-reference]
    .venv/bin/python benchmarks/memory.py --runs 100 300 1000 --no-reference --report   # the README's figure

With ``--report`` each run also draws its plots and report.html (as `platoonlab run` does by
default), recorded in results/memory_report.json.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from datetime import date
from pathlib import Path

HERE = Path(__file__).resolve().parent
ONE_BATCH = ("import sys, platoonlab.core.resources as r; r.CHUNK_BYTES = 1 << 62; "
             "from platoonlab.cli import main; sys.argv = ['platoonlab'] + sys.argv[1:]; main()")


def measure(runs: int, out: Path, one_batch: bool = False, report: bool = False) -> dict:
    args = ["run", "lpf-trapezoid", "--set", f"runs={runs}", "--out", str(out)] + ([] if report else ["--no-report"])
    cmd = [sys.executable, "-c", ONE_BATCH, *args] if one_batch else [sys.executable, "-m", "platoonlab.cli", *args]
    proc = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True)
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr).group(1)) * 1024
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", proc.stderr).group(1)
    seconds = sum(float(x) * 60 ** i for i, x in enumerate(reversed(wall.split(":"))))
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) if out.exists() else 0
    return {"runs": runs, "one_batch": one_batch, "report": report, "exit": proc.returncode,
            "peak_rss_gib": round(rss / 2**30, 3), "wall_s": round(seconds, 1), "folder_gib": round(size / 2**30, 3),
            "stdout": proc.stdout.strip().splitlines()[:3]}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, nargs="+", default=[200, 1000])
    parser.add_argument("--no-reference", action="store_true")
    parser.add_argument("--report", action="store_true", help="also the plots and report.html of each run")
    opts = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-") as tmp:
        for runs in opts.runs:
            for one_batch in ([False, True] if runs == min(opts.runs) and not opts.no_reference else [False]):
                out = Path(tmp) / f"r{runs}-{one_batch}"
                row = measure(runs, out, one_batch, report=opts.report)
                rows.append(row)
                print(json.dumps(row))
                shutil.rmtree(out, ignore_errors=True)
    result = {"date": date.today().isoformat(), "scenario": "lpf-trapezoid, every step recorded", "cases": rows}
    name = "memory_report.json" if opts.report else "memory.json"
    (HERE / "results" / name).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
