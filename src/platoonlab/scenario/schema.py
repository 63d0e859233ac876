"""Scenario files: the pydantic schema (TOML -> validated models).

Unknown keys are rejected everywhere, unions are discriminated on ``type``, and every
field states its unit. The builder (:mod:`platoonlab.scenario.build`) turns a validated
scenario into the plain arrays the engine runs on.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import (Discriminator, Field, NonNegativeFloat, PositiveFloat, PositiveInt, Tag, ValidationError,
                      create_model, model_validator)

from .header import NonNeg, Prob, ScenarioHeader, Strict, TimeBlock  # noqa: F401 (re-exported to the kinds)


# --------------------------------------------------------------------------- simulation
class Simulation(TimeBlock):
    integrator: Literal["zoh", "zoh-linear", "euler", "plexe-euler", "plexe-ballistic", "rk4"] = Field(
        "zoh", description="lag model: exact zero-order hold (vehicles stop, never reverse), zoh-linear (the same "
                           "without the stop: the linear model, speeds may turn negative), forward Euler (Yan 2020 "
                           "eqs. 9-10), or SUMO/PLEXE's lag + Euler/ballistic update; rk4: the nonlinear model "
                           "(platoon.dynamics)")
    engine: Literal["compiled", "numpy"] = Field(
        "compiled", description="the compiled tick (Numba), or the numpy reference loop; both give the same numbers")


# --------------------------------------------------------------------------- vehicles
PerVehicle = Union[float, list[float]]


class Initial(Strict):
    speed: NonNeg | None = Field(None, description="common initial speed [m/s] (default: the leader profile's at t=0)")
    position_error: list[float] | None = Field(
        None, description="per follower offset from the desired position [m] (positive = ahead)")
    speed_error: list[float] | None = Field(None, description="per follower offset from the initial speed [m/s]")
    acceleration: list[float] | None = Field(None, description="per follower initial acceleration [m/s^2] "
                                                               "(default 0)")


class LagDynamics(Strict):
    type: Literal["lag"] = Field(description="third-order lag model a' = (u - a) / T_i (docs/model.md)")


class NonlinearDynamics(Strict):
    """Yan et al. 2020 eqs. (1)-(7): engine, drag and rolling resistance, driven by the
    feedback-linearizing throttle (docs/dmpc.md). Needs simulation.integrator = "rk4"."""

    type: Literal["nonlinear"]
    mass: PerVehicle = Field(1500.0, description="m_i [kg], one value or a list leader first")
    area: PerVehicle = Field(2.2, description="frontal area A_i [m^2]")
    drag: PerVehicle = Field(0.35, description="air drag coefficient c_di [-]")
    rolling: PerVehicle = Field(0.01, description="rolling coefficient c_r [-]")
    mass_error: PerVehicle = Field(0.0, description="relative error of the mass estimate in the linearizing "
                                                    "throttle (7) [-], > -1")
    substeps: PositiveInt = Field(20, description="RK4 steps per simulation step")


Dynamics = Annotated[Union[LagDynamics, NonlinearDynamics], Field(discriminator="type")]


class Platoon(Strict):
    followers: int = Field(ge=1, le=2000, description="number of followers N (the platoon has N + 1 vehicles)")
    lag: PerVehicle = Field(0.5, description="engine lag T_i [s], one value or a list leader first")
    length: PerVehicle = Field(4.0, description="vehicle length [m], one value or a list leader first")
    u_min: PerVehicle = Field(-8.0, description="lowest acceleration command [m/s^2]")
    u_max: PerVehicle = Field(2.5, description="highest acceleration command [m/s^2]")
    initial: Initial = Initial()
    dynamics: Dynamics = Field(LagDynamics(type="lag"), description="vehicle model: lag (default) or nonlinear")

    @model_validator(mode="after")
    def _lists_match_size(self):
        n = self.followers + 1
        for name in ("lag", "length", "u_min", "u_max"):
            value = getattr(self, name)
            if isinstance(value, list) and len(value) != n:
                raise ValueError(f"{name}: needs {n} values (leader first), got {len(value)}")
        if isinstance(self.dynamics, NonlinearDynamics):
            for name in ("mass", "area", "drag", "rolling", "mass_error"):
                value = getattr(self.dynamics, name)
                values = value if isinstance(value, list) else [value]
                if isinstance(value, list) and len(value) != n:
                    raise ValueError(f"dynamics.{name}: needs {n} values (leader first), got {len(value)}")
                low, strict = (-1.0, True) if name == "mass_error" else (0.0, name in ("mass", "area"))
                if any(x <= low if strict else x < low for x in values):
                    raise ValueError(f"dynamics.{name}: must be {'>' if strict else '>='} {low:g}")
        for name in ("lag", "length"):
            value = getattr(self, name)
            if any(x <= 0 for x in (value if isinstance(value, list) else [value])):
                raise ValueError(f"{name}: must be > 0")
        for name in ("position_error", "speed_error", "acceleration"):
            value = getattr(self.initial, name)
            if value is not None and len(value) != self.followers:
                raise ValueError(f"initial.{name}: needs {self.followers} values (one per follower), got {len(value)}")
        return self


# --------------------------------------------------------------------------- leader
class LeaderBase(Strict):
    speed_gain: PositiveFloat = Field(1.0, description="speed-tracking gain k_v of the leader's command [1/s]")
    command: Literal["track-speed", "acceleration"] = Field(
        "track-speed", description="track-speed: u_0 = a_ref + k_v (v_ref - v_0); acceleration: u_0 = a_ref "
                                   "(SUMO's fixed-acceleration leader)")


class ConstantLeader(LeaderBase):
    type: Literal["constant"]
    speed: NonNeg = Field(description="[m/s]")


class TrapezoidLeader(LeaderBase):
    type: Literal["trapezoid"]
    v_initial: NonNeg = Field(description="speed before the manoeuvre [m/s]")
    v_cruise: NonNeg = Field(description="cruise speed [m/s]")
    v_final: NonNeg = Field(description="speed after the deceleration [m/s]")
    accel: PositiveFloat = Field(description="acceleration rate [m/s^2]")
    decel: PositiveFloat = Field(description="deceleration rate (positive) [m/s^2]")
    t_start: NonNeg = Field(description="start of the acceleration [s]")
    cruise_time: NonNeg = Field(description="time at cruise speed [s]")


class SinusoidLeader(LeaderBase):
    type: Literal["sinusoid"]
    mean: NonNeg = Field(100 / 3.6, description="mean speed [m/s] (PLEXE: 100 km/h)")
    amplitude: NonNeg = Field(10 / 3.6, description="speed amplitude [m/s] (PLEXE: 10 km/h)")
    frequency: PositiveFloat = Field(0.2, description="[Hz] (PLEXE: 0.2 Hz)")
    t_start: NonNeg = Field(0.0, description="[s]")
    t_brake: NonNeg | None = Field(None, description="from then on, brake at ``decel`` down to 0 [s] (default: never)")
    decel: PositiveFloat | None = Field(None, description="deceleration (positive) after t_brake [m/s^2]")

    @model_validator(mode="after")
    def _braking_pair(self):
        if (self.t_brake is None) != (self.decel is None):
            raise ValueError("t_brake and decel go together")
        return self


class BrakingLeader(LeaderBase):
    type: Literal["emergency-braking"]
    speed: PositiveFloat = Field(description="cruise speed before braking [m/s]")
    t_brake: NonNeg = Field(description="braking onset [s]")
    decel: PositiveFloat = Field(description="deceleration (positive) [m/s^2]")
    v_final: NonNeg = Field(0.0, description="speed at the end of braking [m/s]")


class TraceLeader(LeaderBase):
    type: Literal["trace"]
    file: str = Field(description="CSV with columns time [s], speed [m/s]; relative to the scenario file")


class WltcLeader(LeaderBase):
    type: Literal["wltc"]
    phases: list[Literal["low", "medium", "high", "extra_high"]] = Field(
        ["low", "medium", "high", "extra_high"], min_length=1,
        description="WLTC class 3b phases, concatenated in this order")


Leader = Annotated[Union[ConstantLeader, TrapezoidLeader, SinusoidLeader, BrakingLeader, TraceLeader, WltcLeader],
                   Field(discriminator="type")]


# --------------------------------------------------------------------------- spacing
class ConstantDistance(Strict):
    type: Literal["constant-distance"]
    distance: NonNeg = Field(description="desired bumper-to-bumper gap s0 [m]")


class ConstantHeadway(Strict):
    type: Literal["constant-headway"]
    standstill: NonNeg = Field(description="gap at standstill s0 [m]")
    headway: PositiveFloat = Field(description="time headway h [s]")


Spacing = Annotated[Union[ConstantDistance, ConstantHeadway], Field(discriminator="type")]


# --------------------------------------------------------------------------- topology
class Topology(Strict):
    type: Literal["lpf", "pf", "blf", "br", "custom"] = Field(
        description="lpf leader-predecessor-follower, pf predecessor-follower, "
                    "blf bidirectional-leader-follower, br broadcast, custom adjacency")
    weight: PositiveFloat = Field(1.0, description="alpha_ij of every link of a named topology [-]")
    matrix: list[list[float]] | None = Field(None, description="custom alpha[i][j] >= 0 (i receives from j), leader row 0")


# --------------------------------------------------------------------------- network
class ConstantLatency(Strict):
    type: Literal["constant"]
    value: NonNeg = Field(description="[s]")


class UniformLatency(Strict):
    type: Literal["uniform"]
    low: NonNeg = Field(description="[s]")
    high: NonNeg = Field(description="[s]")

    @model_validator(mode="after")
    def _ordered(self):
        if self.high < self.low:
            raise ValueError("high must be >= low")
        return self


class TraceLatency(Strict):
    type: Literal["trace"]
    file: str = Field(description="CSV with columns time [s], latency [s]")


Latency = Annotated[Union[ConstantLatency, UniformLatency, TraceLatency], Field(discriminator="type")]


# --------------------------------------------------------------------------- components
def component_params(kind: str, type_name: str, entry: str | None, params: dict):
    """The validated params of a component spec; ValueError("field: why") naming the spec's
    field that is wrong (the loader adds the spec's own path)."""
    from ..components import ComponentLoadError, resolve

    if type_name != "python" and entry is not None:
        raise ValueError('entry: only with type = "python"')
    try:
        cls = resolve(kind, type_name, entry)
    except ComponentLoadError as exc:
        where = "entry" if type_name == "python" and entry else "type"
        raise ValueError(f"{where}: {str(exc).removeprefix('entry: ')}") from None
    try:
        validated = cls.Params.model_validate(params)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(part) for part in err["loc"])
        message = "unknown key" if err["type"] == "extra_forbidden" else err["msg"]
        if "input" in err and not isinstance(err["input"], (dict, list)) and err["type"] != "extra_forbidden":
            message = f"{message} (got {err['input']!r})"
        raise ValueError(f"params{'.' + loc if loc else ''}: {message}") from None
    return validated


