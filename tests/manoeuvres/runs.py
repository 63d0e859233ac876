"""What the manoeuvre tests do to a built-in's set-up and read from its result."""

import dataclasses

import numpy as np

from platoonlab.manoeuvres.protocol import PHASES


def shortened(setup, duration):
    """``setup`` run for ``duration`` [s] only (its leader profile cut to match)."""
    steps = int(round(duration / setup.dt))
    return dataclasses.replace(setup, duration=duration, leader_speed=setup.leader_speed[:steps + 1],
                               leader_accel=setup.leader_accel[:steps + 1])


def phases(result, b, i):
    """The phases vehicle i went through in run b, in order, without repeats."""
    seq = result.phase[:, b, i]
    keep = np.concatenate([[True], np.diff(seq) != 0])
    return [PHASES[p] for p in seq[keep]]
