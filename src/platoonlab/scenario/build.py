"""Turn a validated scenario into the engine's :class:`~platoonlab.core.model.Model`.

Checks that need more than one field (links that exist, periods on the step grid,
reachability of the leader, data files) happen here and raise InputError naming the field.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..control import plexe
from ..control.adaptive_sync import AdaptiveSync
from ..control.sensors import RadarNoise
from ..control.spacing import SpacingPolicy
from ..core.errors import InputError
from ..core.model import Model, PrescribedConfig
from ..core.series import read_series
from ..core.timegrid import TimeGrid, to_steps
from ..network import prescribed as pd
from ..network.beacons import BeaconConfig
from ..network.channel import LatencyTrace, LinkChannelParams
from ..network.topology import Links, adjacency
from ..vehicles import disturbances as dist
from ..vehicles import profiles
from ..vehicles.dynamics import VehicleParams
from . import schema as S
from .load import LoadedScenario


# Limits that turn absurd inputs into a clear error instead of an exhausted machine.
MAX_RECORDING_BYTES = 16 * 2**30


def build_model(loaded: LoadedScenario) -> Model:
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # absurd sizes are refused below, not warned about
            model = _build(loaded.scenario, loaded.base_dir)
        _check_sizes(model)
        return model
    except InputError as exc:
        raise exc.located(source=loaded.source) from None


def _check_sizes(model: Model) -> None:
    """Refuse runs that cannot fit: step count, delay buffers and recorded arrays."""
    grid = model.grid
    if isinstance(model.network, BeaconConfig):
        longest, field = model.network.channel.max_latency, "network.latency"

    else:
        # A law tabulated on the grid (stop-and-wait) is judged by the ages it reaches in this run.
        bounds = [float(law.table(grid.n_steps + 1, grid.dt).max()) if hasattr(law, "table") else
                  getattr(law, "bound", 0.0) for law in model.network.laws]
        longest, field = max(bounds, default=0.0), "network.delay"
    if longest > grid.n_steps * grid.dt:
        raise InputError(f"a delay of {longest:g} s is longer than the whole run "
                         f"({grid.n_steps * grid.dt:g} s)", field=field)
    n_rec = grid.n_steps // grid.record_every + 1
    need = n_rec * (model.vehicles.n * 4 + model.links.size * 4) * 8  # one run (runs are simulated in chunks)
    if need > MAX_RECORDING_BYTES:
        raise InputError(f"recording one run would need {need / 2**30:.1f} GiB (limit "
                         f"{MAX_RECORDING_BYTES / 2**30:.0f}); raise simulation.record_period",
                         field="simulation.record_period")


def _build(sc: S.Scenario, base: Path) -> Model:
    grid = TimeGrid.build(sc.simulation.dt, sc.simulation.duration, sc.simulation.record_period)
    time = grid.time
    n = sc.platoon.followers + 1
    vehicles = VehicleParams(
        lag=_per_vehicle(sc.platoon.lag, n),
        length=_per_vehicle(sc.platoon.length, n),
        u_min=_per_vehicle(sc.platoon.u_min, n),
        u_max=_per_vehicle(sc.platoon.u_max, n),
        body=_body(sc.platoon.dynamics, n),
    )
    if np.any(vehicles.u_min >= vehicles.u_max):
        raise InputError("u_min must be below u_max for every vehicle", field="platoon.u_min")
    if (vehicles.body is not None) != (sc.simulation.integrator == "rk4"):
        raise InputError("the nonlinear model (platoon.dynamics) is integrated by rk4, and rk4 integrates only it",
                         field="simulation.integrator")

    profile = _leader_profile(sc.leader, base)
    v_ref, a_ref = profile.reference(time)
    try:
        alpha = adjacency(sc.topology.type, n, sc.topology.weight, sc.topology.matrix)
    except InputError as exc:
        if sc.topology.type == "custom" and exc.field == "topology":
            raise InputError(exc.message, field="topology.matrix") from None  # the matrix is what is wrong
        raise
    links = Links.from_adjacency(alpha)

    controller, desired_gap = _controller(sc, links, vehicles, grid.dt)

    initial = np.zeros((3, n))
    speed0 = v_ref[0] if sc.platoon.initial.speed is None else sc.platoon.initial.speed
    initial[0] = formation(vehicles.length, desired_gap(np.full(n - 1, speed0)))
    initial[1] = speed0
    if sc.platoon.initial.position_error is not None:
        initial[0, 1:] += np.asarray(sc.platoon.initial.position_error)
    if sc.platoon.initial.speed_error is not None:
        initial[1, 1:] += np.asarray(sc.platoon.initial.speed_error)
    if np.any(initial[1] < 0):
        raise InputError("initial speeds must be >= 0", field="platoon.initial.speed_error")
    if sc.platoon.initial.acceleration is not None:
        initial[2, 1:] = np.asarray(sc.platoon.initial.acceleration)
    if not np.isfinite(initial).all():
        raise InputError("the initial formation overflows (positions not finite): lengths, gaps or offsets too large",
                         field="platoon")

    if isinstance(sc.network, S.BeaconNetworkSpec):
        network = beacon_network(sc.network, links, grid, base)
    else:
        network = PrescribedConfig(laws=_prescribed_laws(sc.network, links, base))
    attacks = attack_models(sc.attacks, n, grid)
    leader_gain = 0.0 if sc.leader.command == "acceleration" else sc.leader.speed_gain
    if controller is None:
        from .dmpc import build_dmpc

        controller = build_dmpc(sc.controller, sc, links, vehicles, grid, v_ref, a_ref, leader_gain, network, attacks,
                                sc.simulation.integrator)

    return Model(
        grid=grid, vehicles=vehicles, integrator=sc.simulation.integrator, engine=sc.simulation.engine,
        initial=initial,
        leader_speed=v_ref, leader_accel=a_ref,
        leader_gain=leader_gain,
        disturbance=_disturbances(sc.disturbances, n, time, base),
        links=links, network=network, controller=controller, desired_gap=desired_gap,
        radar_noise=RadarNoise(sc.sensors.radar_gap_std, sc.sensors.radar_speed_std),
        attacks=attacks, envelope=_envelope(sc.safety, vehicles, grid.dt),
    )


def _envelope(spec: S.SafetySpec | None, vehicles: VehicleParams, dt: float):
    """The safety stage of ``[safety]`` (control/envelope.py), or None."""
    if spec is None or spec.envelope == "none":
        return None
    from ..control.envelope import Envelope

    decel = -vehicles.u_min
    if np.any(decel <= 0):
        raise InputError("the envelope needs every vehicle able to brake (u_min < 0)", field="platoon.u_min")
    ahead = np.concatenate([[np.inf], decel[:-1]]) if spec.predecessor_decel is None else \
        np.full(vehicles.n, spec.predecessor_decel)
    return Envelope(standstill=spec.standstill, gain=spec.gain, lag=vehicles.lag, decel=decel, ahead_decel=ahead,
                    length=vehicles.length, dt=dt)


def _controller(sc: S.Scenario, links: Links, vehicles: VehicleParams, dt: float):
    """(controller, desired gap of followers at their speeds) of the scenario's controller
    spec; the DMPC's controller is None here (built once the network and attacks are known)."""
    spec = sc.controller
    build, spacing_use = _CONTROLLERS[type(spec)]
    if spacing_use == "component":
        spacing_use = "needs" if build_component_class(spec).uses_spacing else "own"
    if spacing_use == "own" and sc.spacing is not None:
        raise InputError(f"the {spec.type} controller defines its own spacing; remove [spacing]", field="spacing")
    if spacing_use != "own" and sc.spacing is None:
        why = " (constant-distance: the paper's d_0)" if spacing_use == "dmpc" else ""
        raise InputError(f"required by the {spec.type} controller{why}", field="spacing")
    spacing = None if sc.spacing is None else _spacing(sc.spacing)
    controller = build(spec, links, vehicles, dt, spacing)
    if controller is None:  # the DMPC
        return None, spacing.desired_gap
    return controller, controller.desired_gap if spacing_use == "own" else spacing.desired_gap


