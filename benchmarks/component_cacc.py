"""The PATH CACC of SUMO's CC model (Rajamani eq. 7.39, platoonlab.control.plexe) written as a
controller component: the same law as the built-in kernel, through the components' slot,
so that benchmarks/components.py can tell the slot's cost from a law's own.

    u = alpha1 a_p + alpha2 a_l + alpha3 (v - v_p) + alpha4 (v - v_l) + alpha5 (s - gap)

with SUMO's defaults C1 = 0.5, xi = 1, omega_n = 0.2 rad/s and the gains as
platoonlab.control.plexe.Cacc forms them, the radar's gap, the neighbours' commanded
accelerations (SUMO's use_controller_acceleration).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from pydantic import BaseModel, ConfigDict

from platoonlab.components import CONTROL, SPEED, KernelController


class CaccParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    spacing: float = 5.0  # s [m]
    c1: float = 0.5
    xi: float = 1.0
    omega_n: float = 0.2  # [rad/s]


CaccConstants = namedtuple("CaccConstants", "alpha spacing")
CaccState = namedtuple("CaccState", "")


class ComponentCacc(KernelController):
    name = "component-cacc"
    summary = "CACC (Rajamani eq. 7.39) as a component: benchmarks only"
    Params = CaccParams
    Constants = CaccConstants
    State = CaccState
    uses_spacing = False
    needs_radar = True
    link_reads = frozenset({"sender_state"})  # as the built-in kernel: no own copies, no ages

    def constants(self):
        p = self.params
        root = np.sqrt(p.xi * p.xi - 1.0)  # the gains as platoonlab.control.plexe.Cacc forms them
        alpha = (1.0 - p.c1, p.c1, -(2.0 * p.xi - p.c1 * (p.xi + root)) * p.omega_n, -(p.xi + root) * p.omega_n * p.c1,
                 -p.omega_n * p.omega_n)
        return CaccConstants(np.asarray(alpha, float), p.spacing)

    def desired_gap(self, speed):
        return np.full_like(np.asarray(speed, float), self.params.spacing)

    @staticmethod
    def command(c, s, io, u):
        al = c.alpha
        for i in range(1, io.state.shape[0]):
            v = io.state[i, SPEED]
            front, leader = io.front_link[i], io.leader_link[i]
            eps = c.spacing - io.gap[i]
            u[i] = (al[0] * io.sender_state[front, CONTROL] + al[1] * io.sender_state[leader, CONTROL]
                    + al[2] * (v - io.sender_state[front, SPEED]) + al[3] * (v - io.sender_state[leader, SPEED])
                    + al[4] * eps)
