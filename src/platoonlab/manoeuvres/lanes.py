"""A road with lanes: the lane change's lateral trajectory and the target lane's safety check.

Lane k is centred at y = k W. A lane change is the minimum-jerk quintic of
docs/manoeuvres.md eq. (1); its peak lateral speed and acceleration are eqs. (2)-(3).
Each formula is written once, as a scalar part the compiled manoeuvre tick inlines
(manoeuvres/tick.py); the array functions below run the same parts over arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.kernels import kernel, maximum, minimum, part

NO_CHANGE, WAITING, MOVING, FINISHED = range(4)  # a vehicle's lane change
PEAK_SPEED = 15.0 / 8.0  # max |y'| T / |y1 - y0|, eq. (2)
PEAK_ACCEL = 10.0 / np.sqrt(3.0)  # max |y''| T^2 / |y1 - y0|, eq. (3)


@dataclass(frozen=True)
class Road:
    """lane_width W [m]; vehicle_width [m] (lateral overlap = possible contact);
    change_duration T [s]; safety: standstill s0 [m] and time gap h_lc [s] of eq. (4)."""

    lanes: int = 2
    lane_width: float = 3.5
    vehicle_width: float = 1.8
    change_duration: float = 4.0
    safe_standstill: float = 2.0
    safe_time_gap: float = 1.0


@part
def quintic_at(s):
    """The normalized profile 10 s^3 - 15 s^4 + 6 s^5 of eq. (1), s clipped to [0, 1]."""
    s = minimum(maximum(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@part
def lateral_at(y0, y1, t0, duration, t):
    """y(t) of eq. (1): y0 before t0, y1 after t0 + duration [m]."""
    return y0 + (y1 - y0) * quintic_at((t - t0) / duration)


@kernel
def _lateral_each(y0, y1, t0, duration, t, out):
    for q in range(out.size):
        out[q] = lateral_at(y0[q], y1[q], t0[q], duration, t[q])


def _flat(*arrays) -> list[np.ndarray]:
    return [np.ascontiguousarray(a, dtype=float).ravel() for a in np.broadcast_arrays(*arrays)]


def quintic(s: np.ndarray) -> np.ndarray:
    """:func:`quintic_at` over an array: y(s) of a move from 0 to 1 over [0, 1]."""
    return lateral_position(0.0, 1.0, 0.0, 1.0, s)


def lateral_position(y0, y1, t0, duration: float, t) -> np.ndarray:
    """:func:`lateral_at` over arrays (broadcast) [m]."""
    shape = np.broadcast_shapes(np.shape(y0), np.shape(y1), np.shape(t0), np.shape(t))
    y0, y1, t0, t = _flat(y0, y1, t0, t)
    out = np.empty(y0.size)
    _lateral_each(y0, y1, t0, float(duration), t, out)
    return out.reshape(shape)


def shortest_duration(distance: float, max_lateral_accel: float) -> float:
    """T_min = sqrt(10 |dy| / (sqrt(3) a_lat)) [s]: the quickest change within a_lat."""
    return float(np.sqrt(PEAK_ACCEL * abs(distance) / max_lateral_accel))


def lane_of(y: np.ndarray, road: Road) -> np.ndarray:
    """Lane index of lateral positions: the lane the vehicle's centre is in."""
    return np.rint(np.asarray(y) / road.lane_width).astype(np.int64)


@part
def overlap(y, i, j, width):
    """The lateral extents of vehicles i and j (i != j) overlap: |y_i - y_j| < vehicle width."""
    return abs(y[i] - y[j]) < width


