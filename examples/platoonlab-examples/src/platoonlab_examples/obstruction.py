"""Vehicles as obstacles: a loss model where every vehicle between sender and receiver may
block the beacon, a component that lives outside platoonlab (docs/extending.md).

Boban et al., "Impact of Vehicles as Obstacles in Vehicular Ad Hoc Networks", IEEE JSAC 29(1),
2011, measure that vehicles on the line of sight add attenuation, one obstacle at a time. In
a platoon on a straight lane the line of sight of link i <- j crosses the m_ij = |i - j| - 1
vehicles between them. Here each of them blocks the beacon independently with probability
q, on top of a base loss p0 of every beacon:

    P(delivered) = (1 - p0) (1 - q)^m_ij

(a loss model in the spirit of that paper, not its attenuation model: no path loss, no
receiver sensitivity). Memoryless: one uniform draw per beacon, delivered where u < P.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from platoonlab.components import LossModel


class ObstructionParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    p0: float = Field(0.0, ge=0.0, le=1.0, description="base loss of every beacon [-]")
    q: float = Field(0.1, ge=0.0, le=1.0, description="probability that one vehicle in between blocks it [-]")


class Obstruction(LossModel):
    name = "obstruction"
    summary = "each vehicle between sender and receiver blocks a beacon with probability q (after Boban 2011)"
    Params = ObstructionParams

    def __init__(self, params, context):
        super().__init__(params, context)
        links = context.links
        between = np.abs(links.receiver.astype(int) - links.sender.astype(int)) - 1  # m_ij per link
        self.delivery = (1.0 - params.p0) * (1.0 - params.q) ** between  # (E,)

    def delivered(self, state, uniforms, t_gen, edges):
        return uniforms < self.delivery[edges]
