"""What a manoeuvre run needs: the vehicles, the road, the channel and the manoeuvres."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.errors import InputError
from .lanes import Road

KINDS = ("join-back", "join-middle", "leave", "split", "merge", "lane-change")


@dataclass(frozen=True)
class Manoeuvre:
    """kind: one of KINDS; at: when the initiating vehicle starts it [s]; vehicle: the
    joiner, the leaver, the vehicle the platoon splits at, the rear platoon's leader (merge)
    or the leader of the platoon changing lane; leader: the platoon's leader (join, merge:
    the platoon to join; lane-change: ``vehicle`` itself); behind: join-middle's vehicle the
    joiner is to follow; lane: lane-change's target lane."""

    kind: str
    at: float
    vehicle: int
    leader: int = 0
    behind: int = -1
    lane: int = -1


ATTACKS = ("fake-join-request", "fake-gap-ready", "replayed-accept")


@dataclass(frozen=True)
class ForgedMessages:
    """An attack on the manoeuvre messages (docs/manoeuvres.md, "Attacks on manoeuvres"):
    from ``start`` to ``stop`` [s], the beacons of identity ``sender`` carry the forged
    message (a REQUEST, a GAP_READY, or an ACCEPT replayed with the ``nonce`` of the
    request it once answered) addressed to ``to``, in place of the sender's own message
    (the payload attack point, docs/attacks.md)."""

    kind: str
    sender: int
    to: int
    start: float
    stop: float
    nonce: int = 0  # requests number their nonces from 1: 0 answers no request of the run


@dataclass(frozen=True)
class Defenses:
    """The protocol's checks of what it hears. checks: on, with the detector of forged
    messages (detection.py; off only to measure an attack's effect); request_range: a
    leader answers a request only from a sender whose beacon puts it this near [m];
    gap_tolerance: a GAP_READY is believed when the gap the leader computes from the two
    vehicles' beacons exceeds the opened gap less this [m]."""

    checks: bool = True
    request_range: float = 300.0
    gap_tolerance: float = 0.5


@dataclass(frozen=True)
class Timeouts:
    """[s]: the joiner/leaver waiting for the leader's answer; the leader waiting for the
    joiner in position (or the leaver out of the lane); the joiner waiting for the
    commit; how long a final message (DONE, ABORT) is repeated at most."""

    reply: float = 5.0
    position: float = 60.0
    join: float = 10.0
    linger: float = 3.0


@dataclass(frozen=True)
class Laws:
    """CACC (Rajamani eq. 7.39) and ACC (eq. 6.18) parameters, SUMO CC's defaults
    (docs/plexe.md), the join approach's (PLEXE JoinAtBack) and the split's."""

    spacing: float = 5.0  # s [m]
    c1: float = 0.5
    xi: float = 1.0
    omega_n: float = 0.2  # [rad/s]
    acc_headway: float = 1.5  # [s]
    acc_lambda: float = 0.1  # [1/s]
    cc_kp: float = 1.0  # [1/s]
    cc_accel: float = 1.5  # [m/s^2]
    cc_decel: float = 1.5  # [m/s^2]
    approach_spacing: float = 15.0  # PLEXE's faked-CACC spacing while approaching [m]
    join_distance: float = 10.0  # join-middle: PLEXE joindemo's JOIN_DISTANCE (2 s) [m]
    approach_margin: float = 11.0  # in position when d < s + margin (PLEXE) [m]
    approach_extra_speed: float = 30.0 / 3.6  # PLEXE's approach cruise speed over the platoon's [m/s]
    leave_speed_drop: float = 2.0  # a leaver's cruise speed under the platoon's, out of the lane [m/s]
    split_headway: float = 1.2  # the split-off leader's ACC time gap [s]
    split_ramp: float = 10.0  # its time gap ramps from the current one over this [s]


