"""Manoeuvre scenarios (``kind = "manoeuvre"``): the pydantic schema (docs/manoeuvres.md).

A CACC platoon on a road with lanes, further platoons behind it, other vehicles outside
any platoon, and the manoeuvres (join at the back or in the middle, leave, split, merge,
whole-platoon lane change) that change it during the run.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, PositiveFloat, PositiveInt

from .header import NonNeg, Prob, ScenarioHeader, Strict
from .schema import Backend, NativeBackendSpec


class RoadSpec(Strict):
    lanes: PositiveInt = Field(2, description="lanes, numbered from 0 (the platoon's, by default)")
    lane_width: PositiveFloat = Field(3.5, description="[m]")
    vehicle_width: PositiveFloat = Field(1.8, description="laterally closer than this, two vehicles can touch [m]")
    change_duration: PositiveFloat = Field(4.0, description="duration T of a lane change (eq. 1) [s]")
    safe_standstill: NonNeg = Field(2.0, description="s0 of the target lane's check (eq. 4) [m]")
    safe_time_gap: NonNeg = Field(1.0, description="h_lc of the target lane's check (eq. 4) [s]")


class PlatoonSpec(Strict):
    vehicles: int = Field(ge=2, description="vehicles of the platoon, leader first (numbered 0 ..)")
    speed: PositiveFloat = Field(25.0, description="the leader's constant speed, everyone's at t = 0 [m/s]")
    lane: int = Field(0, ge=0, description="its lane")
    max_vehicles: int | None = Field(None, ge=1, description="its leader refuses a join beyond this many (REJECT)")


class VehicleSpec(Strict):
    length: PositiveFloat = Field(4.0, description="[m]")
    lag: PositiveFloat = Field(0.5, description="first-order actuation lag [s]")
    u_min: float = Field(-6.0, lt=0, description="[m/s^2]")
    u_max: PositiveFloat = Field(2.5, description="[m/s^2]")


class ControllerSpec(Strict):
    """CACC (Rajamani eq. 7.39, SUMO CC's defaults: docs/plexe.md)."""

    spacing: PositiveFloat = Field(5.0, description="s [m]")
    c1: Prob = Field(0.5, description="C1 [-]")
    xi: float = Field(1.0, ge=1.0, description="[-]")
    omega_n: PositiveFloat = Field(0.2, description="[rad/s]")
    approach_extra_speed: NonNeg = Field(30.0 / 3.6, description="a joiner's cruise speed over the leader's while "
                                         "it approaches (PLEXE JoinAtBack: 30 km/h) [m/s]")
    join_distance: PositiveFloat = Field(10.0, description="join-middle: the joiner's and the opener's distance "
                                         "while the gap opens (PLEXE joindemo: 2 x 5 m) [m]")


class RearPlatoonSpec(Strict):
    vehicles: int = Field(ge=1, description="vehicles of this platoon, its leader first, numbered after the "
                          "platoons before it")
    position: float = Field(description="its leader's front bumper relative to platoon 0's leader's at t = 0 [m]")
    speed: PositiveFloat = Field(description="everyone's speed at t = 0, and its leader's cruise speed [m/s]")
    lane: int = Field(0, ge=0, description="its lane")


class OtherVehicle(Strict):
    lane: int = Field(ge=0, description="its lane at t = 0")
    position: float = Field(description="front bumper relative to the platoon leader's at t = 0 [m]")
    speed: NonNeg = Field(description="[m/s]; also its cruise speed")


class NetworkSpec(Strict):
    period: PositiveFloat = Field(0.1, description="beacon period [s]")
    latency: NonNeg = Field(0.02, description="constant latency [s]")
    loss: Prob = Field(0.0, description="Bernoulli loss per beacon and link [-]")


class ManoeuvreSpec(Strict):
    type: Literal["join-back", "join-middle", "leave", "split", "merge", "lane-change"]
    at: NonNeg = Field(description="when it starts [s]")
    vehicle: int = Field(ge=0, description="the joiner, the leaver, the vehicle the platoon splits at, the leader "
                         "of the rear platoon that merges, or the leader of the platoon that changes lane")
    behind: int = Field(-1, description="join-middle: the member the joiner is to follow")
    lane: int = Field(-1, description="lane-change: the platoon's target lane")


class ManoeuvreAttackSpec(Strict):
    """Forged manoeuvre messages in the beacons of identity ``sender`` (docs/manoeuvres.md)."""

    type: Literal["fake-join-request", "fake-gap-ready", "replayed-accept"]
    sender: int = Field(ge=0, description="the identity the forged messages go out under: the attacker's own "
                        "vehicle, or the vehicle it impersonates")
    to: int = Field(ge=0, description="the vehicle they are addressed to")
    start: NonNeg = Field(description="[s]")
    stop: PositiveFloat = Field(description="[s]")


class DefenseSpec(Strict):
    checks: bool = Field(True, description="the protocol's checks of what it hears and the detector of "
                                          "forged messages (off: to measure an attack)")
    request_range: PositiveFloat = Field(300.0, description="a leader answers requests only from a sender whose "
                                         "beacon puts it this near [m]")
    gap_tolerance: NonNeg = Field(0.5, description="GAP_READY believed when the beacons' gap exceeds the opened "
                                  "gap less this [m]")


class TimeoutSpec(Strict):
    reply: PositiveFloat = Field(5.0, description="waiting for the leader's answer [s]")
    position: PositiveFloat = Field(60.0, description="the leader waiting for the joiner in position / the leaver out [s]")
    join: PositiveFloat = Field(10.0, description="the joiner waiting for the commit [s]")
    linger: PositiveFloat = Field(3.0, description="a final message (DONE, ABORT) repeated for [s]")


class ManoeuvreScenario(ScenarioHeader):
    kind: Literal["manoeuvre"]
    road: RoadSpec = Field(default_factory=RoadSpec)
    platoon: PlatoonSpec
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    platoons: list[RearPlatoonSpec] = Field(default_factory=list, description="further platoons (a merge's rear "
                                            "one), numbered after platoon 0, their leaders on ACC at their cruise speed")
    others: list[OtherVehicle] = Field(default_factory=list, description="vehicles outside any platoon, numbered "
                                       "after the platoons")
    network: NetworkSpec = Field(default_factory=NetworkSpec)
    manoeuvres: list[ManoeuvreSpec] = Field(min_length=1)
    timeouts: TimeoutSpec = Field(default_factory=TimeoutSpec)
    attacks: list[ManoeuvreAttackSpec] = Field(default_factory=list, description="forged manoeuvre messages")
    defenses: DefenseSpec = Field(default_factory=DefenseSpec)
    backend: Backend = Field(NativeBackendSpec(type="native"),
                             description='who moves the vehicles: platoonlab ("native") or SUMO ("sumo": a generated '
                                         'straight road of the road\'s lanes, platoonlab deciding)')
