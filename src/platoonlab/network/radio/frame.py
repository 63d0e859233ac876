"""The frame level in the platoon loop and in experiments (docs/network.md, "Frame level").

The medium itself is :mod:`.medium`. Here:

- :func:`platoon_step`: one step of one run's medium in the loop, written once for both
  engines (the numpy engine calls it compiled through :class:`PlatoonMedium`, the
  compiled tick from its loop): the beacons of the step handed to their MACs, the
  background frames due, the medium run to the next step, each reception of a beacon an
  arrival in ``pending`` and a latency sample;
- :class:`PlatoonMedium`: the per-run arrays and draws of the platoon's medium, and the
  numpy engine's loop over runs;
- :class:`Medium`: one medium driven from Python (tests, :func:`line_experiment`).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ...core.jitable import compiled, jitable
from .analytical import frame_bytes
from .medium import DONE, TABLE_FULL, new_state, phy_of, run_until, submit
from .params import Radio80211p
from .phy import airtime

RNG_STREAM = "beacon/80211p-frame"  # the per-run stream of the medium's draws


def max_latency(radio: Radio80211p, period: float) -> float:
    """The longest a beacon can take [s]: it starts within one period (the queue holds one
    beacon) and ends one airtime later, plus propagation (under a microsecond per 300 m)."""
    return period + airtime(frame_bytes(radio)) + 1e-5


# What every run shares: the vehicles' beacon phases (N,) [steps] and period [steps], the
# link of each (receiver, sender) pair of stations (-1: none), the beacon and background
# frame sizes [bytes], the background's frame interval [s], and the step dt [s].
Platoon = namedtuple("Platoon", "phase period link_of size bg_size bg_interval dt")
# One run's own: the vehicles' hand-off offsets (N,) [s] within their step, the background's
# next frame times (Q,) [s], the stations' coordinates (n,) x2 [m] (x of the vehicles
# rewritten every step), the channel's counts per link (E,), and the latency samples:
# sample_link/step/latency[:n_samples[0]] (the link, the step of the reception, [s]).
Run = namedtuple("Run", "offsets bg_next x y sent delivered distance_sum sample_link sample_step sample_latency "
                        "n_samples")


@jitable
def platoon_step(m, phy, rng, pl, run, k, position, pending):
    """Step k of one run's medium: the vehicles whose phase comes hand their beacon (the
    state of step k, at ``position`` (N,) [m]) to their MAC at t_k + offset, then the
    background frames due before t_{k+1}; the medium runs to t_{k+1}. Each reception of a
    beacon on a link arrives at k_gen + ceil(latency / dt), latency from its state's
    sampling, into ``pending`` (E, depth) at that step's slot (the newest generation
    wins). Returns DONE, or TABLE_FULL (an internal fault: the table is sized by
    :class:`PlatoonMedium`)."""
    n_vehicles = position.size
    t0, t1 = k * pl.dt, (k + 1) * pl.dt
    for j in range(n_vehicles):
        run.x[j] = position[j]
    phase = k % pl.period
    for j in range(n_vehicles):
        if pl.phase[j] != phase:
            continue
        if submit(m, j, t0 + run.offsets[j], pl.size, k, run.x, run.y) != DONE:
            return TABLE_FULL
        for r in range(n_vehicles):
            e = pl.link_of[r, j]
            if e >= 0:
                run.sent[e] += 1
                run.distance_sum[e] += abs(position[j] - position[r])
    for i in range(run.bg_next.size):
        while run.bg_next[i] < t1:
            if submit(m, n_vehicles + i, run.bg_next[i], pl.bg_size[i], -1, run.x, run.y) != DONE:
                return TABLE_FULL
            run.bg_next[i] += pl.bg_interval[i]
    depth = pending.shape[1]
    while True:
        status = run_until(m, phy, rng, t1)
        for q in range(m.n_log[0]):
            tag = m.log_tag[q]
            e = pl.link_of[m.log_receiver[q], m.log_sender[q]]
            if tag < 0 or e < 0 or not m.log_ok[q]:
                continue
            t_rx = m.log_t_rx[q]
            run.delivered[e] += 1
            s = run.n_samples[0]
            run.sample_link[s], run.sample_step[s], run.sample_latency[s] = e, k, t_rx - m.log_t_gen[q]
            run.n_samples[0] = s + 1
            arrival = tag + np.int64(np.ceil((t_rx - tag * pl.dt) / pl.dt - 1e-9))
            slot = arrival % depth
            if pending[e, slot] < tag:
                pending[e, slot] = tag
        m.n_log[0] = 0
        if status == DONE:
            return DONE


class PlatoonMedium:
    """The frame level's arrays for every run of a platoon: one medium per run, the
    vehicles stations 0..N-1 on the road's axis, background transmitters after them.

    At step k each vehicle whose phase comes hands its beacon to its MAC at t_k + o_j dt,
    o_j ~ U[0, 1) drawn per run and vehicle once: the continuous beacon timers of PLEXE
    that the step grid quantizes (without them, vehicles of one phase would all find the
    medium idle at the same instant and always collide).
    """

    def __init__(self, radio: Radio80211p, phase_steps, period: int, links, keys, dt: float, n_vehicles: int,
                 n_steps: int, sent: np.ndarray, delivered: np.ndarray, distance_sum: np.ndarray):
        """``sent``, ``delivered``, ``distance_sum`` (B, E): the engine's counts, which the
        medium adds to."""
        N, B, E = n_vehicles, len(keys), links.size
        background = radio.background
        n = N + len(background)
        self.n_vehicles, self.links = N, links
        self.phy = phy_of(radio)
        link_of = np.full((n, n), -1, np.int64)  # [receiver, sender] -> link
        link_of[links.receiver, links.sender] = np.arange(E)
        self.platoon = Platoon(np.asarray(phase_steps, np.int64) % period, int(period), link_of, frame_bytes(radio),
                               np.array([bg.size + radio.mac_overhead_bytes for bg in background], np.int64),
                               np.array([1.0 / bg.rate for bg in background]), float(dt))
        # Frames alive at once: at most one queued and one on the air per station, those
        # handed over in this step and any left from the last (a hand-off at exactly t_{k+1}).
        per_step = N + sum(int(np.ceil(bg.rate * dt)) + 1 for bg in background)
        capacity = 2 * n + 2 * per_step + 8
        samples = E * (-(-(n_steps + 1) // period) + 1)  # at most one per beacon sent
        self.rngs, self.states, self.runs = [], [], []
        for b, key in enumerate(keys):
            rng = np.random.Generator(np.random.PCG64(key.sequence(RNG_STREAM)))
            offsets = rng.random(N) * dt
            bg_next = np.array([rng.random() / bg.rate for bg in background])
            x = np.zeros(n)
            y = np.zeros(n)
            for i, bg in enumerate(background):
                x[N + i], y[N + i] = bg.x, bg.y
            self.rngs.append(rng)
            self.states.append(new_state(n, capacity, 4 * n))
            self.runs.append(Run(offsets, bg_next, x, y, sent[b], delivered[b], distance_sum[b],
                                 np.zeros(samples, np.int64), np.zeros(samples, np.int64), np.zeros(samples),
                                 np.zeros(1, np.int64)))
        self._step = None

    def step(self, k: int, position: np.ndarray, pending: np.ndarray) -> None:
        """The numpy engine's step k: every run's medium (positions (B, N) [m], pending (B, E, depth))."""
        if self._step is None:
            self._step = compiled(platoon_step)
        for b in range(len(self.runs)):
            status = self._step(self.states[b], self.phy, self.rngs[b], self.platoon, self.runs[b], k, position[b],
                                pending[b])
            check(status)

    def busy_time(self) -> float:
        """[s] the vehicles sensed the medium busy, summed over vehicles and runs."""
        return float(sum(state.busy_time[:self.n_vehicles].sum() for state in self.states))

    def latency_samples(self) -> list:
        """Per link, the delivered beacons' latencies [s], step by step and run by run."""
        count = [int(run.n_samples[0]) for run in self.runs]
        link = np.concatenate([run.sample_link[:c] for run, c in zip(self.runs, count)])
        step = np.concatenate([run.sample_step[:c] for run, c in zip(self.runs, count)])
        latency = np.concatenate([run.sample_latency[:c] for run, c in zip(self.runs, count)])
        order = np.argsort(step, kind="stable")  # runs in order within a step, receptions in order within a run
        link, latency = link[order], latency[order]
        return [latency[link == e] for e in range(self.links.size)]


