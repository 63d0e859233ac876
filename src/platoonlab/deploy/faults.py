"""Faults a deployed run can be given (``--fault``), parsed from one short text each:

    kill:V@T          SIGKILL vehicle V's process at T [s] after the start
    freeze:V@T+D      SIGSTOP it at T, SIGCONT D [s] later (it then skips the steps it missed)
    late:V+L          every beacon from V is delivered L [s] later than the channel says
    duplicate:V       V sends every beacon twice
    reorder:V         V swaps each pair of consecutive beacons (the older one arrives second)
    clock:V+X         V's realtime clock is off by X [s]: its timestamps and ages shift by X

The others are not told: they keep running on what they receive (docs/deploy.md, Faults).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_PATTERNS = {
    "kill": r"kill:(\d+)@([0-9.]+)",
    "freeze": r"freeze:(\d+)@([0-9.]+)\+([0-9.]+)",
    "late": r"late:(\d+)\+([0-9.]+)",
    "duplicate": r"duplicate:(\d+)",
    "reorder": r"reorder:(\d+)",
    "clock": r"clock:(\d+)\+(-?[0-9.]+)",
}


@dataclass(frozen=True)
class Fault:
    kind: str
    vehicle: int
    at: float = 0.0  # [s] after the start (kill, freeze)
    value: float = 0.0  # freeze: duration [s]; late: extra delay [s]; clock: offset [s]

    def text(self) -> str:
        return {"kill": f"kill:{self.vehicle}@{self.at:g}", "freeze": f"freeze:{self.vehicle}@{self.at:g}+{self.value:g}",
                "late": f"late:{self.vehicle}+{self.value:g}", "duplicate": f"duplicate:{self.vehicle}",
                "reorder": f"reorder:{self.vehicle}", "clock": f"clock:{self.vehicle}+{self.value:g}"}[self.kind]


def parse_fault(text: str, n_vehicles: int) -> Fault:
    """ValueError with the accepted forms when ``text`` is not one of them."""
    kind = text.split(":", 1)[0]
    match = re.fullmatch(_PATTERNS.get(kind, r"$^"), text.strip())
    if match is None:
        raise ValueError(f"{text!r} is not a fault; expected one of kill:V@T, freeze:V@T+D, late:V+L, "
                         "duplicate:V, reorder:V, clock:V+X")
    vehicle = int(match.group(1))
    if not 0 <= vehicle < n_vehicles:
        raise ValueError(f"{text!r}: vehicle {vehicle} is not in the platoon (0..{n_vehicles - 1})")
    numbers = [float(g) for g in match.groups()[1:]]
    if kind in ("kill", "freeze"):
        return Fault(kind, vehicle, at=numbers[0], value=numbers[1] if kind == "freeze" else 0.0)
    return Fault(kind, vehicle, value=numbers[0] if numbers else 0.0)


def vehicle_faults(faults: list[Fault], vehicle: int) -> dict:
    """What vehicle ``vehicle``'s own process applies (the launcher applies kill and freeze)."""
    own = {}
    for f in faults:
        if f.vehicle == vehicle and f.kind in ("duplicate", "reorder"):
            own[f.kind] = True
        if f.vehicle == vehicle and f.kind == "clock":
            own["clock_offset"] = f.value
    return own


def late_senders(faults: list[Fault]) -> dict[int, float]:
    """Sender -> extra delay [s] every receiver adds to its beacons."""
    return {f.vehicle: f.value for f in faults if f.kind == "late"}