class ComponentSpec(Strict):
    """A component (docs/extending.md): a registered ``type``, or ``type = "python"`` with
    ``entry = "module:Class"``; ``params`` validated by the component's own schema. A
    subclass names the component kind (``_kind``)."""

    _kind: ClassVar[str]
    type: str = Field(description='a registered component of this kind, or "python" (with entry)')
    entry: str | None = Field(None, description='"module:Class" of the component (type = "python")')
    params: dict[str, Any] = Field({}, description="the component's parameters (its own schema)")

    @model_validator(mode="after")
    def _resolved(self):
        validated = component_params(self._kind, self.type, self.entry, self.params)
        object.__setattr__(self, "params", validated.model_dump(mode="python"))  # every default filled in
        return self


# --------------------------------------------------------------------------- losses
class NoLoss(Strict):
    type: Literal["none"]


class BernoulliLoss(Strict):
    type: Literal["bernoulli"]
    p: Prob = Field(description="loss probability of each beacon [-]")


class GilbertElliottLoss(Strict):
    type: Literal["gilbert-elliott"]
    p: Prob = Field(description="P(Good -> Bad) per beacon [-]")
    r: Prob = Field(description="P(Bad -> Good) per beacon [-]")
    loss_good: Prob = Field(0.0, description="loss probability in Good [-]")
    loss_bad: Prob = Field(1.0, description="loss probability in Bad [-]")