@dataclass(frozen=True)
class Setup:
    """Initial state per vehicle (N,), index 0 = platoon 0's leader (drives the profile).

    pred0/lead0: the initial formation (membership.py); cruise: each vehicle's cruise
    speed for the ACC/CC laws [m/s]; leader_speed: platoon 0's leader profile v_ref (K+1,)
    [m/s], followed with u = a_ref + k_v (v_ref - v)."""

    dt: float
    duration: float
    position: np.ndarray
    speed: np.ndarray
    lane: np.ndarray
    pred0: np.ndarray
    lead0: np.ndarray
    cruise: np.ndarray
    length: np.ndarray
    lag: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    leader_speed: np.ndarray
    leader_accel: np.ndarray
    leader_gain: float = 1.0
    loss: float = 0.0  # Bernoulli loss per beacon and link
    latency: float = 0.02  # [s] constant
    beacon_period: float = 0.1  # [s]
    manoeuvres: tuple[Manoeuvre, ...] = ()
    road: Road = field(default_factory=Road)
    laws: Laws = field(default_factory=Laws)
    timeouts: Timeouts = field(default_factory=Timeouts)
    record_every: int = 10  # [steps]
    attacks: tuple[ForgedMessages, ...] = ()
    defenses: Defenses = field(default_factory=Defenses)
    max_members: int = 0  # a leader refuses a join that would make its platoon longer (0: no limit)

    @property
    def n(self) -> int:
        return int(self.position.size)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    def validate(self) -> None:
        """Refuse what the loop cannot do: InputError naming the field (``manoeuvres[q].vehicle`` ...)."""
        from .membership import check

        try:
            check(self.pred0, self.lead0)
        except ValueError as exc:
            raise InputError(str(exc), field="platoon") from None
        for q, m in enumerate(self.manoeuvres):
            where = f"manoeuvres[{q}]"
            if m.kind not in KINDS:
                raise InputError(f"{m.kind!r} is not one of {', '.join(KINDS)}", field=f"{where}.type")
            if not 0 <= m.vehicle < self.n:
                raise InputError(f"{m.vehicle} is not a vehicle (0..{self.n - 1})", field=f"{where}.vehicle")
            if m.at < 0.0:  # one at or after the run's end never starts (reported incomplete)
                raise InputError(f"{m.at} s is before the run", field=f"{where}.at")
            if not 0 <= m.leader < self.n or self.lead0[m.leader] != m.leader:
                raise InputError(f"vehicle {m.leader} leads no platoon", field=f"{where}.leader")
            if m.kind == "join-middle":
                if not 0 <= m.behind < self.n or self.lead0[m.behind] != m.leader:
                    raise InputError(f"vehicle {m.behind} is not in platoon {m.leader}", field=f"{where}.behind")
                if not np.any((self.pred0 == m.behind) & (self.lead0 == m.leader)):
                    raise InputError(f"vehicle {m.behind} is the platoon's last: use join-back",
                                     field=f"{where}.behind")
            if m.kind in ("join-back", "join-middle") and self.lead0[m.vehicle] != -1:
                raise InputError(f"vehicle {m.vehicle} is already in a platoon", field=f"{where}.vehicle")
            if m.kind == "merge" and (self.lead0[m.vehicle] != m.vehicle or m.vehicle == m.leader):
                raise InputError(f"vehicle {m.vehicle} leads no platoon behind platoon {m.leader}",
                                 field=f"{where}.vehicle")
            if m.kind == "lane-change":
                if self.lead0[m.vehicle] != m.vehicle or np.count_nonzero(self.lead0 == m.vehicle) < 2:
                    raise InputError(f"vehicle {m.vehicle} leads no platoon of two or more", field=f"{where}.vehicle")
                if not 0 <= m.lane < self.road.lanes or m.lane == self.lane[m.vehicle]:
                    raise InputError(f"lane {m.lane} is not another lane of a road of {self.road.lanes} lanes",
                                     field=f"{where}.lane")
            if m.kind in ("leave", "split") and (self.lead0[m.vehicle] != m.leader or m.vehicle == m.leader):
                raise InputError(f"vehicle {m.vehicle} is not a follower of platoon {m.leader}",
                                 field=f"{where}.vehicle")
        for q, a in enumerate(self.attacks):
            where = f"attacks[{q}]"
            if a.kind not in ATTACKS:
                raise InputError(f"{a.kind!r} is not one of {', '.join(ATTACKS)}", field=f"{where}.type")
            for name in ("sender", "to"):
                if not 0 <= getattr(a, name) < self.n:
                    raise InputError(f"{getattr(a, name)} is not a vehicle (0..{self.n - 1})", field=f"{where}.{name}")
            if not a.stop > a.start:
                raise InputError(f"stop {a.stop} s is not after start {a.start} s", field=f"{where}.stop")
        if len({m.vehicle for m in self.manoeuvres}) < len(self.manoeuvres) or len(self.manoeuvres) > 1:
            raise InputError("this first round runs one manoeuvre per scenario", field="manoeuvres")