def check(status: int) -> None:
    if status == TABLE_FULL:
        raise RuntimeError("internal fault: the frame level's table of frames overflowed")


Frame = namedtuple("Frame", "sender tag t_gen")  # what a reception says of its frame


class Medium:
    """One medium of ``n`` stations driven from Python: frames submitted with the
    stations' positions, run to an instant; ``received`` lists (frame, receivers (R,),
    success (R,), t_rx (R,) [s]) in the order the frames ended."""

    def __init__(self, radio: Radio80211p, n: int, rng: np.random.Generator, capacity: int = 64):
        self.phy, self.rng, self.n = phy_of(radio), rng, n
        self.state = new_state(n, capacity, 4 * n)
        self.received: list[tuple] = []
        self._submit, self._run = compiled(submit), compiled(run_until)

    def submit(self, sender: int, t: float, xy: np.ndarray, size: int, tag: int | None = None) -> None:
        """A frame of ``size`` bytes (MAC overhead included) handed to ``sender``'s MAC at t,
        the stations at ``xy`` (n, 2) [m] at that instant (``tag``: a label >= 0, or None)."""
        x, y = np.ascontiguousarray(xy[:, 0], dtype=float), np.ascontiguousarray(xy[:, 1], dtype=float)
        while self._submit(self.state, sender, float(t), int(size), -1 if tag is None else int(tag), x, y) != DONE:
            self.state = _grown(self.state)

    def run_until(self, until: float) -> None:
        """Process every event before ``until`` [s]."""
        while True:
            status = self._run(self.state, self.phy, self.rng, float(until))
            self._take_log()
            if status == DONE:
                return

    def _take_log(self) -> None:
        m = self.state
        count = int(m.n_log[0])
        m.n_log[0] = 0
        if not count:
            return
        sender, tag, t_gen = m.log_sender[:count], m.log_tag[:count], m.log_t_gen[:count]
        # One frame's receptions are consecutive rows (one sender and hand-off time per frame).
        new = np.flatnonzero(np.r_[True, (sender[1:] != sender[:-1]) | (t_gen[1:] != t_gen[:-1])])
        for a, b in zip(new, np.r_[new[1:], count]):
            frame = Frame(int(sender[a]), None if tag[a] < 0 else int(tag[a]), float(t_gen[a]))
            self.received.append((frame, m.log_receiver[a:b].copy(), m.log_ok[a:b].copy(), m.log_t_rx[a:b].copy()))

    def take_received(self) -> list[tuple]:
        out, self.received = self.received, []
        return out


