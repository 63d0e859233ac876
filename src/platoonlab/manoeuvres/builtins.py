"""The built-in manoeuvre set-ups: join-back, leave-middle, split, each nominal or lossy.

A CACC platoon (SUMO CC's defaults, docs/plexe.md: 5 m spacing) at 25 m/s in lane 0 of
a two-lane road; vehicles 4 m long, first-order lag 0.5 s, commands in [-6, 2.5] m/s^2.
"""

from __future__ import annotations

import numpy as np

from .setup import Manoeuvre, Setup

SPEED = 25.0  # [m/s]
LENGTH = 4.0  # [m]
SPACING = 5.0  # [m]
LOSSY = 0.10  # the lossy variants' loss per beacon and link


def _platoon(members: int, extra_position=(), extra_lane=(), duration=60.0, dt=0.01, loss=0.0,
             manoeuvres=()) -> Setup:
    n = members + len(extra_position)
    position = np.concatenate([-np.arange(members) * (SPACING + LENGTH), np.asarray(extra_position, float)])
    lane = np.concatenate([np.zeros(members, np.int64), np.asarray(extra_lane, np.int64)])
    pred = np.concatenate([np.arange(members) - 1, np.full(n - members, -1)])
    lead = np.concatenate([np.zeros(members, np.int64), np.full(n - members, -1)])
    steps = int(round(duration / dt))
    return Setup(dt=dt, duration=duration, position=position, speed=np.full(n, SPEED), lane=lane, pred0=pred,
                 lead0=lead, cruise=np.full(n, SPEED), length=np.full(n, LENGTH), lag=np.full(n, 0.5),
                 u_min=np.full(n, -6.0), u_max=np.full(n, 2.5), leader_speed=np.full(steps + 1, SPEED),
                 leader_accel=np.zeros(steps + 1), loss=loss, manoeuvres=tuple(manoeuvres))


def join_back(loss: float = 0.0) -> Setup:
    """Vehicle 4 in lane 1, 60 m behind the last of a 4-vehicle platoon, joins at its back (t = 2 s)."""
    last = -3 * (SPACING + LENGTH)
    return _platoon(4, extra_position=[last - 60.0], extra_lane=[1], loss=loss, duration=80.0,
                    manoeuvres=[Manoeuvre("join-back", at=2.0, vehicle=4, leader=0)])


def leave_middle(loss: float = 0.0) -> Setup:
    """Vehicle 2 of a 6-vehicle platoon leaves to lane 1 (t = 5 s); vehicle 3 closes the gap."""
    return _platoon(6, loss=loss, manoeuvres=[Manoeuvre("leave", at=5.0, vehicle=2, leader=0)])


def split(loss: float = 0.0) -> Setup:
    """A 6-vehicle platoon splits at vehicle 3 (t = 5 s): 3, 4, 5 become a platoon led by 3."""
    return _platoon(6, loss=loss, manoeuvres=[Manoeuvre("split", at=5.0, vehicle=3, leader=0)])


BUILTINS = {
    "join-back": lambda: join_back(), "join-back-lossy": lambda: join_back(LOSSY),
    "leave-middle": lambda: leave_middle(), "leave-middle-lossy": lambda: leave_middle(LOSSY),
    "split": lambda: split(), "split-lossy": lambda: split(LOSSY),
}
