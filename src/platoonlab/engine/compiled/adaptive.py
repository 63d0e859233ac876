"""The adaptive law's commands on the compiled tick: the law's terms
(control/adaptive_kernels.py, written once) summed into each receiver's command, with
the ZOH plant's saturation folded into the sum."""

from __future__ import annotations

from ...control.adaptive_kernels import link_terms
from ...core.jit import part
from ...vehicles import plant_kernels


@part
def command(ctrl, view, u, plant, saturate):
    """u of every vehicle, then the gains' Euler step; one run. Each receiver's sum runs
    over its links in link order from 0.0, as Links.receiver_sum does (the leader, with
    no links, gets 0), in one pass over the links (a loop per receiver had exits that the
    branch predictor missed: 15 % of the tick).

    ``saturate`` (the ZOH plant, whose command is a plain clip): the followers' sums leave
    clipped to [u_min, u_max], and the loop clips only the leader's command. plant.clip's
    vector load of u, just after the scalar stores of the sums, waited for them to reach
    the cache: 4 % of the tick's samples, 2-7 % of a batch's time with it gone. (Not under
    the lag integrators: PLEXE's speed plan takes the unclipped command.)"""
    link_terms(ctrl, view)
    terms, receiver, same = ctrl.terms, ctrl.receiver, ctrl.same
    if saturate and same.size > 0:
        # Each receiver's running sum in a register, stored clipped after each of its links
        # (the last store is the clipped sum): no reload of u, no vector load of it after.
        total = 0.0
        for e in range(terms.size):
            total = (total if same[e] else 0.0) + terms[e]
            r = receiver[e]
            u[r] = plant_kernels.clipped(plant, total, r)
        return
    for i in range(u.size):
        u[i] = 0.0
    for e in range(terms.size):
        u[receiver[e]] += terms[e]
    if saturate:
        plant_kernels.clip(plant, u)
