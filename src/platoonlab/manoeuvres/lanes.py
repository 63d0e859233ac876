"""A road with lanes: the lane change's lateral trajectory and the target lane's safety check.

Lane k is centred at y = k W. A lane change is the minimum-jerk quintic of
docs/manoeuvres.md eq. (1); its peak lateral speed and acceleration are eqs. (2)-(3).
Everything is vectorized over any leading shape (runs, vehicles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


def quintic(s: np.ndarray) -> np.ndarray:
    """The normalized profile 10 s^3 - 15 s^4 + 6 s^5 of eq. (1), s clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def lateral_position(y0, y1, t0, duration: float, t) -> np.ndarray:
    """y(t) of eq. (1): y0 before t0, y1 after t0 + duration [m]."""
    return y0 + (y1 - y0) * quintic((np.asarray(t) - t0) / duration)


def shortest_duration(distance: float, max_lateral_accel: float) -> float:
    """T_min = sqrt(10 |dy| / (sqrt(3) a_lat)) [s]: the quickest change within a_lat."""
    return float(np.sqrt(PEAK_ACCEL * abs(distance) / max_lateral_accel))


def lane_of(y: np.ndarray, road: Road) -> np.ndarray:
    """Lane index of lateral positions: the lane the vehicle's centre is in."""
    return np.rint(np.asarray(y) / road.lane_width).astype(np.int64)


def bumper_gaps(position: np.ndarray, length: np.ndarray) -> np.ndarray:
    """(..., N, N) longitudinal clearance between i and j: max(r_j - L_j - r_i, r_i - L_i - r_j) [m]
    (<= 0: their longitudinal extents overlap); the diagonal is +inf."""
    r = position[..., :, None]
    rj = position[..., None, :]
    gap = np.maximum(rj - length[None, :] - r, r - length[:, None] - rj)
    n = position.shape[-1]
    gap[..., np.arange(n), np.arange(n)] = np.inf
    return gap


def overlapping(y: np.ndarray, road: Road) -> np.ndarray:
    """(..., N, N) bool: lateral extents of i and j overlap (the diagonal is False)."""
    over = np.abs(y[..., :, None] - y[..., None, :]) < road.vehicle_width
    n = y.shape[-1]
    over[..., np.arange(n), np.arange(n)] = False
    return over


def radar(position: np.ndarray, speed: np.ndarray, y: np.ndarray, length: np.ndarray,
          road: Road, over: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per vehicle, the nearest vehicle ahead whose lateral extent overlaps its own:
    (gap [m], its speed [m/s], its index); gap = inf and index -1 where there is none.
    ``over``: :func:`overlapping` of ``y``, when the caller has it."""
    over = overlapping(y, road) if over is None else over
    ahead = over & (position[..., None, :] > position[..., :, None])
    gap = np.where(ahead, position[..., None, :] - length[None, :] - position[..., :, None], np.inf)
    nearest = np.argmin(gap, axis=-1)
    best = np.take_along_axis(gap, nearest[..., None], axis=-1)[..., 0]
    found = np.isfinite(best)
    v_ahead = np.where(found, np.take_along_axis(speed, nearest, axis=-1), speed)
    return best, v_ahead, np.where(found, nearest, -1)


def target_lane_safe(ego: np.ndarray, target: np.ndarray, position: np.ndarray, speed: np.ndarray,
                     y: np.ndarray, length: np.ndarray, road: Road, coop_with: np.ndarray | None = None) -> np.ndarray:
    """Eq. (4) of docs/manoeuvres.md, for the (B,) ego vehicles moving into the (B,) target lanes.

    Every vehicle j != ego whose lateral extent overlaps the target lane's centre band is
    checked: ahead, gap >= s0 + h_lc v_ego and no closing below s0 within T at constant
    speeds; behind, gap >= s0 + h_lc v_j and the same. ``coop_with`` (B, N) bool: the
    vehicles j checked with h_lc = 0 (the ego's own platoon, whose CACC keeps the gap).
    Returns (B,) bool.
    """
    runs = np.arange(position.shape[0])
    r_i, v_i = position[runs, ego], speed[runs, ego]
    in_target = np.abs(y - (target * road.lane_width)[:, None]) < road.vehicle_width
    in_target[runs, ego] = False
    ahead = position > r_i[:, None]
    gap_ahead = position - length[None, :] - r_i[:, None]
    gap_behind = r_i[:, None] - length[ego][:, None] - position
    s0, h, T = road.safe_standstill, road.safe_time_gap, road.change_duration
    if coop_with is not None:
        h = np.where(coop_with, 0.0, h)
    ok_ahead = (gap_ahead >= s0 + h * v_i[:, None]) & (gap_ahead + (speed - v_i[:, None]) * T >= s0)
    ok_behind = (gap_behind >= s0 + h * speed) & (gap_behind + (v_i[:, None] - speed) * T >= s0)
    ok = np.where(ahead, ok_ahead, ok_behind)
    return np.all(ok | ~in_target, axis=1)
