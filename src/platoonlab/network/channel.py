"""Per-link latency and loss models, vectorized over (runs, links).

Every link e (receiver <- sender) has its own parameters, held in arrays of shape (E,):

Loss: a two-state Gilbert-Elliott chain per link, advanced once per transmitted
beacon. From Good the chain moves to Bad with probability ``p``, from Bad back to Good
with probability ``r``; a beacon is lost with probability ``loss_good`` or ``loss_bad``
in the state reached. A Bernoulli channel with loss probability q is the same chain
with loss_good = loss_bad = q (the state then does not matter). With p + r = 1 the
next state no longer depends on the current one, so losses are i.i.d. with rate
p loss_bad + r loss_good (property-tested).

Latency [s]: constant, uniform in [low, high] drawn per beacon (bounded time-varying),
or a trace L(t_gen) interpolated from samples. A beacon is usable from the first step
at or after its arrival: its delay in steps is ceil(L / dt).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.rng import RunKey, RandomStream


@dataclass(frozen=True)
class LatencyTrace:
    time: np.ndarray  # [s]
    latency: np.ndarray  # [s]

    def at(self, t: float) -> float:
        return float(np.interp(t, self.time, self.latency))


@dataclass(frozen=True)
class LinkChannelParams:
    """Channel parameters per link, shape (E,) each."""

    p: np.ndarray
    r: np.ndarray
    loss_good: np.ndarray
    loss_bad: np.ndarray
    latency_low: np.ndarray  # [s]
    latency_high: np.ndarray  # [s]
    # Links whose latency follows a trace: link index -> trace.
    traces: dict[int, LatencyTrace] = field(default_factory=dict)
    # A loss component (components/loss.py) deciding every link's losses, in place of p, r,
    # loss_good and loss_bad; None: those.
    loss_model: object = None

    # What a group of links (``edges``) draws: shared by LinkChannel and the compiled
    # tick's direct draws (engine/compiled/draws.py).
    def lossy_links(self) -> np.ndarray:
        """(E,) bool: the links that can lose a beacon."""
        if self.loss_model is not None:
            return np.ones(self.loss_good.shape, dtype=bool)
        return (self.loss_good > 0) | (self.loss_bad > 0)

    def random_latency_links(self) -> np.ndarray:
        """(E,) bool: the links whose latency is drawn per beacon."""
        return self.latency_high > self.latency_low

    def has_losses(self, edges) -> bool:
        return bool(self.lossy_links()[edges].any())

    def markov(self, edges) -> bool:
        """A Gilbert-Elliott chain to follow: its two states lose differently."""
        return (self.loss_model is None and self.has_losses(edges)
                and bool((self.loss_good[edges] != self.loss_bad[edges]).any()))

    def random_latency(self, edges) -> bool:
        return bool(self.random_latency_links()[edges].any())

    @property
    def max_latency(self) -> float:
        bounds = [float(np.max(self.latency_high, initial=0.0))]
        bounds += [float(np.max(tr.latency)) for tr in self.traces.values()]
        return max(bounds)


def gilbert_elliott(bad, states, lossy, p, r, loss_good, loss_bad):
    """Advance the chains through n beacons: delivered (n, B, W) from the state draws and
    loss draws (n, B, W) each; ``bad`` (B, W), the chains' states, is updated in place.

    The chain is sequential: one state update per beacon (a compiled twin of this loop
    lives in platoonlab.engine.compiled.channel, with the same comparisons)."""
    delivered = np.empty(lossy.shape, dtype=bool)
    for i in range(lossy.shape[0]):
        bad[...] = np.where(bad, states[i] >= r, states[i] < p)
        delivered[i] = lossy[i] >= np.where(bad, loss_bad, loss_good)
    return delivered


class LinkChannel:
    """Decides, for the beacons a group of links carries at one instant, loss and delay.

    ``edges`` are the link indices of the group (links whose senders beacon together);
    each group draws from its own per-run random streams.
    """

    def __init__(self, params: LinkChannelParams, edges: np.ndarray, keys: list[RunKey], dt: float, name: str):
        self.edges = edges
        self.dt = dt
        sel = lambda x: x[edges]  # noqa: E731
        self.p, self.r = sel(params.p), sel(params.r)
        self.loss_good, self.loss_bad = sel(params.loss_good), sel(params.loss_bad)
        self.low, self.high = sel(params.latency_low), sel(params.latency_high)
        self.random_latency = params.random_latency(edges)
        self.traces = {pos: params.traces[e] for pos, e in enumerate(edges) if e in params.traces}
        self.has_losses = params.has_losses(edges)
        self.markov = params.markov(edges)
        self.chain = gilbert_elliott  # a faster twin may replace it (same comparisons, same results)
        width = edges.size
        self.bad = np.zeros((len(keys), width), dtype=bool)  # every chain starts in Good
        self._state_draws = RandomStream(keys, f"{name}/ge-state", width) if self.markov else None
        self.loss_model = params.loss_model
        self._model_state = None if self.loss_model is None else self.loss_model.initial_state(len(keys), edges)
        # Memoryless draws are turned into outcomes a chunk at a time.
        if self.loss_model is not None:  # its uniforms, its own outcomes
            self._loss_draws = RandomStream(keys, f"{name}/loss", width)
        elif self.has_losses and not self.markov:
            self._loss_draws = RandomStream(keys, f"{name}/loss", width, transform=lambda u: u >= self.loss_good)
        else:
            self._loss_draws = RandomStream(keys, f"{name}/loss", width) if self.has_losses else None
        self._latency_draws = RandomStream(
            keys, f"{name}/latency", width,
            transform=lambda u: np.ceil((self.low + (self.high - self.low) * u) / dt - 1e-9).astype(np.int64),
        ) if self.random_latency else None
        self._all_delivered = np.ones((len(keys), width), dtype=bool)
        self._constant_delay = np.ceil(np.broadcast_to(self.low, (len(keys), width)) / dt - 1e-9).astype(np.int64)

    def transmit(self, t_gen: np.ndarray):
        """Loss and delay of the beacons generated at the instants ``t_gen`` (n,) [s], in order.

        Returns (delivered (n, B, W) bool, delay_steps (n, B, W) int); one beacon per link
        and instant. The draws are the same whether instants come one or many at a time.
        """
        t_gen = np.atleast_1d(np.asarray(t_gen, dtype=float))
        n = t_gen.size
        if self.loss_model is not None:
            u = self._loss_draws.draw_many(n)
            delivered = np.asarray(self.loss_model.delivered(self._model_state, u, t_gen, self.edges))
            if delivered.shape != u.shape or delivered.dtype != bool:
                raise TypeError(f"{type(self.loss_model).__name__}.delivered returned {delivered.dtype} "
                                f"{delivered.shape}; a bool array {u.shape} (beacons, runs, links) is the contract")
        elif self.markov:
            # The chain is sequential: one state update per beacon.
            states = self._state_draws.draw_many(n)
            lossy = self._loss_draws.draw_many(n)
            delivered = self.chain(self.bad, states, lossy, self.p, self.r, self.loss_good, self.loss_bad)
        elif self.has_losses:
            delivered = self._loss_draws.draw_many(n)
        else:
            delivered = np.broadcast_to(self._all_delivered, (n,) + self._all_delivered.shape)
        if self.random_latency:
            delay = self._latency_draws.draw_many(n)
        else:
            delay = np.broadcast_to(self._constant_delay, (n,) + self._constant_delay.shape)
        if self.traces:
            delay = delay.copy()
            for pos, trace in self.traces.items():
                delay[:, :, pos] = np.ceil(np.interp(t_gen, trace.time, trace.latency) / self.dt - 1e-9)[:, None]
        return delivered, delay