def build_component_class(spec: S.ComponentControllerSpec):
    from ..components import resolve

    return resolve("controller", spec.type, spec.entry)


def _component_controller(spec: S.ComponentControllerSpec, links: Links, vehicles: VehicleParams, dt: float,
                          spacing: SpacingPolicy | None):
    """A controller component (components/controller.py), from its validated params."""
    from ..components import ControllerContext

    cls = build_component_class(spec)
    E = links.size
    d_const, d_speed = spacing.link_terms(links, vehicles.length) if spacing is not None else (np.zeros(E),
                                                                                                 np.zeros(E))
    context = ControllerContext(links=links, vehicles=vehicles, dt=dt, d_const=d_const, d_speed=d_speed,
                                spacing=spacing)
    try:
        return cls(cls.Params.model_validate(spec.params), context)
    except ValueError as exc:  # the component refuses this platoon (a missing link ...)
        raise InputError(str(exc), field="controller") from None


def _body(spec, n: int):
    """The nonlinear model's parameters (Yan 2020 eqs. 1-7), or None for the lag model."""
    if not isinstance(spec, S.NonlinearDynamics):
        return None
    from ..vehicles.nonlinear import BodyParams

    return BodyParams(mass=_per_vehicle(spec.mass, n), area=_per_vehicle(spec.area, n), drag=_per_vehicle(spec.drag, n),
                      rolling=_per_vehicle(spec.rolling, n), mass_error=_per_vehicle(spec.mass_error, n),
                      substeps=spec.substeps)