@part
def sense(position, speed, y, length, width, gap, v_ahead, seen, contact):
    """One pass over the pairs of vehicles whose lateral extents overlap: each vehicle's
    radar, the nearest vehicle ahead (gap [m], its speed [m/s], its index, or (inf, v_i,
    -1) where there is none: gap, v_ahead, seen (N,)), and their contacts. ``contact``
    (N, N), upper triangle: the pairs in contact at the previous call, updated. Returns
    (the smallest bumper gap of an overlapping pair or inf, the contacts that began).

    For each vehicle i the pairs reach its candidates ahead in increasing index j, as a
    loop over j would, so a tie keeps the lowest j."""
    n = position.size
    for i in range(n):
        gap[i] = np.inf
        seen[i] = -1
    smallest, onsets = np.inf, 0
    for i in range(n):
        for j in range(i + 1, n):
            touching = False
            if overlap(y, i, j, width):
                ahead_of_i = position[j] - length[j] - position[i]
                ahead_of_j = position[i] - length[i] - position[j]
                if position[j] > position[i]:
                    if ahead_of_i < gap[i]:
                        gap[i], seen[i] = ahead_of_i, j
                elif position[i] > position[j]:
                    if ahead_of_j < gap[j]:
                        gap[j], seen[j] = ahead_of_j, i
                # The longitudinal clearance (<= 0: their longitudinal extents overlap).
                g = maximum(ahead_of_i, ahead_of_j)
                if g < smallest:
                    smallest = g
                touching = g <= 0.0
            if touching and not contact[i, j]:
                onsets += 1
            contact[i, j] = touching
    for i in range(n):
        if np.isfinite(gap[i]):
            v_ahead[i] = speed[seen[i]]
        else:
            v_ahead[i], seen[i] = speed[i], -1
    return smallest, onsets


@kernel
def _radar_each(position, speed, y, length, width, gap, v_ahead, seen, contact):
    for b in range(gap.shape[0]):
        sense(position[b], speed[b], y[b], length, width, gap[b], v_ahead[b], seen[b], contact)


def radar(position: np.ndarray, speed: np.ndarray, y: np.ndarray, length: np.ndarray,
          road: Road) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`sense`'s radar for every (run, vehicle) of (B, N) arrays: gap, speed ahead, index."""
    shape = np.shape(position)
    gap, v_ahead, seen = np.empty(shape), np.empty(shape), np.empty(shape, np.int64)
    _radar_each(*(np.ascontiguousarray(a, dtype=float) for a in (position, speed, y, length)),
                float(road.vehicle_width), gap, v_ahead, seen, np.zeros((shape[-1], shape[-1]), np.bool_))
    return gap, v_ahead, seen


@part
def lane_safe(ego, target, position, speed, y, length, lane_width, width, s0, h, duration, coop):
    """Eq. (4) of docs/manoeuvres.md for vehicle ``ego`` moving into lane ``target``.

    Every vehicle j != ego whose lateral extent overlaps the target lane's centre band is
    checked: ahead, gap >= s0 + h v_ego and no closing below s0 within T at constant
    speeds; behind, gap >= s0 + h v_j and the same; h = 0 for the j with coop[j] (the
    ego's own platoon, whose CACC keeps the gap)."""
    r_i, v_i = position[ego], speed[ego]
    centre = target * lane_width
    for j in range(position.size):
        if j == ego or not abs(y[j] - centre) < width:
            continue
        h_j = 0.0 if coop[j] else h
        if position[j] > r_i:
            gap = position[j] - length[j] - r_i
            ok = gap >= s0 + h_j * v_i and gap + (speed[j] - v_i) * duration >= s0
        else:
            gap = r_i - length[ego] - position[j]
            ok = gap >= s0 + h_j * speed[j] and gap + (v_i - speed[j]) * duration >= s0
        if not ok:
            return False
    return True


@kernel
def _safe_each(ego, target, position, speed, y, length, lane_width, width, s0, h, duration, coop, out):
    for b in range(ego.size):
        out[b] = lane_safe(ego[b], target[b], position[b], speed[b], y[b], length, lane_width, width, s0, h, duration,
                           coop[b])


def target_lane_safe(ego: np.ndarray, target: np.ndarray, position: np.ndarray, speed: np.ndarray,
                     y: np.ndarray, length: np.ndarray, road: Road, coop_with: np.ndarray | None = None) -> np.ndarray:
    """:func:`lane_safe` for the (B,) ego vehicles moving into the (B,) target lanes, runs
    first; ``coop_with`` (B, N) bool: the vehicles checked with h_lc = 0. Returns (B,) bool."""
    coop = np.zeros(np.shape(position), bool) if coop_with is None else np.ascontiguousarray(coop_with, bool)
    out = np.empty(np.size(ego), bool)
    _safe_each(np.asarray(ego, np.int64), np.asarray(target, np.int64),
               *(np.ascontiguousarray(a, dtype=float) for a in (position, speed, y, length)), float(road.lane_width),
               float(road.vehicle_width), float(road.safe_standstill), float(road.safe_time_gap),
               float(road.change_duration), coop, out)
    return out