BuiltinLoss = Annotated[Union[NoLoss, BernoulliLoss, GilbertElliottLoss], Field(discriminator="type")]


class LossComponentSpec(ComponentSpec):
    """A loss component (components/loss.py): a LossModel."""

    _kind: ClassVar[str] = "loss"


_BUILTIN_LOSSES = {"none": "none", "bernoulli": "bernoulli", "gilbert-elliott": "gilbert-elliott"}


def _loss_tag(value) -> str | None:
    """Which member validates a loss table: a built-in's, or the component spec."""
    type_name = value.get("type") if isinstance(value, dict) else getattr(value, "type", None)
    if type_name is None:
        return None
    return _BUILTIN_LOSSES.get(type_name, "component") if isinstance(type_name, str) else "component"


Loss = Annotated[Union[Annotated[NoLoss, Tag("none")], Annotated[BernoulliLoss, Tag("bernoulli")],
                       Annotated[GilbertElliottLoss, Tag("gilbert-elliott")],
                       Annotated[LossComponentSpec, Tag("component")]], Discriminator(_loss_tag)]


class LinkRef(Strict):
    receiver: int = Field(ge=0, description="vehicle index i of the receiver")
    sender: int = Field(ge=0, description="vehicle index j of the sender")


class BeaconLinkOverride(LinkRef):
    latency: Latency | None = None
    loss: BuiltinLoss | None = None


class FreeSpacePathloss(Strict):
    type: Literal["free-space"]
    alpha: PositiveFloat = Field(2.0, description="path-loss exponent [-] (2: Friis)")


class TwoRayPathloss(Strict):
    type: Literal["two-ray"]
    epsilon_r: PositiveFloat = Field(1.02, description="relative permittivity of the ground [-] (Veins' default)")
    antenna_height: PositiveFloat = Field(1.895, description="height of every antenna [m]")


Pathloss = Annotated[Union[FreeSpacePathloss, TwoRayPathloss], Field(discriminator="type")]


#: Two numbers [a, b]: a list, as TOML gives it back (a strict tuple type refused the resolved
#: scenario.toml of every 802.11p built-in: the fading bands, the traffic span).
Pair = Annotated[list[float], Field(min_length=2, max_length=2)]


class NakagamiFading(Strict):
    type: Literal["nakagami"]
    m: PositiveFloat | list[Pair] = Field(
        [[0.0, 1.5], [80.0, 0.75]],
        description="shape m [-], or bands [[from_distance [m], m], ...] from 0 m, increasing (PLEXE: 1.5 below 80 m, "
                    "0.75 beyond)")

    @model_validator(mode="after")
    def _bands(self):
        if isinstance(self.m, list):
            starts = [a for a, _ in self.m]
            if not starts or starts[0] != 0.0 or any(b <= a for a, b in zip(starts, starts[1:])):
                raise ValueError("m bands must start at 0 m and increase")
            if any(m <= 0 for _, m in self.m):
                raise ValueError("m of every band must be > 0")
        return self


class NoFading(Strict):
    type: Literal["none"]


Fading = Annotated[Union[NakagamiFading, NoFading], Field(discriminator="type")]


class BackgroundSpec(Strict):
    x: float = Field(description="position along the road [m] (the platoon's coordinate; the leader starts at 0)")
    y: float = Field(0.0, description="lateral offset [m]")
    rate: PositiveFloat = Field(description="frames per second [1/s]")
    size: PositiveInt = Field(200, description="frame body [bytes]")