def _grown(m):
    """The medium ``m`` with a frame table twice as large (the new slots free)."""
    old = m.f_sender.size
    bigger = new_state(m.busy.size, 2 * old, m.log_sender.size)
    fields = {}
    for name, value in m._asdict().items():
        if name.startswith("f_") or name.startswith("heap_"):
            grown = getattr(bigger, name)
            grown[:old] = value
            fields[name] = grown
        else:
            fields[name] = value
    free = np.concatenate([np.arange(2 * old - 1, old - 1, -1), m.free[:m.n_free[0]]])
    fields["free"] = bigger.free  # room for every slot
    bigger.free[:free.size] = free
    fields["n_free"] = np.array([free.size], np.int64)
    return type(m)(**fields)


def line_experiment(radio: Radio80211p, n: int, spacing: float, rate: float, duration: float, seed: int,
                    warmup: float = 1.0, offsets: np.ndarray | None = None) -> dict:
    """Stations in a line ``spacing`` apart, each broadcasting ``rate`` frames per second
    from its offset in the first period (given, or drawn uniformly), ns-3's case in
    benchmarks/ns3_80211p.py.

    Returns per ordered pair (receiver, sender): ``distance`` (n, n) [m], ``sent`` and
    ``delivered`` (n, n) counts over the frames generated after ``warmup`` and at least
    one period before the end, and ``latency`` (list of delivered latencies [s])."""
    rng = np.random.Generator(np.random.PCG64(seed))
    xy = np.zeros((n, 2))
    xy[:, 0] = -spacing * np.arange(n)
    size = frame_bytes(radio)
    period = 1.0 / rate
    offsets = rng.random(n) * period if offsets is None else np.asarray(offsets, dtype=float)
    times = [(offsets[j] + i * period, j) for j in range(n) for i in range(int((duration - offsets[j]) / period) + 1)]
    times.sort()
    bg_times = [(rng.random() / bg.rate + i / bg.rate, n + q) for q, bg in enumerate(radio.background)
                for i in range(int(duration * bg.rate))]
    if radio.background:
        xy = np.vstack([xy, [(bg.x, bg.y) for bg in radio.background]])
    medium = Medium(radio, len(xy), rng, capacity=len(times) + len(bg_times) + 1)
    for t, j in times:
        medium.submit(j, t, xy, size, tag=j)
    for t, q in bg_times:
        medium.submit(q, t, xy, radio.background[q - n].size + radio.mac_overhead_bytes, tag=None)
    medium.run_until(duration + 1.0)
    sent = np.zeros((n, n), np.int64)
    counted = lambda t: warmup <= t <= duration - period  # noqa: E731
    for t, j in times:
        if counted(t):
            sent[:, j] += 1
    np.fill_diagonal(sent, 0)
    delivered = np.zeros((n, n), np.int64)
    latency = []
    for frame, receivers, ok, t_rx in medium.received:
        if frame.tag is None or not counted(frame.t_gen):
            continue
        mine = receivers < n
        r, good = receivers[mine & ok], (t_rx - frame.t_gen)[mine & ok]
        delivered[r, frame.sender] += 1
        latency.extend(good.tolist())
    distance = np.abs(xy[:n, 0][:, None] - xy[:n, 0][None, :])
    return {"distance": distance, "sent": sent, "delivered": delivered, "latency": np.asarray(latency)}
