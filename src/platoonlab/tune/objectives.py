"""What a trial measures, and the objectives and constraints built from it (docs/tune.md).

For gains x, with the linear form's exact evaluations (exact.py) at the scenario's nominal
delay tau_n (run.nominal_delay, or --tau):

- margin: tau* = the exact delay margin, one constant delay on every link (inf when the
  delay cannot destabilize the cascade: CACC, FLATBED, where only beacons are delayed);
- string_margin: tau_c = the largest delay up to which the platoon is both stable and
  string stable at every constant delay (bisection on [0, min(tau*, cap)]);
- peak: sup_w max_{i >= 2} |G_i(jw)| at tau_n (the string amplification);
- tracking: at tau_n, the followers' largest spacing error [m] along the scenario's leader
  profile, and their largest and smallest commands u [m/s^2] (:class:`LeaderProfile`: the
  linear loop's exact responses, the spacing error as X_{i-1} - X_i, a constant spacing).

Objectives (minimized as a score): delay-margin: -tau_c with the string-stable constraint,
-tau* otherwise (capped at ``cap``); string: peak; tracking: tracking; pareto: (-tau, peak).
Constraints: every trial must be stable at tau_n (tau* > tau_n); string-stable: peak <= 1
at tau_n (the search's estimate; the chosen point is decided exactly by verify.py);
tracking: tracking <= the scenario's gains' (a larger margin bought with sluggish gains
would let the leader's manoeuvres open larger spacing errors); u-max: the commands within
[u_min, u_max] of every follower (linear prediction; the chosen point is then run by the
engine, verify.py, and the next best candidate taken if it saturates there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis.cascade import delay_margin, peak_gain, string_margin
from .families import Family, Parameter

OBJECTIVES = ("delay-margin", "string", "tracking", "pareto")
CONSTRAINTS = ("string-stable", "tracking", "u-max")
PENALTY = 1e3  # added to the score of an infeasible trial, plus its violation


@dataclass
class Problem:
    family: Family
    parameters: list[Parameter]
    objective: str
    constraints: tuple[str, ...]
    tau_nominal: float  # [s]
    profile: LeaderProfile  # the scenario's leader manoeuvre (tracking, commands)
    cap: float = 5.0  # [s] margins are searched up to this
    u_limits: tuple[float, float] = (-math.inf, math.inf)  # [m/s^2] the followers' tightest limits
    tracking_limit: float = math.inf  # [m] the tracking constraint's bound (the scenario's gains')

    def values(self, x) -> dict[str, float]:
        out = self.family.initial()
        out.update({p.key: float(v) for p, v in zip(self.parameters, x)})
        return out

    def measure(self, values: dict[str, float]) -> dict:
        """Every quantity of a trial (module docstring)."""
        form = self.family.form(values)
        tau_star = delay_margin(form)["value"]
        stable_nominal = tau_star > self.tau_nominal
        peak = peak_gain(form, self.tau_nominal) if stable_nominal else math.inf
        tracking, u_hi, u_lo = (tracking_and_commands(self.profile, form, self.tau_nominal)
                                if stable_nominal else (math.inf, math.inf, -math.inf))
        trial = {"values": values, "margin": tau_star, "stable_at_nominal": bool(stable_nominal), "peak": peak,
                 "tracking": tracking, "u_peak": u_hi, "u_trough": u_lo}
        if self.objective in ("delay-margin", "pareto") and "string-stable" in self.constraints:
            top = min(tau_star, self.cap)
            trial["string_margin"] = string_margin(form, high=top * (1 - 1e-6) if math.isfinite(top) else self.cap,
                                                   resolution=1e-3) if stable_nominal else 0.0
        return trial

    def delay_of(self, trial: dict) -> float:
        """The delay the delay-margin objective maximizes."""
        if "string_margin" in trial:
            return trial["string_margin"]
        return min(trial["margin"], self.cap)

    def violation(self, trial: dict) -> float:
        v = 0.0
        if not trial["stable_at_nominal"]:
            v += 1.0 + max(self.tau_nominal - trial["margin"], 0.0)
        else:
            if "string-stable" in self.constraints and trial["peak"] > 1.0 + 1e-9:
                v += trial["peak"] - 1.0
            if "tracking" in self.constraints and trial["tracking"] > self.tracking_limit * (1 + 1e-9):
                v += trial["tracking"] / self.tracking_limit - 1.0
            if "u-max" in self.constraints:
                lo, hi = self.u_limits
                v += max(trial["u_peak"] - hi, 0.0) + max(lo - trial["u_trough"], 0.0)
        return v

    def score(self, trial: dict) -> float:
        """Smaller is better; infeasible trials rank after every feasible one."""
        v = self.violation(trial)
        if self.objective == "delay-margin":
            base = -self.delay_of(trial)
        elif self.objective == "string":
            base = trial["peak"] if math.isfinite(trial["peak"]) else 10.0
        else:  # tracking; pareto scalarizes elsewhere (search.py)
            base = trial["tracking"] if math.isfinite(trial["tracking"]) else 1e3
        return base + (PENALTY + v if v > 0 else 0.0)


class LeaderProfile:
    """The scenario's leader manoeuvre in the frequency domain, for the linear responses along it.

    The leader's command is u_0 = a_ref + k_v (v_ref - v_0) (core/engine.py) through its lag,
    so A_0 = (s + k_v) / (T_0 s^2 + s + k_v) A_ref in deviations from the start. a_ref is
    averaged over bins of ``dt``, each mean held over its bin (A_ref = DFT x (1 - e^{-s dt}) / s:
    a step of the profile at a bin's edge stays there), zero-padded to N = 2^k samples covering the profile and
    ``settle`` seconds after it; a response R(jw) A_0(jw) comes back to time by numpy.fft.irfft
    (the responses must decay within the padding; a slower loop is misjudged)."""

    def __init__(self, model, dt: float = 0.1, settle: float = 300.0):
        grid_dt = model.grid.dt
        per = max(1, int(round(dt / grid_dt)))
        a = np.asarray(model.leader_accel, dtype=float)
        a = a[: a.size // per * per].reshape(-1, per).mean(axis=1)  # the bins' means ...
        n = 1 << int(math.ceil(math.log2(a.size + settle / dt)))
        self.dt, self.n, self.duration = per * grid_dt, n, a.size * per * grid_dt
        omega = 2.0 * np.pi * np.fft.rfftfreq(n, self.dt)
        # near w = 0, not at it: E / A_0 has a finite limit there, computed from an O(w^2) numerator
        omega[0] = 1e-3 * omega[1]
        self.s = 1j * omega
        k, T0 = float(model.leader_gain), float(model.vehicles.lag[0])
        a_ref = np.fft.rfft(a, n) * (1.0 - np.exp(-self.s * self.dt)) / self.s  # ... held over each bin
        self.A0 = a_ref * (self.s + k) / (T0 * self.s ** 2 + self.s + k)
        self.lag = np.asarray(model.vehicles.lag, dtype=float)

    def signals(self, form, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(spacing errors X_{i-1} - X_i - h_i s X_i, commands s^2 (T_i s + 1) X_i) of followers 1.. over
        time, (N-1, n) each; h_i the form's headway (the desired gap's speed coefficient, 0 without)."""
        x = form.responses(self.s, tau) * self.A0 / (self.s * self.s)  # positions in deviation
        gap = x[:-1] - x[1:]
        if form.headway is not None:
            gap = gap - np.asarray(form.headway, dtype=float)[1:, None] * self.s * x[1:]
        e = np.fft.irfft(gap, self.n, axis=1) / self.dt
        u = np.fft.irfft(x[1:] * self.s ** 2 * (self.lag[1:, None] * self.s + 1.0), self.n, axis=1) / self.dt
        return e, u


def tracking_and_commands(profile: LeaderProfile, form, tau: float) -> tuple[float, float, float]:
    """(max_i max_t |e_i|, max command, min command) along the leader's profile, linear, delay tau."""
    e, u = profile.signals(form, tau)
    return float(np.max(np.abs(e))), float(np.max(u)), float(np.min(u))