def _per_vehicle(value, n: int) -> np.ndarray:
    return np.asarray(value if isinstance(value, list) else [value] * n, dtype=float)


def _leader_profile(spec, base: Path):
    if isinstance(spec, S.ConstantLeader):
        return profiles.ConstantSpeed(spec.speed)
    if isinstance(spec, S.TrapezoidLeader):
        return profiles.Trapezoid(spec.v_initial, spec.v_cruise, spec.v_final, spec.accel, spec.decel,
                                  spec.t_start, spec.cruise_time)
    if isinstance(spec, S.SinusoidLeader):
        if spec.t_brake is not None:
            return profiles.Sinusoid(spec.mean, spec.amplitude, spec.frequency, spec.t_start, spec.t_brake, spec.decel)
        return profiles.Sinusoid(spec.mean, spec.amplitude, spec.frequency, spec.t_start)
    if isinstance(spec, S.BrakingLeader):
        if spec.v_final > spec.speed:
            raise InputError("must not exceed the cruise speed", field="leader.v_final")
        return profiles.EmergencyBraking(spec.speed, spec.t_brake, spec.decel, spec.v_final)
    if isinstance(spec, S.TraceLeader):
        return profiles.read_speed_csv(base / spec.file, field="leader.file")
    if isinstance(spec, S.WltcLeader):
        return profiles.wltc_class3b(spec.phases)
    raise AssertionError(spec)


def _spacing(spec) -> SpacingPolicy:
    if isinstance(spec, S.ConstantDistance):
        return SpacingPolicy(standstill=spec.distance)
    return SpacingPolicy(standstill=spec.standstill, headway=spec.headway)


def _link_index(links: Links, ref: S.LinkRef, field: str) -> int:
    try:
        return links.index(ref.receiver, ref.sender)
    except KeyError:
        raise InputError(f"the topology has no link {ref.receiver} <- {ref.sender}", field=field) from None


def _loss_component(spec: S.LossComponentSpec, links: Links, grid: TimeGrid, period: int):
    """A loss component (components/loss.py), from its validated params."""
    from ..components import LossContext, resolve

    cls = resolve("loss", spec.type, spec.entry)
    try:
        return cls(cls.Params(**spec.params), LossContext(links=links, dt=grid.dt, beacon_period=period * grid.dt))
    except ValueError as exc:  # the component refuses this platoon or these params together
        raise InputError(str(exc), field="network.loss") from None