class Channel80211pSpec(Strict):
    """IEEE 802.11p beacons (docs/network.md); defaults as PLEXE/Veins and ns-3."""

    type: Literal["80211p"]
    level: Literal["analytical", "frame"] = Field(
        "analytical", description="analytical: per-link PDR(d) closed form + access delay; frame: the shared medium, "
                                  "CSMA/CA and interference (numpy engine)")
    tx_power_dbm: float = Field(20.0, description="transmit power [dBm]")
    frequency_ghz: PositiveFloat = Field(5.89, description="carrier [GHz]")
    pathloss: Pathloss = FreeSpacePathloss(type="free-space")
    fading: Fading = NakagamiFading(type="nakagami")
    sensitivity_dbm: float = Field(-94.0, description="weakest frame a receiver locks on [dBm]")
    noise_dbm: float = Field(-97.0, description="thermal noise in 10 MHz with a 7 dB noise figure [dBm]")
    snr_threshold_db: float = Field(4.0, description="SNR a frame needs (threshold model; preamble detection) [dB]")
    error_model: Literal["threshold", "nist"] = Field(
        "threshold", description="threshold: decoded iff SNR >= snr_threshold_db; nist: ns-3's OFDM chunk model")
    beacon_bytes: PositiveInt = Field(200, description="beacon frame body [bytes] (MAC header, LLC, FCS added: 36)")
    aifsn: PositiveInt = Field(2, description="AIFS = 32 us + aifsn x slot [-]")
    cw_min: PositiveInt = Field(15, description="contention window [slots]")
    slot: PositiveFloat = Field(13e-6, description="slot time [s]")
    cca_threshold_dbm: float = Field(-62.0, description="energy that makes the medium busy without a preamble [dBm]")
    background: list[BackgroundSpec] = Field([], description="transmitters outside the platoon")
    density: float = Field(0.0, ge=0.0, le=1000.0, description="background vehicles per km on the road section "
                                                               "traffic_span, each beaconing as the platoon "
                                                               "(network.period, beacon_bytes); frame level only "
                                                               "[1/km]")
    traffic_span: Pair = Field(
        [-1000.0, 2000.0], description="the road section [from, to] the background vehicles stand on [m]")

    @model_validator(mode="after")
    def _traffic(self):
        if self.density > 0 and self.level != "frame":
            raise ValueError('density: background vehicles need level = "frame" (the analytical level has no '
                             "interference)")
        if not self.traffic_span[0] < self.traffic_span[1]:
            raise ValueError("traffic_span: must be [from, to] with from < to")
        return self


class ChannelCv2xSpec(Strict):
    """C-V2X sidelink beacons, LTE-V2X Mode 4 or NR-V2X Mode 2 (docs/network.md, "C-V2X sidelink", "NR-V2X
    Mode 2"); defaults as Gonzalez-Martin et al., IEEE TVT 2019. The resource reservation interval is
    network.period."""

    type: Literal["cv2x"]
    mode: Literal["lte-mode4", "nr-mode2"] = Field(
        "lte-mode4", description="LTE-V2X Mode 4 (sensing-based semi-persistent scheduling, 3GPP TS 36.213 "
                                 "14.1.1.6) or NR-V2X Mode 2 (TS 38.214 8.1.4)")
    level: Literal["analytical", "event"] = Field(
        "analytical", description="analytical: per-link PDR(d) of the Gonzalez-Martin et al. model; event: "
                                  "semi-persistent scheduling slot by slot with background traffic at "
                                  "`density` (both engines; platoons only)")
    tx_power_dbm: float = Field(20.0, ge=-10.0, le=33.0, description="transmit power [dBm]")
    frequency_ghz: float = Field(5.91, gt=0.0, le=100.0, description="carrier [GHz]")
    pathloss: Literal["winner-b1", "highway", "free-space"] = Field(
        "winner-b1", description="WINNER+ B1 LOS, 3GPP TR 37.885 highway LOS, or free space [-]")
    shadowing_db: float = Field(3.0, gt=0.0, le=20.0, description="log-normal shadowing standard deviation [dB]")
    sensing_dbm: float = Field(-90.5, ge=-130.0, le=-30.0, description="weakest packet and SCI decoded [dBm]")
    noise_dbm: float = Field(-95.0, ge=-130.0, le=-60.0, description="thermal noise in 10 MHz, 9 dB noise figure "
                                                                     "[dBm]")
    subchannels: int | None = Field(
        None, ge=1, le=100, description="subchannels per slot; LTE: 4 (QPSK r 0.7 in 10 RBs, default) or 2 (QPSK "
                                        "r 0.5 in 12 RBs); NR: at most what the bandwidth holds (default: as many "
                                        "as it holds)")
    density: float = Field(100.0, gt=0.0, le=1000.0, description="vehicles per km sharing the channel around the "
                                                                 "platoon [1/km]")
    keep_probability: float = Field(0.0, ge=0.0, le=0.8, description="probability of keeping the resource when the "
                                                                     "reselection counter expires [-]")
    # NR-V2X Mode 2 only (network/cv2x/nr.py)
    scs_khz: Literal[15, 30, 60] | None = Field(None, description="NR: sub-carrier spacing [kHz] (slot 1, 0.5, "
                                                                   "0.25 ms; TS 38.211 4.2), default 30")
    bandwidth_mhz: Literal[10, 20, 40] | None = Field(None, description="NR: channel bandwidth [MHz], default 10")
    subchannel_prbs: Literal[10, 12] | None = Field(None, description="NR: PRBs per sub-channel (sl-SubchannelSize; "
                                                                       "the packet's BLER curve: LTE's of as many "
                                                                       "RBs), default 10")
    t1: int | None = Field(None, ge=1, le=9, description="NR: selection window start T1 [slots], at most T_proc,1 "
                                                         "(3, 5, 9 at 15, 30, 60 kHz), default 1")
    t2: float | None = Field(None, gt=0.0, le=1.0, description="NR: selection window end T2 [s], at most the "
                                                               "reservation period (default: it)")
    candidate_share: Literal[0.2, 0.35, 0.5] | None = Field(
        None, description="NR: share X of the window's resources left after exclusion (sl-xPercentage), default 0.2")

    @model_validator(mode="after")
    def _mode_fields(self):
        nr_only = ("scs_khz", "bandwidth_mhz", "subchannel_prbs", "t1", "t2", "candidate_share")
        if self.mode == "lte-mode4":
            for name in nr_only:
                if getattr(self, name) is not None:
                    raise ValueError(f'{name}: only for mode = "nr-mode2"')
            if self.subchannels not in (None, 2, 4):
                raise ValueError("subchannels: Input should be 2 or 4 (LTE-V2X Mode 4)")
        return self


