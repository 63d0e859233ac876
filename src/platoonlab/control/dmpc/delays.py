"""Communication delays of the DMPC loop (Yan et al. 2020, Section 3, Assumption 4, Figure 1).

The followers optimize synchronously at the instants k_0 = 0, k_{r+1} = k_r + 1 + n_{k_r}.
At k_r every follower sends its state trajectory x*_i(.|k_r); on the link j -> i it
arrives at k_r + 1 + n^{ij}_k (n = 0: at the next sample). The round's delay is
n_k = max_i max_{j in N_i u {0}} ceil(n^{ij}_k) (the synchronization of Section 3), and
Assumption 4 bounds it: tau = n_k T <= (N - 1) T, so the stored sequence u*(k + p | k),
p = 0..n_k, never runs out.

Two sources, each giving per round ``(n_k, stale)`` where ``stale`` is the set of links
(i, j) whose trajectory of this round had not arrived by the synchronization instant:

* :class:`SequenceDelays`: the paper's delay sequence (34), tau_r [s] for the r-th round
  (cyclically if the run has more rounds), n_k = ceil(tau_r / T). Never stale.
* :class:`ChannelDelays`: a small self-contained channel per directed link: per packet a
  latency uniform in [low, high] [s] and a Bernoulli loss. The sender re-broadcasts its
  trajectory of the round every step until the next round (a packet sent at k + s with
  latency L is usable from k + s + 1 + ceil(L / T)), so the first delivery on a link
  takes n^{ij} = min over delivered packets of s + ceil(L_s / T) steps. The round waits for
  the slowest link, but at most N - 1 steps (the end of the stored plan): a link still
  undelivered then is ``stale`` and its receiver keeps the freshest trajectory it holds
  (an older round's, shifted further). A latency bound above (N - 1) T is refused; losses
  can still make a wait exceed it, which is what ``stale`` records.
"""

from __future__ import annotations

import math

import numpy as np

from ...core.errors import InputError


def delay_steps(tau: float, T: float) -> int:
    """ceil(tau / T) for a delay tau [s] (robust to 1.3 / 0.1 = 13.000000000000002)."""
    return int(math.ceil(tau / T - 1e-9))


def check_bound(tau: float, T: float, N: int, field: str) -> None:
    """Assumption 4: tau <= (N - 1) T, else InputError naming ``field``."""
    if delay_steps(tau, T) > N - 1:
        raise InputError(f"delay {tau:g} s exceeds (N - 1) T = {(N - 1) * T:g} s (Assumption 4: the stored "
                         "plan must last until the next optimization)", field=field)


class NoDelays:
    def round(self, r: int) -> tuple[int, frozenset]:
        return 0, frozenset()


class SequenceDelays:
    def __init__(self, taus, T: float, N: int, field: str = "delays.sequence"):
        taus = [float(t) for t in taus]
        if not taus:
            raise InputError("needs at least one delay", field=field)
        for r, tau in enumerate(taus):
            if tau < 0:
                raise InputError(f"delay {tau:g} s is negative", field=f"{field}[{r}]")
            check_bound(tau, T, N, f"{field}[{r}]")
        self.steps = [delay_steps(t, T) for t in taus]

    def round(self, r: int) -> tuple[int, frozenset]:
        return self.steps[r % len(self.steps)], frozenset()


class ChannelDelays:
    """links: the directed links (i, j) (i receives from j; j = 0 is the leader)."""

    def __init__(self, links, T: float, N: int, low: float, high: float, loss: float, seed: int = 0,
                 field: str = "delays"):
        if not 0 <= low <= high:
            raise InputError("latency needs 0 <= low <= high", field=f"{field}.latency")
        check_bound(high, T, N, f"{field}.latency.high")
        if not 0 <= loss < 1:
            raise InputError("loss must be in [0, 1)", field=f"{field}.loss")
        self.links = sorted(links)
        self.T, self.N, self.low, self.high, self.loss = T, N, low, high, loss
        self.rng = np.random.default_rng(seed)

    def first_delivery(self) -> np.ndarray:
        """n^{ij} per link for one round (N - 1 + 1 = N if nothing arrived by the deadline)."""
        n = np.full(len(self.links), self.N, dtype=int)
        for s in range(self.N):  # packets sent at k + s, s = 0..N-1
            latency = self.rng.uniform(self.low, self.high, len(self.links))
            lost = self.rng.random(len(self.links)) < self.loss
            steps = s + np.array([delay_steps(x, self.T) for x in latency])
            n = np.where(lost, n, np.minimum(n, steps))
        return n

    def round(self, r: int) -> tuple[int, frozenset]:
        n = self.first_delivery()
        stale = frozenset(link for link, x in zip(self.links, n) if x > self.N - 1)
        return int(min(n.max(initial=0), self.N - 1)), stale
