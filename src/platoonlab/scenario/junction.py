"""Junction scenarios (``kind = "junction"``): the pydantic schema."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, PositiveFloat, PositiveInt, model_validator

from .header import NonNeg, Prob, ScenarioHeader, Strict, TimeBlock
from .schema import Attack, BeaconNetworkSpec

# Documented vehicle models (the seed's experiment: a Volvo XC90, a Volvo S90, a Volvo FH16).
# Masses and lengths: manufacturer figures (XC90 curb weight ~2,050 kg, 4.95 m; S90 ~1,850 kg,
# 4.96 m; FH16 tractor unit ~9,000 kg, ~6.2 m without trailer). Limits: comfortable urban
# driving for the cars (+3 / -6 m/s^2) and a loaded truck (+1.2 / -4 m/s^2); 50 km/h city
# speed limit (AstaZero's city area).
MODELS = {
    "xc90": {"mass": 2050.0, "length": 4.95, "a_min": -6.0, "a_max": 3.0, "v_max": 13.9},
    "s90": {"mass": 1850.0, "length": 4.96, "a_min": -6.0, "a_max": 3.0, "v_max": 13.9},
    "fh16": {"mass": 9000.0, "length": 6.2, "a_min": -4.0, "a_max": 1.2, "v_max": 13.9},
}
MODEL_NAMES = {"xc90": "Volvo XC90", "s90": "Volvo S90", "fh16": "Volvo FH16", "custom": "custom vehicle"}


def vehicle_label(index: int, model: str | None, arm: str, turn: str) -> str:
    """How reports name a crossing vehicle: its index, model and route ("0 Volvo XC90, S straight")."""
    return f"{index} {MODEL_NAMES.get(model or 'custom', model)}, {arm} {turn}"


class JunctionGeometry(Strict):
    arm_length: PositiveFloat = Field(250.0, description="arm length from its outer end to the centre [m]")
    lane_width: PositiveFloat = Field(3.5, description="[m]")
    ca_size: PositiveFloat = Field(7.0, description="side of the square conflicting area [m]")
    cz_radius: PositiveFloat = Field(150.0, description="distance to the CA under which vehicles cooperate [m]")
    vehicle_width: PositiveFloat = Field(2.0, description="paths closer than this inside the CA conflict [m]")

    @model_validator(mode="after")
    def _sizes(self):
        if self.cz_radius > self.arm_length - self.ca_size / 2:
            raise ValueError("cz_radius must fit on the arms (<= arm_length - ca_size/2)")
        if self.ca_size < 2 * self.lane_width:
            raise ValueError("ca_size must cover both lanes (>= 2 lane_width)")
        return self


class VehicleSpec(Strict):
    arm: Literal["N", "E", "S", "W"]
    turn: Literal["straight", "right", "left"]
    model: Literal["xc90", "s90", "fh16", "custom"] = "xc90"
    mass: PositiveFloat | None = Field(None, description="[kg] (default: the model's)")
    length: PositiveFloat | None = Field(None, description="[m]")
    a_min: float | None = Field(None, lt=0, description="[m/s^2]")
    a_max: PositiveFloat | None = Field(None, description="[m/s^2]")
    v_max: PositiveFloat | None = Field(None, description="[m/s]")
    v_des: PositiveFloat = Field(12.0, description="own cruise speed [m/s]")
    distance: float = Field(description="distance to the CA at t = 0 [m] (the seed's p_i(0))")


class RandomArrivals(Strict):
    vehicles: PositiveInt = Field(description="vehicles per run, spread over the four arms")
    headway: PositiveFloat = Field(3.0, description="least time between two arrivals on one arm [s]")
    spread: PositiveFloat = Field(20.0, description="arrival times at the CZ uniform over this window [s]")
    v_des: PositiveFloat = Field(12.0, description="[m/s]")
    truck_share: Prob = Field(0.2, description="fraction of FH16 trucks [-]")
    turns: list[Prob] = Field([0.6, 0.2, 0.2], min_length=3, max_length=3, description="straight, right, left")


class GuardSpec(Strict):
    """The stale-information guard (junction/guard.py, docs/junction.md)."""

    stop_gap: NonNeg = Field(1.0, description="stop line this far before the CA [m]")
    share: Annotated[float, Field(gt=0, le=1)] = Field(0.5, description="brake once stopping at the line needs "
                                                                       "this share of |a_min| [-]")


class ControlSpec(Strict):
    type: Literal["virtual-platoon", "uncoordinated"]
    alpha: Annotated[float, Field(gt=0, lt=1)] = Field(0.6, description="finite-time exponent alpha in (0, 1)")
    exponents: Literal["homogeneous", "seed"] = Field("homogeneous", description="see docs/junction.md")
    k_p: PositiveFloat = Field(1.0, description="[1/s^2]")
    k_v: PositiveFloat = Field(1.5, description="[1/s]")
    k_c: PositiveFloat = Field(0.5, description="cruise speed gain [1/s]")
    crossing_speed: PositiveFloat = Field(10.0, description="common speed v* of the virtual platoon [m/s]")
    margin: NonNeg = Field(4.0, description="between one vehicle clearing the CA and the next entering [m]")
    guard: GuardSpec | None = Field(None, description="stop before the CA on stale information about a "
                                                     "conflicting vehicle crossing first (docs/junction.md)")


class DetectionSpec(Strict):
    """Algorithm 1 of the Petrillo 2018 seed on the virtual platoon (docs/junction.md)."""

    enabled: bool = Field(True, description="members run the collaborative detection on each other's beacons")
    delta: PositiveFloat = Field(0.5, description="detection threshold delta on eps_ij [m] (seed: 0.5)")
    mitigation: bool = Field(True, description="count a member's beacons only once its link has engaged and "
                                               "until it is detected; the observer keeps its slot on the "
                                               "virtual leader (false: detect only)")
    sequential: bool = Field(True, description="flag the worst neighbour first and recompute the belief "
                                               "(beyond the seed; on by default here, see docs)")
    readmit_below: PositiveFloat | None = Field(None, description="re-admit a flagged vehicle whose eps stays "
                                                                  "below this [m] (beyond the seed)")
    readmit_after: PositiveFloat = Field(1.0, description="... for this long [s]")
    engage_after: NonNeg = Field(2.0, description="a link is tested once its eps has stayed <= delta this long "
                                                  "[s] (the seed's 'platoon engaged')")


class JunctionSimulation(TimeBlock):
    record_period: PositiveFloat = Field(0.05, description="recording period [s], a multiple of dt")


class JunctionScenario(ScenarioHeader):
    """Vehicles crossing an unsignalized junction as a virtual platoon (``kind = "junction"``)."""

    schema_version: Literal[1]
    kind: Literal["junction"]
    simulation: JunctionSimulation
    junction: JunctionGeometry = JunctionGeometry()
    network: BeaconNetworkSpec
    control: ControlSpec
    vehicles: list[VehicleSpec] = []
    arrivals: RandomArrivals | None = None
    attacks: list[Attack] = Field([], description="payload and channel attacks on the vehicles' beacons")
    detection: DetectionSpec | None = Field(None, description="collaborative detection and isolation "
                                                              "(default: none)")
    baseline: bool = Field(True, description="also run the uncoordinated baseline (delay, energy, conflicts)")
    animation: bool = Field(True, description="write a bird's-eye GIF of run 0")

    @model_validator(mode="after")
    def _who(self):
        if bool(self.vehicles) == (self.arrivals is not None):
            raise ValueError("give either [[vehicles]] or [arrivals]")
        if self.detection is not None and self.detection.enabled and self.control.type != "virtual-platoon":
            raise ValueError("detection needs control.type = \"virtual-platoon\" (there is no platoon to check)")
        from .physical import junction_problems

        problem = junction_problems(self, MODELS)
        if problem is not None:
            raise ValueError(problem)
        return self