class ChannelCellularSpec(Strict):
    """4G/5G beacons through the base station, analytical level (docs/network.md, "Cellular Uu");
    defaults LTE FDD's. 5G NR: tti the slot, grant_delay / k2 / harq_rtt in its slots."""

    type: Literal["cellular-uu"]
    level: Literal["analytical"] = Field("analytical", description="end-to-end latency law and HARQ delivery")
    sr_period: float = Field(0.01, gt=0.0, le=0.08, description="scheduling-request period [s]")
    grant_delay: float = Field(0.004, ge=0.0, le=0.1, description="scheduling request to uplink grant [s]")
    k2: float = Field(0.004, ge=0.0, le=0.1, description="uplink grant to PUSCH [s]")
    tti: float = Field(0.001, gt=0.0, le=0.01, description="transmission time interval (slot) [s]")
    harq_rtt: float = Field(0.008, ge=0.0, le=0.1, description="a HARQ retransmission's extra delay [s]")
    bler: float = Field(0.1, ge=0.0, lt=1.0, description="uplink block error rate per transmission [-]")
    dl_bler: float = Field(0.1, ge=0.0, lt=1.0, description="downlink block error rate per transmission [-]")
    max_transmissions: int = Field(4, ge=1, le=32, description="HARQ transmissions at most [-]")
    core_latency: float = Field(0.01, ge=0.0, le=1.0, description="base station to core and back [s]")
    service: float = Field(0.001, ge=0.0, le=0.1, description="mean service time of the core's queue [s]")
    load: float = Field(0.5, ge=0.0, lt=1.0, description="utilization of the core's queue [-]")
    trace: str | None = Field(None, description="CSV of measured end-to-end latencies (t [s], latency [s]): "
                                                "their empirical law replaces the model's")


Channel = Annotated[Union[Channel80211pSpec, ChannelCv2xSpec, ChannelCellularSpec], Field(discriminator="type")]


class BeaconNetworkSpec(Strict):
    type: Literal["beacon"]
    period: PositiveFloat = Field(0.1, description="beacon period [s], a multiple of dt")
    phase: Literal["aligned", "staggered"] | list[NonNeg] = Field(
        "staggered", description="sender offsets: aligned (all 0), staggered (vehicle j at j*dt mod period), "
                                 "or a list [s] leader first")
    latency: Latency = ConstantLatency(type="constant", value=0.0)
    loss: Loss = NoLoss(type="none")
    links: list[BeaconLinkOverride] = Field([], description="per-link latency/loss overrides")
    channel: Channel | None = Field(None, description="an 802.11p, C-V2X or 4G/5G Uu channel instead of latency and "
                                                       "loss")

    @model_validator(mode="after")
    def _one_channel(self):
        if self.channel is not None:
            # Only non-default values conflict (a resolved scenario.toml spells the defaults out).
            given = [name for name, default in (("latency", ConstantLatency(type="constant", value=0.0)),
                                                ("loss", NoLoss(type="none")), ("links", []))
                     if getattr(self, name) != default]
            if given:
                raise ValueError(f"network.channel ({self.channel.type}) decides loss and latency: "
                                 f"remove {', '.join(given)}")
        return self


class ConstantDelaySpec(Strict):
    type: Literal["constant"]
    value: NonNeg = Field(description="tau [s]")


class SinusoidDelaySpec(Strict):
    type: Literal["sinusoid"]
    mean: NonNeg = Field(description="[s]")
    amplitude: NonNeg = Field(description="[s], at most mean")
    omega: PositiveFloat = Field(1.0, description="[rad/s]")
    phase: float = Field(0.0, description="[rad]")

    @model_validator(mode="after")
    def _positive(self):
        if self.amplitude > self.mean:
            raise ValueError("amplitude must be <= mean so that tau(t) >= 0")
        return self


class SawtoothDelaySpec(Strict):
    type: Literal["sawtooth"]
    low: NonNeg = Field(0.0, description="tau right after a refresh [s] (the latency)")
    high: PositiveFloat = Field(description="tau just before a refresh [s]: tau rises at 1 s/s from low to high")

    @model_validator(mode="after")
    def _ordered(self):
        if self.high <= self.low:
            raise ValueError("high must be > low")
        return self


class RandomWalkDelaySpec(Strict):
    type: Literal["random-walk"]
    initial: NonNeg = Field(description="tau(0) [s]")
    step: NonNeg = Field(description="largest change per time step [s]")
    bound: NonNeg = Field(description="upper bound tau* [s]")


class TraceDelaySpec(Strict):
    type: Literal["trace"]
    file: str = Field(description="CSV with columns time [s], delay [s]")


class StopAndWaitDelaySpec(Strict):
    type: Literal["stop-and-wait"]
    latency: list[NonNeg] = Field(min_length=1, description="latency of successive samples [s], repeated "
                                                            "(Yan 2020's delay sequence (34))")
    interval: PositiveFloat = Field(description="from a delivery to the next sample [s] (the DMPC period T "
                                                "gives Yan 2020's rounds)")


Delay = Annotated[Union[ConstantDelaySpec, SinusoidDelaySpec, SawtoothDelaySpec, RandomWalkDelaySpec, TraceDelaySpec,
                        StopAndWaitDelaySpec], Field(discriminator="type")]


