"""Receiver-side channel emulation, the loopback socket and the scheduler's bookkeeping."""

import time

import numpy as np
import pytest

from platoonlab.deploy import wire
from platoonlab.deploy.clock import Scheduler
from platoonlab.deploy.transport import BeaconSocket, Inbox, LinkEmulator, parse_address


def emulator(**kw):
    base = dict(p=0.0, r=1.0, loss_good=0.0, loss_bad=0.0, latency_low=0.0, latency_high=0.0,
                rng=np.random.default_rng(5))
    return LinkEmulator(**{**base, **kw})


def test_bernoulli_loss_rate():
    em = emulator(loss_good=0.3, loss_bad=0.3)
    lost = np.mean([em.lost() for _ in range(20000)])
    assert abs(lost - 0.3) < 4 * np.sqrt(0.3 * 0.7 / 20000)


def test_gilbert_elliott_with_p_plus_r_one_is_bernoulli():
    # p + r = 1: the next state is independent of the current one; loss rate p loss_bad + r loss_good
    em = emulator(p=0.2, r=0.8, loss_good=0.05, loss_bad=0.9)
    lost = np.array([em.lost() for _ in range(40000)])
    rate = 0.2 * 0.9 + 0.8 * 0.05
    assert abs(lost.mean() - rate) < 4 * np.sqrt(rate * (1 - rate) / lost.size)
    # and independent: P(lost | previous lost) is the same rate
    assert abs(lost[1:][lost[:-1]].mean() - rate) < 0.03


def test_gilbert_elliott_bursts():
    em = emulator(p=0.01, r=0.1, loss_good=0.0, loss_bad=1.0)
    lost = np.array([em.lost() for _ in range(50000)])
    stationary = 0.01 / (0.01 + 0.1)
    assert abs(lost.mean() - stationary) < 0.03
    assert lost[1:][lost[:-1]].mean() > 0.8  # a loss is followed by a loss: bursts (1 - r = 0.9)


def test_uniform_latency_within_bounds_and_extra_delay():
    em = emulator(latency_low=0.01, latency_high=0.05, extra_delay=0.02)
    draws = np.array([em.latency(0.0) for _ in range(5000)])
    assert draws.min() >= 0.03 and draws.max() <= 0.07
    assert abs(draws.mean() - 0.05) < 0.002


def test_inbox_delivers_at_generation_time_plus_latency_and_rejects_strangers():
    start = 10_000_000_000
    inbox = Inbox({1: emulator(latency_low=0.03, latency_high=0.03)}, start)
    b = wire.Beacon(1, 5, start + 50_000_000, (0.0, 0.0, 0.0, 0.0), 0.0)
    assert inbox.accept(wire.encode(b), t_rx=start + 50_100_000) == (b, start + 50_100_000, False)
    assert inbox.due(start + 79_999_999) == []
    assert inbox.due(start + 80_000_000) == [b]
    # arrived after its emulated delivery time: delivered on arrival
    late = wire.Beacon(1, 6, start, (0.0,) * 4, 0.0)
    inbox.accept(wire.encode(late), t_rx=start + 90_000_000)
    assert inbox.due(start + 89_999_999) == [] and inbox.due(start + 90_000_000) == [late]
    assert inbox.accept(wire.encode(wire.Beacon(2, 0, start, (0.0,) * 4, 0.0)), start) is None  # no link 2 -> me
    assert inbox.accept(b"garbage", start) is None
    assert inbox.rejected == 1 and inbox.ignored == 1


def test_loopback_socket_carries_a_beacon_with_a_kernel_timestamp():
    rx = BeaconSocket(("127.0.0.1", 0))
    tx = BeaconSocket(("127.0.0.1", 0))
    try:
        b = wire.Beacon(3, 1, time.time_ns(), (1.0, 2.0, 3.0, 4.0), 5.0)
        tx.send(wire.encode(b), [rx.sock.getsockname()])
        got = []
        for _ in range(200):
            got = rx.receive_all(time.time_ns())
            if got:
                break
            time.sleep(0.005)
        assert len(got) == 1 and wire.decode(got[0][0]) == b
        assert rx.timestamps and got[0][1] >= b.t_gen_ns  # stamped by the kernel, after it was sent
    finally:
        rx.close()
        tx.close()


def _until_each_received(socks, tries: int = 200) -> dict[int, list]:
    """What each socket received, polled until every one has something (or ~1 s passed)."""
    got = {i: [] for i in range(len(socks))}
    for _ in range(tries):
        for i, s in enumerate(socks):
            got[i] += s.receive_all(time.time_ns())
        if all(got.values()):
            break
        time.sleep(0.005)
    return got


def test_loopback_broadcast_reaches_every_vehicle_socket():
    probe = BeaconSocket(("127.0.0.1", 0))
    port = probe.sock.getsockname()[1]
    probe.close()
    socks = [BeaconSocket(("", port), broadcast=True) for _ in range(3)]
    try:
        b = wire.Beacon(1, 9, time.time_ns(), (1.0, 2.0, 3.0, 4.0), 5.0)
        socks[1].send(wire.encode(b), [("127.255.255.255", port)])
        got = _until_each_received(socks)
        for i in range(3):  # one copy each, the sender's own included (its Inbox ignores it)
            assert [wire.decode(d) for d, _ in got[i]] == [b]
    finally:
        for s in socks:
            s.close()


def test_loopback_multicast_reaches_every_member_of_the_group():
    probe = BeaconSocket(("127.0.0.1", 0))
    port = probe.sock.getsockname()[1]
    probe.close()
    group = ("239.255.42.7", port)
    socks = [BeaconSocket(("", port), multicast=(group[0], "127.0.0.1")) for _ in range(3)]
    outsider = BeaconSocket(("127.0.0.1", 0))  # not a member: hears nothing
    try:
        b = wire.Beacon(2, 4, time.time_ns(), (1.0, 2.0, 3.0, 4.0), 5.0)
        socks[2].send(wire.encode(b), [group])
        got = _until_each_received(socks)
        for i in range(3):  # one copy each, the sender's own looped back
            assert [wire.decode(d) for d, _ in got[i]] == [b]
        assert outsider.receive_all(time.time_ns()) == []
    finally:
        for s in socks + [outsider]:
            s.close()


def test_parse_address():
    assert parse_address("10.0.0.2:47000") == ("10.0.0.2", 47000)
    for bad in ("10.0.0.2", "host:0", "host:x", "host:70000"):
        with pytest.raises(ValueError):
            parse_address(bad)


def test_scheduler_skips_when_far_behind_and_counts_misses():
    period = 0.01
    behind = 50  # as if the process had been stopped for 50 periods
    sched = Scheduler(time.monotonic_ns() - behind * 10_000_000, period, max_behind=10)
    tick = sched.next()
    assert tick.step >= behind and tick.skipped == tick.step  # steps 0 .. step-1 skipped
    assert sched.missed(tick, sched.release_of(tick.step + 1) + 1)
    assert not sched.missed(tick, sched.release_of(tick.step + 1))
