"""Values a scenario may well type but no vehicle can mean, refused with the reason (issue 27:
each ran to exit 0 with a meaningless result): a vehicle that cannot accelerate or brake,
a leader asked for more than its actuator gives (its profile unreachable), speeds and
offsets beyond any road vehicle (1e300 m/s ran into float cancellation: "collisions").

The bounds are generous on purpose: they catch typos and overflow, not daring scenarios.
"""

from __future__ import annotations

import math

#: [m/s] above any road vehicle's speed (540 km/h).
MAX_SPEED = 150.0
#: [m] farther from its place in the formation than any platoon manoeuvre starts.
MAX_OFFSET = 1e4
#: [m/s^2] about 5 g: beyond any tyre's grip.
MAX_ACCEL = 50.0
#: [s] an engine lag T_i beyond any drive train (PLEXE's 0.5 s, a loaded truck's ~1 s): 1.8e308
#: overflowed the lag model's transition matrix into NaN states, and a run with no metric.
MAX_LAG = 60.0


def _values(value) -> list[float]:
    """The finite numbers of a value or list (inf and nan are refused elsewhere, as not finite)."""
    values = list(value) if isinstance(value, (list, tuple)) else [value]
    return [x for x in values if isinstance(x, (int, float)) and math.isfinite(x)]


def platoon_problems(sc) -> str | None:
    """The first physically meaningless value of a platoon scenario, as "field: reason"."""
    p = sc.platoon
    u_min, u_max = _values(p.u_min), _values(p.u_max)
    for name, values, ok, what in (("u_max", u_max, lambda x: x > 0, "> 0: a vehicle that cannot accelerate "
                                                                      "cannot follow its leader"),
                                   ("u_min", u_min, lambda x: x < 0, "< 0: a vehicle that cannot brake cannot "
                                                                     "keep its gap")):
        bad = next((x for x in values if not ok(x)), None)
        if bad is not None:
            return f"platoon.{name}: must be {what} (got {bad:g} m/s^2)"
    bad = next((x for x in _values(p.lag) if x > MAX_LAG), None)
    if bad is not None:
        return f"platoon.lag: {bad:g} s is no engine lag (<= {MAX_LAG:g} s)"
    for name, values, bound, unit in (("position_error", p.initial.position_error, MAX_OFFSET, "m"),
                                      ("speed_error", p.initial.speed_error, MAX_SPEED, "m/s"),
                                      ("acceleration", p.initial.acceleration, MAX_ACCEL, "m/s^2")):
        bad = next((x for x in _values(values or []) if abs(x) > bound), None)
        if bad is not None:
            return f"platoon.initial.{name}: {bad:g} {unit} is not a platoon's start (|x| <= {bound:g} {unit})"
    if _values(p.initial.speed) and p.initial.speed > MAX_SPEED:
        return f"platoon.initial.speed: {p.initial.speed:g} m/s is beyond any road vehicle (<= {MAX_SPEED:g} m/s)"
    if not (u_min and u_max):
        return None
    return _leader_problem(sc.leader, u_min[0], u_max[0])


def _leader_problem(leader, u_min: float, u_max: float) -> str | None:
    speeds = {name: getattr(leader, name) for name in ("v_initial", "v_cruise", "v_final", "speed", "mean")
              if _values(getattr(leader, name, None))}
    for name, v in speeds.items():
        if v > MAX_SPEED:
            return f"leader.{name}: {v:g} m/s is beyond any road vehicle (<= {MAX_SPEED:g} m/s)"
    # A constant-rate manoeuvre against the leader's actuator (vehicle 0's u_min, u_max): beyond
    # it, the whole manoeuvre is out of reach. (Not a sinusoid's peak: PLEXE's own sinusoid,
    # 3.5 m/s^2 at its peaks with a 2.5 m/s^2 actuator, saturates there by design.)
    needs = []
    if leader.type == "trapezoid":
        needs = [("accel", leader.accel), ("decel", -leader.decel)]
    elif leader.type == "emergency-braking":
        needs = [("decel", -leader.decel)]
    for name, a in needs:
        if _values(a) and (a > u_max or a < u_min):
            limit = f"u_max {u_max:g}" if a > u_max else f"u_min {u_min:g}"
            return (f"leader.{name}: the profile needs {a:g} m/s^2, beyond the leader's {limit} m/s^2 "
                    "(platoon.u_min/u_max of vehicle 0): it cannot follow its profile")
    return None


def junction_problems(sc, models: dict) -> str | None:
    """Two vehicles of a junction's list on one arm overlapping (the one behind closer than
    the length of the one ahead), or a speed beyond any road vehicle."""
    for i, v in enumerate(sc.vehicles):
        for name in ("v_des", "v_max"):
            speed = getattr(v, name)
            if _values(speed) and speed > MAX_SPEED:
                return f"vehicles[{i}].{name}: {speed:g} m/s is beyond any road vehicle (<= {MAX_SPEED:g} m/s)"
    by_arm: dict[str, list[int]] = {}
    for i, v in enumerate(sc.vehicles):
        by_arm.setdefault(v.arm, []).append(i)
    for arm, members in by_arm.items():
        members.sort(key=lambda i: sc.vehicles[i].distance)
        for ahead, behind in zip(members, members[1:]):
            a, b = sc.vehicles[ahead], sc.vehicles[behind]
            length = a.length if a.length is not None else models.get(a.model, {}).get("length", 0.0)
            if len(_values([a.distance, b.distance, length])) == 3 and b.distance - a.distance < length:
                return (f"vehicles[{behind}].distance: {b.distance:g} m puts it inside vehicles[{ahead}] "
                        f"({a.distance:g} m, {length:g} m long) on arm {arm}")
    return None