def beacon_network(spec: S.BeaconNetworkSpec, links: Links, grid: TimeGrid, base: Path) -> BeaconConfig:
    if spec.period > grid.n_steps * grid.dt:
        raise InputError(f"{spec.period:g} s is longer than the whole run ({grid.n_steps * grid.dt:g} s)",
                         field="network.period")
    period = to_steps(spec.period, grid.dt, "network.period", allow_zero=False)
    if spec.phase == "aligned":
        phase = np.zeros(links.n, dtype=np.int64)
    elif spec.phase == "staggered":
        phase = np.arange(links.n, dtype=np.int64) % period
    else:
        if len(spec.phase) != links.n:
            raise InputError(f"needs {links.n} offsets (leader first), got {len(spec.phase)}", field="network.phase")
        phase = np.array([to_steps(x, grid.dt, f"network.phase[{j}]") for j, x in enumerate(spec.phase)]) % period
    E = links.size
    arrays = {k: np.zeros(E) for k in ("p", "r", "loss_good", "loss_bad", "latency_low", "latency_high")}
    arrays["r"][:] = 1.0
    traces: dict[int, LatencyTrace] = {}
    cache: dict[str, LatencyTrace] = {}

    def set_latency(edges, lat, field):
        if isinstance(lat, S.ConstantLatency):
            arrays["latency_low"][edges] = arrays["latency_high"][edges] = lat.value
        elif isinstance(lat, S.UniformLatency):
            arrays["latency_low"][edges], arrays["latency_high"][edges] = lat.low, lat.high
        else:
            if lat.file not in cache:
                t, x = read_series(base / lat.file, "latency", field=f"{field}.file", nonnegative=True)
                cache[lat.file] = LatencyTrace(t, x)
            for e in np.atleast_1d(np.arange(E)[edges]):
                traces[int(e)] = cache[lat.file]
        if not isinstance(lat, S.TraceLatency):
            for e in np.atleast_1d(np.arange(E)[edges]):
                traces.pop(int(e), None)

    def set_loss(edges, loss):
        if isinstance(loss, S.NoLoss):
            values = (0.0, 1.0, 0.0, 0.0)
        elif isinstance(loss, S.BernoulliLoss):
            values = (0.0, 1.0, loss.p, loss.p)
        else:
            values = (loss.p, loss.r, loss.loss_good, loss.loss_bad)
        for key, value in zip(("p", "r", "loss_good", "loss_bad"), values):
            arrays[key][edges] = value

    everything = slice(None)
    set_latency(everything, spec.latency, "network.latency")
    loss_model = None
    if isinstance(spec.loss, S.LossComponentSpec):  # every link's losses: the component's (components/loss.py)
        loss_model = _loss_component(spec.loss, links, grid, period)
    else:
        set_loss(everything, spec.loss)
    for i, override in enumerate(spec.links):
        e = _link_index(links, override, f"network.links[{i}]")
        if override.latency is not None:
            set_latency(e, override.latency, f"network.links[{i}].latency")
        if override.loss is not None:
            if loss_model is not None:
                raise InputError("a loss component decides every link's losses: no per-link loss with it",
                                 field=f"network.links[{i}].loss")
            set_loss(e, override.loss)
    radio = None if spec.channel is None else radio_params(spec.channel, period * grid.dt, grid.dt, base)
    if radio is not None:  # the radio's longest latency, for whoever sizes delay buffers from the channel
        from ..network.radio.analytical import max_latency
        from ..network.radio.frame import max_latency as frame_latency

        longest = (max_latency(radio) if radio.level in ("analytical", "event")
                   else frame_latency(radio, period * grid.dt))
        arrays["latency_low"][:] = arrays["latency_high"][:] = longest
    channel = LinkChannelParams(traces=traces, loss_model=loss_model, **arrays)
    return BeaconConfig(period_steps=period, phase_steps=phase, channel=channel, radio=radio)


