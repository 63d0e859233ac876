"""Actuator attacks (seed: "Spoofing"): an internal adversary adds a constant offset to a
vehicle's acceleration (seed: +3.5 m/s^2 on vehicle 3 from t > 70 s; also on all vehicles).

The offset enters at the actuator, after the controller and the saturation: the vehicle's
acceleration follows command + offset through its engine lag, and its beacons report the
command its controller gave (the adversary hides behind it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schedule import Schedule


@dataclass(frozen=True)
class Spoofing:
    targets: tuple[int, ...]
    schedule: Schedule
    offset: float  # [m/s^2]


def actuator_offsets(attacks: list, time: np.ndarray, n: int) -> np.ndarray:
    """(K+1, N) acceleration offsets [m/s^2] on the time grid."""
    out = np.zeros((time.size, n))
    for attack in attacks:
        on = attack.schedule.active(time)
        for i in attack.targets:
            out[on, i] += attack.offset
    return out