class PrescribedLinkOverride(LinkRef):
    delay: Delay


class PrescribedNetworkSpec(Strict):
    type: Literal["prescribed"]
    delay: Delay = Field(description="tau_ij(t) of every link")
    links: list[PrescribedLinkOverride] = Field([], description="per-link delay overrides")


Network = Annotated[Union[BeaconNetworkSpec, PrescribedNetworkSpec], Field(discriminator="type")]


# --------------------------------------------------------------------------- safety
class SafetySpec(Strict):
    """The safety envelope (control/envelope.py, docs/safety.md): a cap on every follower's command."""

    envelope: Literal["none", "stopping-distance"] = Field(
        "stopping-distance", description="none, or stopping-distance: each follower can always stop behind "
                                         "its predecessor braking at its worst")
    standstill: NonNeg = Field(1.0, description="gap kept at the stop [m]")
    gain: PositiveFloat = Field(10.0, description="k: the cap -b_i + k m starts (b_i + u_max_i) / k ahead of "
                                                  "margin m = 0 [1/s^2]")
    predecessor_decel: PositiveFloat | None = Field(
        None, description="worst-case deceleration of every vehicle ahead [m/s^2] (default: its -u_min)")


# --------------------------------------------------------------------------- controller
Gains = Annotated[list[float], Field(min_length=3, max_length=3)]


class ControllerLinkOverride(LinkRef):
    gains: Gains | None = None
    zeta: Gains | None = None


class AdaptiveSyncSpec(Strict):
    type: Literal["adaptive-sync", "linear-consensus"] = Field(
        description="adaptive gains (seed's protocol) or the same law with fixed gains")
    gains: Gains = Field(description="initial (rho [1/s^2], beta [1/s], gamma [-]) of every link")
    zeta: Gains = Field([0.0, 0.0, 0.0], description="adaptation rates zeta_1..3 (adaptive-sync only)")
    links: list[ControllerLinkOverride] = Field([], description="per-link gain overrides")


class FallbackSpec(Strict):
    kind: Literal["none", "acc", "hold", "acc-ramp"] = Field(
        "none", description="when a link read by the controller is older than max_age: none (use it), "
                            "acc (ACC on the radar), hold (keep the last command), acc-ramp (ACC on a time "
                            "gap ramped from the current gap's to acc_headway, a gentle rejoin; docs/plexe.md)")
    max_age: PositiveFloat = Field(0.5, description="information age that triggers the fallback [s]")
    rate: PositiveFloat = Field(0.1, description="acc-ramp: growth of the time gap while stale [s/s]")
    rejoin_rate: PositiveFloat = Field(0.05, description="acc-ramp: its shrinking once fresh again [s/s]")


def _plexe_fields() -> dict:
    from ..control.plexe import PARAMETER_DEFAULTS

    return {name: (PerVehicle | None, Field(None, description=f"{meaning} [{unit}], default {default:g} "
                                                                 "(SUMO CC); one value or a list leader first"))
            for name, (default, unit, meaning) in PARAMETER_DEFAULTS.items()}


PlexeParams = create_model("PlexeParams", __base__=Strict, **_plexe_fields())


class PlexeSpec(PlexeParams):
    """A PLEXE controller of SUMO's CC model; every parameter optional (SUMO's default)."""

    type: Literal["acc", "cacc", "ploeg", "flatbed", "consensus"] = Field(description="PLEXE controller")
    fallback: FallbackSpec = FallbackSpec()


class PredictiveSpec(Strict):
    """The predictive detector's settings (docs/attacks.md, "Predictive detection")."""

    command_change: NonNegativeFloat = Field(0.8, description="D0: how far an honest command moves between "
                                                                "two beacons [m/s^2]")
    command_rate: NonNegativeFloat = Field(3.5, description="J: ... plus this per second of gap [m/s^3]")
    position_tolerance: PositiveFloat = Field(0.1, description="tol_r: localisation noise bound [m]")
    speed_tolerance: PositiveFloat = Field(0.05, description="tol_v [m/s]")
    acceleration_tolerance: PositiveFloat = Field(0.1, description="tol_a [m/s^2]")
    readmit_score: float = Field(0.5, gt=0.0, lt=1.0, description="re-admit a flagged vehicle whose score "
                                                                 "stays below this [-] ...")
    readmit_after: PositiveFloat = Field(2.0, description="... for this long [s]")


class ResilientSpec(Strict):
    """Petrillo 2018 seed: resilient consensus with collaborative detection (Algorithm 1)."""

    type: Literal["resilient-consensus"]
    detector: Literal["seed", "predictive"] = Field(
        "seed", description='"seed": Algorithm 1 as printed (delta, sequential, readmit_*); "predictive": '
                            "each neighbour's beacons checked against its own last beacon ([controller.predictive])")
    predictive: PredictiveSpec = PredictiveSpec()
    b: PerVehicle = Field(description="speed gain b [1/s], one value or a list leader first")
    k: PositiveFloat = Field(description="consensus gain k_ij of every link [1/s^2]")
    delta: PositiveFloat = Field(0.5, description="detection threshold delta [m] (seed: 0.5)")
    mitigation: bool = Field(True, description="discard detected vehicles' information (false: detect only)")
    sequential: bool = Field(False, description="flag the worst neighbour first and recompute the belief "
                                                "(beyond the seed)")
    readmit_below: PositiveFloat | None = Field(None, description="re-admit a flagged vehicle whose eps stays "
                                                                  "below this [m] (beyond the seed)")
    readmit_after: PositiveFloat = Field(1.0, description="... for this long [s]")

    @model_validator(mode="after")
    def _one_detector(self):
        # Only values that differ from the defaults: a resolved scenario.toml holds every field.
        fields = type(self).model_fields
        seed_only = [name for name in ("sequential", "readmit_below", "readmit_after")
                     if getattr(self, name) != fields[name].default]  # delta: kept for the ROC
        if self.detector == "predictive" and seed_only:
            raise ValueError(f"{', '.join(seed_only)}: Algorithm 1's settings, not the predictive "
                             "detector's (set [controller.predictive] instead)")
        if self.detector == "seed" and self.predictive != PredictiveSpec():
            raise ValueError('[controller.predictive] needs detector = "predictive"')
        return self


