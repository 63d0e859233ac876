"""The Intelligent Driver Model as a platoonlab controller component, in one module.

Treiber, Hennecke & Helbing, "Congested traffic states in empirical observations and
microscopic simulations", Phys. Rev. E 62, 1805 (2000), eqs. (1)-(2): follower i with speed
v, bumper gap s to its predecessor and approach rate dv = v - v_pred accelerates at

    u = a [1 - (v / v0)^delta - (s*(v, dv) / s)^2],   s*(v, dv) = s0 + max(0, v T + v dv / (2 sqrt(a b)))

with the paper's highway parameters v0 = 120 km/h, T = 1.6 s, s0 = 2 m, a = 0.73 m/s^2,
b = 1.67 m/s^2, delta = 4 (Table 1). The gap s is the radar's; the predecessor's speed
comes from its latest beacon (``approach = "beacon"``, delayed by the network: the
cooperative reading) or from the radar (``"radar"``: the original, sensor-only model).
At equilibrium (dv = 0, u = 0) the gap is s_e(v) = (s0 + v T) / sqrt(1 - (v / v0)^delta),
the law's own spacing policy (``desired_gap``).

One module and one registration (this package's pyproject.toml, entry point group
``platoonlab.controllers``) make it a controller any scenario can name:
``controller = { type = "idm", params = { time_headway = 1.2 } }``.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from platoonlab.components import SPEED, KernelController


class IdmParams(BaseModel):
    model_config = ConfigDict(extra="forbid")

    desired_speed: float = Field(120 / 3.6, gt=0, description="v0 [m/s]")
    time_headway: float = Field(1.6, gt=0, description="T [s]")
    standstill: float = Field(2.0, ge=0, description="s0 [m]")
    max_acceleration: float = Field(0.73, gt=0, description="a [m/s^2]")
    comfortable_deceleration: float = Field(1.67, gt=0, description="b [m/s^2]")
    exponent: float = Field(4.0, gt=0, description="delta [-]")
    approach: Literal["beacon", "radar"] = Field("beacon", description="the predecessor's speed from its beacon "
                                                                       "(delayed) or from the radar (now)")


# The namedtuples the compiled code refers to, at the module's top level under their own names.
# Reciprocals (1 / v0, 1 / (2 sqrt(a b))) turn two of the law's three divisions into products.
IdmConstants = namedtuple("IdmConstants", "inv_v0 T s0 a delta inv_2sqrt_ab from_beacon")
IdmState = namedtuple("IdmState", "")


class Idm(KernelController):
    name = "idm"
    summary = "Intelligent Driver Model (Treiber et al. 2000), predecessor's speed from its beacon"
    Params = IdmParams
    Constants = IdmConstants
    State = IdmState
    uses_spacing = False  # s*(v, dv) is the law's own
    needs_radar = True
    link_reads = frozenset({"sender_state"})  # the predecessor's speed from its beacon; no ages

    def __init__(self, params, context):
        super().__init__(params, context)
        if params.approach == "beacon":
            missing = [i for i in range(1, self.links.n) if not np.any((self.links.receiver == i)
                                                                      & (self.links.sender == i - 1))]
            if missing:
                raise ValueError(f"approach = \"beacon\" needs the predecessor link i <- i-1 for vehicle(s) "
                                 f"{', '.join(map(str, missing))}; the topology lacks it")

    def constants(self):
        p = self.params
        return IdmConstants(1.0 / p.desired_speed, p.time_headway, p.standstill, p.max_acceleration, p.exponent,
                            1.0 / (2.0 * math.sqrt(p.max_acceleration * p.comfortable_deceleration)),
                            p.approach == "beacon")

    def linear_form(self, speed):
        """The law linearized at the equilibrium speed v (dv = 0, gap s_e(v), u = 0), for
        ``platoonlab tune`` (platoonlab.tune.linear_form, eq. (1)): with s* = s0 + v T,
        u_s = 2 a s*^2 / s_e^3, u_v = -a delta v^(delta-1) / v0^delta - 2 a T s* / s_e^2,
        u_dv = -a s* v / (s_e^2 sqrt(a b)) (the partial derivatives of eq. (1) of the paper;
        max(0, .) is smooth there, its argument v T > 0), the deviation of u is
        u_s (dx_{i-1} - dx_i) + u_v dv_i + u_dv (dv_i - dv_{i-1}), dv_{i-1} from the beacon (delayed)
        or the radar (now)."""
        from platoonlab.tune.linear_form import LinearForm

        p, ctx = self.params, self.context
        if speed <= 0 or speed >= p.desired_speed:
            return None  # no equilibrium with a gap (s_e infinite at v0), or standstill
        s_star = p.standstill + speed * p.time_headway
        s_e = float(self.desired_gap(np.array([speed]))[0])
        a = p.max_acceleration
        u_s = 2.0 * a * s_star ** 2 / s_e ** 3
        u_v = -a * p.exponent * speed ** (p.exponent - 1.0) / p.desired_speed ** p.exponent \
            - 2.0 * a * p.time_headway * s_star / s_e ** 2
        u_dv = -a * s_star * speed / (s_e ** 2 * math.sqrt(a * p.comfortable_deceleration))
        form = LinearForm.zeros(ctx.vehicles.lag)
        form.own_now[1:] = [-u_s, u_v + u_dv, 0.0]
        form.front_now[1:, 0] = u_s
        if p.approach == "beacon":
            form.front_delayed[1:, 1] = -u_dv
        else:
            form.front_now[1:, 1] = -u_dv
        return form

    def desired_gap(self, speed):
        p = self.params
        ratio = np.minimum(np.asarray(speed) / p.desired_speed, 1.0 - 1e-12)
        return (p.standstill + p.time_headway * np.asarray(speed)) / np.sqrt(1.0 - ratio ** p.exponent)

    @staticmethod
    def command(c, s, io, u):
        for i in range(1, io.state.shape[0]):
            v = io.state[i, SPEED]
            if c.from_beacon:
                dv = v - io.sender_state[io.front_link[i], SPEED]
            else:
                dv = -io.rel_speed[i]
            wanted = c.s0 + max(0.0, v * c.T + v * dv * c.inv_2sqrt_ab)
            gap = max(io.gap[i], 1e-3)  # a collision leaves no gap: brake as hard as the law says
            ratio = v * c.inv_v0
            if c.delta == 4.0:  # the paper's exponent: two products instead of a call to pow
                ratio = ratio * ratio
                free_road = ratio * ratio
            else:
                free_road = ratio ** c.delta
            interaction = wanted / gap
            u[i] = c.a * (1.0 - free_road - interaction * interaction)
