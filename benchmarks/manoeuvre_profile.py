"""Where the manoeuvre loop's time goes (issue 28): each stage of manoeuvres/loop.simulate
timed by wrapping it (perf_counter around every call; the wrappers add ~1 us a call),
join-back-lossy as in manoeuvres.py's speed part; shares of the same run's wall time.

    .venv/bin/python benchmarks/manoeuvre_profile.py [--runs 100]

Indented rows are inside ``command`` (the radar, the lateral overlap, the laws).
"""

from __future__ import annotations

import argparse
import collections
import time

from platoonlab.core.rng import run_keys
from platoonlab.manoeuvres import builtin, laws, loop, simulate
from platoonlab.manoeuvres import messages as msg
from platoonlab.manoeuvres.protocol import Supervisor
from platoonlab.network.beacons import BeaconNetwork
from platoonlab.vehicles.dynamics import ZeroOrderHold

SPENT, CALLS = collections.Counter(), collections.Counter()
STAGES = [
    (BeaconNetwork, "step", "beacons: BeaconNetwork.step"),
    (msg.MessageRing, "write", "messages: ring.write"),
    (msg.MessageRing, "delivered", "messages: ring.delivered"),
    (msg, "inbox", "messages: inbox"),
    (loop._Run, "adopt", "formations: adopt"),
    (Supervisor, "outgoing", "supervisor: outgoing"),
    (Supervisor, "count_sent", "supervisor: count_sent"),
    (Supervisor, "step", "supervisor: step"),
    (loop._Run, "lanes", "lane changes: lanes"),
    (loop._Run, "command", "command (all, incl. radar and laws)"),
    (loop, "radar", "  of which radar (lanes.radar)"),
    (loop, "overlapping", "  of which lateral overlap"),
    (laws, "cacc", "  of which laws.cacc"),
    (laws, "acc", "  of which laws.acc"),
    (laws, "cruise", "  of which laws.cruise"),
    (ZeroOrderHold, "command", "integrator: saturation"),
    (ZeroOrderHold, "advance", "integrator: advance"),
    (loop, "bumper_gaps", "collisions: bumper_gaps"),
]


def timed(owner, name: str, label: str) -> None:
    fn = getattr(owner, name)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            SPENT[label] += time.perf_counter() - start
            CALLS[label] += 1
    setattr(owner, name, wrapper)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    args = parser.parse_args()
    for stage in STAGES:
        timed(*stage)
    setup = builtin("join-back-lossy")
    simulate(setup, run_keys(2028, 2))  # compiles the kernels
    SPENT.clear()
    CALLS.clear()
    start = time.perf_counter()
    simulate(setup, run_keys(2028, args.runs))
    wall = time.perf_counter() - start
    print(f"join-back-lossy, {args.runs} runs, {setup.n_steps + 1} steps: wall {wall:.2f} s (wrapped)\n")
    print("| stage | s | share | us per call |")
    print("|---|---:|---:|---:|")
    for _, _, label in STAGES:
        print(f"| {label} | {SPENT[label]:.2f} | {SPENT[label] / wall:.1%} | {1e6 * SPENT[label] / CALLS[label]:.0f} |")
    rest = wall - sum(s for label, s in SPENT.items() if not label.startswith("  "))
    print(f"| rest of the loop body (collision masks, recording, history) | {rest:.2f} | {rest / wall:.1%} | |")


if __name__ == "__main__":
    main()