DmpcWeight = Union[PositiveFloat, Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]]


class DmpcWeights(Strict):
    Q: DmpcWeight = Field(description="Q_i of the cost (22): a multiple of I, or its diagonal (p, v, a)")
    R: PositiveFloat = Field(description="R_i of the cost (22)")
    M: DmpcWeight = Field(description="M_i: weight of the own assumed trajectory in (22)")
    N: DmpcWeight = Field(description="N_i: weight of the neighbours' assumed trajectories in (22)")


class DmpcTolerances(Strict):
    position: PositiveFloat = Field(0.05, description="[m]")
    speed: PositiveFloat = Field(0.05, description="[m/s]")
    acceleration: PositiveFloat = Field(0.05, description="[m/s^2]")


class DmpcSpec(Strict):
    """Distributed MPC of Yan et al. 2020 (docs/dmpc.md): Problem 1 every period T, the
    assumed trajectories (23) over the beacon network, the waiting mechanism of Algorithm 1.
    The input bounds are platoon.u_min / u_max; a_ij is the topology's link weight."""

    type: Literal["dmpc"]
    period: PositiveFloat = Field(description="sampling period T of the optimization [s], a multiple of "
                                              "simulation.dt; the command is held in between")
    horizon: Annotated[int, Field(ge=2)] = Field(description="prediction horizon N [periods T]")
    weights: DmpcWeights
    eps: Union[PositiveFloat, Literal["auto"], list[PositiveFloat]] = Field(
        "auto", description="terminal set radius eps_i: one, one per follower, or auto (Lemma 1's largest)")
    speed: Pair = Field([0.0, 8.0], description="[v_min, v_max] [m/s] (21e)")
    accel: Pair = Field([-6.0, 6.0], description="[a_min, a_max] [m/s^2] (21e)")
    jerk: Pair = Field([-3.0, 3.0], description="[Delta a_min, Delta a_max] (21e): per sample [m/s^2], or "
                                                "[m/s^3] with jerk_per_step = false")
    jerk_per_step: bool = Field(True, description="jerk bound on a(k+1) - a(k) (the paper's reading) or on "
                                                  "(a(k+1) - a(k)) / T")
    solver: Literal["fast", "cvxpy"] = Field("fast", description="fast: condensed QP on DAQP; cvxpy: the "
                                                                 "reference (both need the [mpc] extra)")
    convergence: DmpcTolerances = Field(DmpcTolerances(), description="error tolerances of the convergence "
                                                                      "times in the DMPC metrics")

    @model_validator(mode="after")
    def _ordered(self):
        for name in ("speed", "accel", "jerk"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name}: needs lower < upper")
        return self


class ComponentControllerSpec(ComponentSpec):
    """A controller component: a KernelController."""

    _kind: ClassVar[str] = "controller"


_BUILTIN_CONTROLLERS = {"adaptive-sync": "adaptive", "linear-consensus": "adaptive", "acc": "plexe",
                        "cacc": "plexe", "ploeg": "plexe", "flatbed": "plexe", "consensus": "plexe",
                        "resilient-consensus": "resilient", "dmpc": "dmpc"}


def _controller_tag(value) -> str | None:
    """Which member validates a controller table: a built-in's, or the component spec."""
    type_name = value.get("type") if isinstance(value, dict) else getattr(value, "type", None)
    if type_name is None:
        return None
    if not isinstance(type_name, str):  # the component spec says what a type must be
        return "component"
    return _BUILTIN_CONTROLLERS.get(type_name, "component")


Controller = Annotated[Union[Annotated[AdaptiveSyncSpec, Tag("adaptive")], Annotated[PlexeSpec, Tag("plexe")],
                             Annotated[ResilientSpec, Tag("resilient")], Annotated[DmpcSpec, Tag("dmpc")],
                             Annotated[ComponentControllerSpec, Tag("component")]],
                       Discriminator(_controller_tag)]


# --------------------------------------------------------------------------- disturbances
class DisturbanceBase(Strict):
    vehicles: list[int] = Field(min_length=1, description="vehicle indices it acts on")


class SinusoidDisturbanceSpec(DisturbanceBase):
    type: Literal["sinusoid"]
    amplitude: float | list[float] = Field(description="A_i (one, or one per listed vehicle)")
    omega: PositiveFloat = Field(1.0, description="[rad/s]")
    phase: float = Field(0.0, description="[rad]")
    t_start: NonNeg = Field(0.0, description="[s]")


class StepDisturbanceSpec(DisturbanceBase):
    type: Literal["step"]
    value: float
    t_start: NonNeg = 0.0
    t_end: float | None = None


class ConstantDisturbanceSpec(DisturbanceBase):
    type: Literal["constant"]
    value: float


class TraceDisturbanceSpec(DisturbanceBase):
    type: Literal["trace"]
    file: str = Field(description="CSV with columns time [s], value")


Disturbance = Annotated[Union[SinusoidDisturbanceSpec, StepDisturbanceSpec, ConstantDisturbanceSpec,
                              TraceDisturbanceSpec], Field(discriminator="type")]


