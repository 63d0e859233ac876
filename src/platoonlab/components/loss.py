"""The loss-model contract: which beacons a channel loses, written once in numpy.

A loss component is a subclass of :class:`LossModel`. It declares

- ``name`` (the scenario's ``network.loss.type``; ``type = "python"`` with ``entry =
  "module:Class"`` names it directly) and ``summary`` (one line for ``platoonlab list``);
- ``Params``: a pydantic model of its parameters (``network.loss.params``; a bad value exits
  2 naming ``network.loss.params.<field>``);
- ``initial_state(n_runs, edges)``: what it keeps from one beacon to the next for a group of
  links (``edges``, the links whose senders beacon together), every array with the run axis
  first, (B, ...); None if nothing;
- ``delivered(state, uniforms, t_gen, edges)``: for the beacons the group carries at the
  generation instants ``t_gen`` (n,) [s], in order, whether each arrives: a bool array
  (n, B, W) from ``uniforms`` (n, B, W), its own uniform draws on [0, 1), one per beacon,
  link and run (W = len(edges)). It may update ``state`` in place.

The draws come from the engine's per-run streams, keyed on the run and the group, so a run's
beacons are the same whatever the batch, the chunking and the engine: both engines call the
same model (network/channel.py, LinkChannel), vectorized over runs and links. Latency stays
the scenario's ``network.latency``. Per-link overrides (``network.links``) keep the built-in
loss types.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel


@dataclass(frozen=True)
class LossContext:
    """What a loss model is built from besides its parameters."""

    links: Any  # platoonlab.network.topology.Links
    dt: float  # simulation step [s]
    beacon_period: float  # [s]


class LossModel:
    """Base of every loss component (module docstring)."""

    name: ClassVar[str]
    summary: ClassVar[str] = ""
    Params: ClassVar[type[BaseModel]]

    def __init__(self, params: BaseModel, context: LossContext):
        self.params = params
        self.context = context

    def initial_state(self, n_runs: int, edges: np.ndarray):
        return None

    def delivered(self, state, uniforms: np.ndarray, t_gen: np.ndarray, edges: np.ndarray) -> np.ndarray:
        raise NotImplementedError
