"""A four-arm junction of two-lane roads, its routes, and which routes conflict.

Coordinates [m]: the junction centre at (0, 0), arms N (+y), E (+x), S (-y), W (-x), right-
hand traffic, one lane per direction of width w. The conflicting area (CA) is the square
|x|, |y| <= h with h = ca_size / 2. A vehicle from arm S drives north in the lane x = +w/2;
inside the CA it goes straight on, or turns right on a quarter circle of radius h - w/2
centred on the CA corner (h, -h), or left on one of radius h + w/2 centred on (-h, -h); it
leaves on the exit lane of its destination arm. The other arms are the same, rotated.

Along its path a vehicle's arc length s runs from 0 (the arm's outer end) to
``length``; it reaches the CA at s_in = arm_length - h and leaves it at s_out = s_in +
inside length. Its signed distance to the CA is p = s_in - s (the seed's p_i(t)).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

ARMS = ("N", "E", "S", "W")
TURNS = ("straight", "right", "left")
# Heading of a vehicle approaching from each arm, as a rotation of the S-arm layout.
_ROTATION = {"S": 0.0, "E": np.pi / 2, "N": np.pi, "W": 3 * np.pi / 2}


def destination(arm: str, turn: str) -> str:
    """The arm a route from ``arm`` with ``turn`` leaves by."""
    k = ARMS.index(arm)  # N, E, S, W: clockwise
    step = {"straight": 2, "right": -1, "left": 1}[turn]  # from S: right -> E, left -> W
    return ARMS[(k + step) % 4]


@dataclass(frozen=True)
class Junction:
    arm_length: float = 200.0  # [m] from an arm's outer end to the junction centre
    lane_width: float = 3.5  # [m]
    ca_size: float = 7.0  # [m] side of the square conflicting area
    cz_radius: float = 150.0  # [m] distance to the CA under which vehicles cooperate
    vehicle_width: float = 2.0  # [m] two paths closer than this inside the CA conflict

    @property
    def h(self) -> float:
        return self.ca_size / 2


@dataclass(frozen=True)
class Route:
    junction: Junction
    arm: str
    turn: str

    @property
    def name(self) -> str:
        return f"{self.arm}-{self.turn}"

    @property
    def radius(self) -> float:
        j = self.junction
        return {"straight": np.inf, "right": j.h - j.lane_width / 2, "left": j.h + j.lane_width / 2}[self.turn]

    @property
    def inside(self) -> float:
        """Path length inside the CA [m]."""
        if self.turn == "straight":
            return self.junction.ca_size
        return np.pi / 2 * self.radius

    @property
    def s_in(self) -> float:
        return self.junction.arm_length - self.junction.h

    @property
    def s_out(self) -> float:
        return self.s_in + self.inside

    @property
    def length(self) -> float:
        return self.s_out + self.junction.arm_length - self.junction.h

    def point(self, s) -> np.ndarray:
        """(…, 2) positions at arc lengths s (clipped to the path)."""
        j = self.junction
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        w2, h = j.lane_width / 2, j.h
        x = np.empty(s.shape)
        y = np.empty(s.shape)
        before = s <= self.s_in
        x[before], y[before] = w2, -j.arm_length + s[before]
        inside = (s > self.s_in) & (s < self.s_out)
        after = s >= self.s_out
        u = s[inside] - self.s_in  # arc length inside
        rest = s[after] - self.s_out
        if self.turn == "straight":
            x[inside], y[inside] = w2, -h + u
            x[after], y[after] = w2, h + rest
        elif self.turn == "right":
            r = self.radius
            phi = u / r  # centre (h, -h): from angle pi to pi/2
            x[inside], y[inside] = h + r * np.cos(np.pi - phi), -h + r * np.sin(np.pi - phi)
            x[after], y[after] = h + rest, -w2
        else:
            r = self.radius
            phi = u / r  # centre (-h, -h): from angle 0 to pi/2
            x[inside], y[inside] = -h + r * np.cos(phi), -h + r * np.sin(phi)
            x[after], y[after] = -h - rest, w2
        rot = _ROTATION[self.arm]
        c, sn = np.cos(rot), np.sin(rot)
        return np.stack([c * x - sn * y, sn * x + c * y], axis=-1)

    @cached_property
    def inside_samples(self) -> np.ndarray:
        return self.point(np.linspace(self.s_in, self.s_out, 200))


@lru_cache(maxsize=4096)
def conflict(a: Route, b: Route) -> bool:
    """Do two routes conflict inside the CA: the same entry lane, or paths closer than a
    vehicle width somewhere inside it. (Cached: a junction has at most 12 x 12 route pairs,
    and every run of a Monte Carlo asks again.)"""
    if a.arm == b.arm:
        return True
    d = np.linalg.norm(a.inside_samples[:, None, :] - b.inside_samples[None, :, :], axis=-1)
    return bool(d.min() < a.junction.vehicle_width)


def conflict_table(routes: list[Route]) -> np.ndarray:
    n = len(routes)
    table = np.zeros((n, n), dtype=bool)
    for i in range(n):
        for k in range(i + 1, n):
            table[i, k] = table[k, i] = conflict(routes[i], routes[k])
    return table