# --------------------------------------------------------------------------- attacks
Targets = Union[Literal["all"], Annotated[list[int], Field(min_length=1)]]


class AttackBase(Strict):
    start: NonNeg = Field(0.0, description="attack start [s]")
    stop: float | None = Field(None, description="attack end [s] (default: never)")
    period: PositiveFloat | None = Field(None, description="repeat every period [s] (with duration)")
    duration: PositiveFloat | None = Field(None, description="active time in each period [s]")

    @model_validator(mode="after")
    def _windows(self):
        if (self.period is None) != (self.duration is None):
            raise ValueError("period and duration go together")
        if self.stop is not None and self.stop <= self.start:
            raise ValueError("stop must be after start")
        return self


class FalsificationSpec(AttackBase):
    type: Literal["falsification"]
    targets: Targets = Field(description="senders whose beacons are falsified (vehicle indices, or all followers)")
    field: Literal["position", "speed", "acceleration", "control"] = "position"
    offset: float = Field(0.0, description="added to the field (seed: +5 m on the position) [field unit]")
    ramp: float = Field(0.0, description="added per second since the start [field unit/s]")
    noise_std: NonNeg = Field(0.0, description="Gaussian noise on each received copy [field unit]")


class ReplaySpec(AttackBase):
    type: Literal["replay"]
    targets: Targets
    lag: PositiveFloat = Field(description="the beacons replay the target's state this long before [s]")


class SpoofingSpec(AttackBase):
    type: Literal["spoofing"]
    targets: Targets = Field(description="vehicles whose actuator is hijacked")
    offset: float = Field(description="added to the acceleration command (seed: +3.5) [m/s^2]")


class DosSpec(AttackBase):
    type: Literal["dos"]
    targets: Targets = Field(description="receivers flooded (they get only a fraction of the beacons)")
    delivery: Annotated[float, Field(ge=0, le=1)] = Field(description="fraction still received (seed: 0.7) [-]")


class BurstSpec(AttackBase):
    type: Literal["burst"]
    low: Prob = Field(0.4, description="lowest loss rate [-]")
    high: Prob = Field(0.6, description="highest loss rate [-]")
    hold: PositiveFloat = Field(1.0, description="a drawn loss rate holds this long [s]")


class DelayInjectionSpec(AttackBase):
    type: Literal["delay-injection"]
    targets: Targets = Field(description="receivers whose beacons are held back")
    extra: PositiveFloat = Field(description="extra delay [s]")


Attack = Annotated[Union[FalsificationSpec, ReplaySpec, SpoofingSpec, DosSpec, BurstSpec, DelayInjectionSpec],
                   Field(discriminator="type")]


# --------------------------------------------------------------------------- backend
class NativeBackendSpec(Strict):
    type: Literal["native"]


class SumoBackendSpec(Strict):
    type: Literal["sumo"]
    net: str | None = Field(None, description="a SUMO .net.xml (relative to the scenario file); "
                                              "default: a generated straight one-lane road")
    route: list[str] = Field([], description="edge ids of the platoon's route on that network")
    depart_offset: NonNeg | None = Field(None, description="lane position of the leader at t = 0 on the "
                                                           "route's first edge [m]")


Backend = Annotated[Union[NativeBackendSpec, SumoBackendSpec], Field(discriminator="type")]


# --------------------------------------------------------------------------- sensors
class SensorsSpec(Strict):
    radar_gap_std: NonNeg = Field(0.0, description="Gaussian noise on the radar gap [m]")
    radar_speed_std: NonNeg = Field(0.0, description="Gaussian noise on the radar relative speed [m/s]")


# --------------------------------------------------------------------------- metrics
class MetricComponentSpec(ComponentSpec):
    """A metric component: a Metric, one value per run."""

    _kind: ClassVar[str] = "metric"


class MetricsSpec(Strict):
    extra: list[MetricComponentSpec] = Field([], description="metric components: one value per run each, "
                                                             "in metrics.json under extra")
    settling_band: PositiveFloat = Field(0.1, description="|spacing error| band for the settling time [m]")
    string_amplification_floor: PositiveFloat = Field(
        0.01, description="smallest predecessor peak spacing error a string amplification ratio is computed "
                          "from; below it the ratio is n/a [m] (docs/model.md)")


# --------------------------------------------------------------------------- scenario
class Scenario(ScenarioHeader):
    """A platoon behind a leader (``kind = "platoon"``, the default)."""

    schema_version: Literal[1] = Field(description="version of this schema")
    kind: Literal["platoon"] = Field("platoon", description="platoon (this schema)")
    simulation: Simulation
    platoon: Platoon
    leader: Leader
    spacing: Spacing | None = Field(None, description="spacing policy (adaptive-sync / linear-consensus); "
                                                    "the PLEXE controllers define their own")
    topology: Topology
    network: Network
    controller: Controller
    disturbances: list[Disturbance] = []
    attacks: list[Attack] = Field([], description="cyber-attacks on payloads, channel or actuators")
    backend: Backend = Field(NativeBackendSpec(type="native"),
                             description="who moves the vehicles: platoonlab (native) or SUMO (co-simulation)")
    sensors: SensorsSpec = SensorsSpec()
    metrics: MetricsSpec = MetricsSpec()
    safety: SafetySpec | None = Field(None, description="a safety stage after the controller (docs/safety.md)")

    @model_validator(mode="after")
    def _physical(self):
        from .physical import platoon_problems

        problem = platoon_problems(self)
        if problem is not None:
            raise ValueError(problem)
        return self