# Resource reservation intervals of LTE-V2X Mode 4 [ms] (3GPP TS 36.213 14.1.1.6: 20, 50, 100 x k).
RRI_MS = (20, 50, 100, 200, 300, 400, 500, 600, 700, 800, 900, 1000)


def radio_params(spec, period: float = 0.1, dt: float | None = None, base: Path | None = None):
    """The channel's frozen parameters: 802.11p (network/radio/params.py), C-V2X
    (network/cv2x/params.py, its reservation interval the beacon period [s]; ``dt`` [s] the step) or
    4G/5G Uu (network/cellular/params.py; ``base``: the folder its trace is read from)."""
    if isinstance(spec, S.ChannelCv2xSpec):
        return sidelink_params(spec, period, dt)
    if isinstance(spec, S.ChannelCellularSpec):
        return cellular_params(spec, base)
    from ..network.radio.params import Background, Radio80211p

    fading = spec.fading
    if isinstance(fading, S.NoFading):
        m_from, m_bands = (), ()
    elif isinstance(fading.m, list):
        m_from, m_bands = tuple(float(a) for a, _ in fading.m), tuple(float(m) for _, m in fading.m)
    else:
        m_from, m_bands = (0.0,), (float(fading.m),)
    loss = spec.pathloss
    return Radio80211p(
        level=spec.level, tx_power_dbm=spec.tx_power_dbm, frequency_ghz=spec.frequency_ghz, pathloss=loss.type,
        alpha=getattr(loss, "alpha", 2.0), epsilon_r=getattr(loss, "epsilon_r", 1.02),
        antenna_height=getattr(loss, "antenna_height", 1.895), m_from=m_from, m_bands=m_bands,
        sensitivity_dbm=spec.sensitivity_dbm, noise_dbm=spec.noise_dbm, snr_threshold_db=spec.snr_threshold_db,
        error_model=spec.error_model, beacon_bytes=spec.beacon_bytes, aifsn=spec.aifsn, cw_min=spec.cw_min,
        slot=spec.slot, cca_threshold_dbm=spec.cca_threshold_dbm,
        background=tuple(Background(b.x, b.y, b.rate, b.size) for b in spec.background)
        + traffic(spec.density, spec.traffic_span, period, spec.beacon_bytes))


TRAFFIC_LANE = 4.0  # [m] the background vehicles' lateral offset: the next lane


def traffic(density: float, span: tuple[float, float], period: float, size: int) -> tuple:
    """802.11p background vehicles at ``density`` [1/km]: one every 1000 / density m over ``span`` [m]
    (the first half a spacing in), in the next lane, beaconing every ``period`` [s] with the platoon's
    beacon size; fixed on the road (docs/network.md, "Background traffic")."""
    from ..network.radio.params import Background

    if density <= 0:
        return ()
    spacing = 1000.0 / density
    count = int((span[1] - span[0]) // spacing)
    return tuple(Background(span[0] + (i + 0.5) * spacing, TRAFFIC_LANE, 1.0 / period, size) for i in range(count))


def cellular_params(spec: S.ChannelCellularSpec, base: Path | None):
    from ..network.cellular.params import CellularUu

    trace = ()
    if spec.trace is not None:
        _, x = read_series((base or Path(".")) / spec.trace, "latency", field="network.channel.trace",
                           nonnegative=True)
        trace = tuple(float(v) for v in x)
    fields = spec.model_dump(exclude={"type", "trace"})
    return CellularUu(trace=trace, **fields)


def sidelink_params(spec: S.ChannelCv2xSpec, period: float, dt: float | None = None):
    from ..network.cv2x.params import SidelinkMode4

    nr = spec.mode == "nr-mode2"
    ms = period * 1000.0
    if nr:  # sl-ResourceReservePeriod: 1..99 ms and 100, 200, ..., 1000 ms (TS 38.331)
        allowed = abs(ms - round(ms)) < 1e-6 and (1 <= round(ms) <= 99 or round(ms) in RRI_MS)
        if not allowed:
            raise InputError(f"{period:g} s is no NR-V2X reservation period (a whole number of ms from 0.001 to "
                             "0.099 s, or 0.1, 0.2, ..., 1 s)", field="network.period")
    elif not any(abs(ms - x) < 1e-6 for x in RRI_MS):
        raise InputError(f"{period:g} s is no LTE-V2X reservation interval (one of "
                         f"{', '.join(f'{x / 1000:g}' for x in RRI_MS)} s)", field="network.period")
    common = dict(level=spec.level, rri=round(ms) / 1000.0, tx_power_dbm=spec.tx_power_dbm,
                  frequency_ghz=spec.frequency_ghz, pathloss=spec.pathloss, shadowing_db=spec.shadowing_db,
                  sensing_dbm=spec.sensing_dbm, noise_10mhz_dbm=spec.noise_dbm, density=spec.density / 1000.0,
                  keep_probability=spec.keep_probability)
    if nr:
        radio = _nr_params(spec, common)
    else:
        radio = SidelinkMode4(subchannels=spec.subchannels or 4, **common)
    if spec.level == "event" and dt is not None:
        slots = dt / radio.slot
        if abs(slots - round(slots)) > 1e-9:
            unit = "1 ms subframes" if not nr else f"{radio.slot * 1e3:g} ms slots"
            raise InputError(f"{dt:g} s is not a whole number of {unit} (the sidelink's event level)",
                             field="simulation.dt")
    return radio


def _nr_params(spec: S.ChannelCv2xSpec, common: dict):
    from ..network.cv2x import nr

    scs = spec.scs_khz or 30
    bandwidth = spec.bandwidth_mhz or 10
    prbs = spec.subchannel_prbs or 10
    if (bandwidth, scs) not in nr.N_RB:
        raise InputError(f"{bandwidth} MHz at {scs} kHz is no FR1 channel here", field="network.channel.bandwidth_mhz")
    subchannels = spec.subchannels or nr.fitting_subchannels(bandwidth, scs, prbs)
    if subchannels < 1:
        raise InputError(f"no sub-channel of {prbs} PRBs fits {bandwidth} MHz at {scs} kHz "
                         f"({nr.N_RB[(bandwidth, scs)]} PRBs)", field="network.channel.subchannel_prbs")
    radio = nr.SidelinkNrMode2(subchannels=subchannels, scs_khz=scs, bandwidth_mhz=bandwidth, subchannel_prbs=prbs,
                               t1=spec.t1 or 1, t2=spec.t2, min_candidates=spec.candidate_share or 0.2, **common)
    problem = nr.problem(radio)
    if problem is not None:
        raise InputError(problem[1], field=f"network.channel.{problem[0]}")
    return radio


def _delay_law(spec, base: Path, field: str):
    if isinstance(spec, S.ConstantDelaySpec):
        return pd.ConstantDelay(spec.value)
    if isinstance(spec, S.SinusoidDelaySpec):
        return pd.SinusoidDelay(spec.mean, spec.amplitude, spec.omega, spec.phase)
    if isinstance(spec, S.SawtoothDelaySpec):
        return pd.SawtoothDelay(spec.low, spec.high)
    if isinstance(spec, S.StopAndWaitDelaySpec):
        return pd.StopAndWaitDelay(tuple(spec.latency), spec.interval)
    if isinstance(spec, S.RandomWalkDelaySpec):
        if spec.initial > spec.bound:
            raise InputError("initial must be <= bound", field=f"{field}.initial")
        return pd.RandomWalkDelay(spec.initial, spec.step, spec.bound)
    t, x = read_series(base / spec.file, "delay", field=f"{field}.file", nonnegative=True)
    return pd.TraceDelay(t, x)


def _prescribed_laws(spec: S.PrescribedNetworkSpec, links: Links, base: Path) -> list:
    default = _delay_law(spec.delay, base, "network.delay")
    laws = [default] * links.size
    for i, override in enumerate(spec.links):
        laws[_link_index(links, override, f"network.links[{i}]")] = _delay_law(
            override.delay, base, f"network.links[{i}].delay")
    return laws


def formation(length: np.ndarray, gaps: np.ndarray) -> np.ndarray:
    """Front positions [m] of a platoon with the given follower gaps, leader at 0."""
    return np.concatenate([[0.0], -np.cumsum(length[:-1] + gaps)])


def _plexe_controller(spec: S.PlexeSpec, links: Links, vehicles: VehicleParams, dt: float):
    params = {}
    for name, (default, _, _) in plexe.PARAMETER_DEFAULTS.items():
        value = getattr(spec, name)
        params[name] = _per_vehicle(default if value is None else value, links.n)
        if params[name].size != links.n:
            raise InputError(f"needs {links.n} values (leader first), got {params[name].size}",
                             field=f"controller.{name}")
    if spec.type == "cacc" and np.any(params["xi"] < 1):
        raise InputError("must be >= 1 (the CACC gains use sqrt(xi^2 - 1))", field="controller.xi")
    for name in ("acc_headway", "ploeg_h"):
        if np.any(params[name] <= 0):
            raise InputError("must be > 0", field=f"controller.{name}")
    params["use_controller_acceleration"] = params["use_controller_acceleration"] != 0
    params["vehicle_length"] = vehicles.length
    fallback = plexe.Fallback(spec.fallback.kind, spec.fallback.max_age, spec.fallback.rate,
                              spec.fallback.rejoin_rate)
    try:
        return plexe.CONTROLLERS[spec.type](links, params, dt, fallback)
    except ValueError as exc:
        raise InputError(str(exc), field="topology") from None


def _resilient_controller(spec: S.ResilientSpec, links: Links, d_const, d_speed, dt: float, lag: np.ndarray):
    from ..control.resilient import ResilientConsensus

    b = _per_vehicle(spec.b, links.n)
    if b.size != links.n:
        raise InputError(f"needs {links.n} values (leader first), got {b.size}", field="controller.b")
    try:
        if spec.detector == "predictive":
            from ..control.predictive_detection import PredictiveParams, PredictiveResilientConsensus

            p = spec.predictive
            params = PredictiveParams(p.command_change, p.command_rate, p.position_tolerance, p.speed_tolerance,
                                      p.acceleration_tolerance, p.readmit_score, p.readmit_after, spec.mitigation)
            return PredictiveResilientConsensus(links, d_const, d_speed, b, np.full(links.size, spec.k), dt, lag,
                                                params)
        return ResilientConsensus(links, d_const, d_speed, b, np.full(links.size, spec.k), dt, spec.delta,
                                  spec.mitigation, spec.sequential, spec.readmit_below, spec.readmit_after)
    except ValueError as exc:
        raise InputError(str(exc), field="topology") from None


def _adaptive_controller(spec: S.AdaptiveSyncSpec, links: Links, d_const, d_speed, dt: float):
    E = links.size
    gains = np.tile(np.asarray(spec.gains, dtype=float)[:, None], (1, E))
    zeta = np.tile(np.asarray(spec.zeta, dtype=float)[:, None], (1, E))
    for i, override in enumerate(spec.links):
        e = _link_index(links, override, f"controller.links[{i}]")
        if override.gains is not None:
            gains[:, e] = override.gains
        if override.zeta is not None:
            zeta[:, e] = override.zeta
    adaptive = spec.type == "adaptive-sync"
    if not adaptive and np.any(zeta):
        raise InputError("a linear-consensus controller has fixed gains: zeta must be 0", field="controller.zeta")
    if np.any(zeta < 0):
        raise InputError("adaptation rates must be >= 0", field="controller.zeta")
    return AdaptiveSync(links, d_const, d_speed, gains, zeta, dt, adaptive=adaptive)


def attack_models(specs: list, n: int, grid: TimeGrid) -> list:
    from ..attacks import actuator, channel, payload
    from ..attacks.schedule import Schedule

    out = []
    for i, spec in enumerate(specs):
        field = f"attacks[{i}]"
        schedule = Schedule(spec.start, np.inf if spec.stop is None else spec.stop, spec.period, spec.duration)
        targets = tuple(range(1, n))
        if getattr(spec, "targets", "all") != "all":
            targets = tuple(spec.targets)
            for v in targets:
                if not 0 <= v < n:
                    raise InputError(f"vehicle {v} does not exist (0..{n - 1})", field=f"{field}.targets")
        if isinstance(spec, S.FalsificationSpec):
            out.append(payload.Falsification(targets, schedule, spec.field, spec.offset, spec.ramp, spec.noise_std))
        elif isinstance(spec, S.ReplaySpec):
            out.append(payload.Replay(targets, schedule, spec.lag))
        elif isinstance(spec, S.SpoofingSpec):
            out.append(actuator.Spoofing(targets, schedule, spec.offset))
        elif isinstance(spec, S.DosSpec):
            out.append(channel.DenialOfService(targets, schedule, spec.delivery))
        elif isinstance(spec, S.BurstSpec):
            if spec.high < spec.low:
                raise InputError("must be >= low", field=f"{field}.high")
            out.append(channel.Burst(schedule, spec.low, spec.high, spec.hold))
        else:
            out.append(channel.DelayInjection(targets, schedule, spec.extra))
    return out


def _disturbances(specs: list, n: int, time: np.ndarray, base: Path) -> np.ndarray:
    """w (K+1, N) [m/s^2]; without disturbances a read-only view of one zero row (no memory
    sized by the scenario: 2000 followers over 1e5 s would otherwise take 149 GiB here)."""
    if not specs:
        return np.broadcast_to(np.zeros((1, n)), (time.size, n))
    w = np.zeros((time.size, n))
    for i, spec in enumerate(specs):
        field = f"disturbances[{i}]"
        for vehicle in spec.vehicles:
            if not 0 <= vehicle < n:
                raise InputError(f"vehicle {vehicle} does not exist (0..{n - 1})", field=f"{field}.vehicles")
        if isinstance(spec, S.SinusoidDisturbanceSpec):
            amps = spec.amplitude if isinstance(spec.amplitude, list) else [spec.amplitude] * len(spec.vehicles)
            if len(amps) != len(spec.vehicles):
                raise InputError(f"needs one amplitude per vehicle ({len(spec.vehicles)})", field=f"{field}.amplitude")
            models = [dist.SinusoidDisturbance(a, spec.omega, spec.phase, spec.t_start) for a in amps]
        elif isinstance(spec, S.StepDisturbanceSpec):
            models = [dist.StepDisturbance(spec.value, spec.t_start, np.inf if spec.t_end is None else spec.t_end)]
        elif isinstance(spec, S.ConstantDisturbanceSpec):
            models = [dist.ConstantDisturbance(spec.value)]
        else:
            t, x = read_series(base / spec.file, "value", field=f"{field}.file")
            models = [dist.TraceDisturbance(t, x)]
        if len(models) == 1:
            models = models * len(spec.vehicles)
        for vehicle, model in zip(spec.vehicles, models):
            w[:, vehicle] += model.evaluate(time)
    return w


# Each controller spec: its builder (spec, links, vehicles, dt, spacing) -> controller, and
# how it uses [spacing]: "needs" it, defines its "own", "dmpc" (needs constant distance), or
# as its "component" class declares. A spec missing here fails loudly (KeyError), never
# falls through to another law.
_CONTROLLERS = {
    S.AdaptiveSyncSpec: (lambda spec, links, veh, dt, spacing: _adaptive_controller(
        spec, links, *spacing.link_terms(links, veh.length), dt), "needs"),
    S.ResilientSpec: (lambda spec, links, veh, dt, spacing: _resilient_controller(
        spec, links, *spacing.link_terms(links, veh.length), dt, veh.lag), "needs"),
    S.PlexeSpec: (lambda spec, links, veh, dt, spacing: _plexe_controller(spec, links, veh, dt), "own"),
    S.DmpcSpec: (lambda spec, links, veh, dt, spacing: None, "dmpc"),
    S.ComponentControllerSpec: (_component_controller, "component"),
}
