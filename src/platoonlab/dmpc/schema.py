"""DMPC scenarios (``kind = "dmpc"``, Yan et al. 2020): the pydantic schema.

Vehicle 0 is the leader (constant speed), 1..n the followers. Indices in the topology are
follower indices (1-based, as in the paper); every follower receives the leader's plan
(Assumption 3), which is not listed.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, PositiveFloat, PositiveInt, model_validator

from ..scenario.header import NonNeg, Prob, ScenarioHeader, Strict, TimeBlock

Pair = Annotated[list[float], Field(min_length=2, max_length=2)]
Weight = Union[PositiveFloat, Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]]


class VehicleSpec(Strict):
    varsigma: PositiveFloat = Field(description="engine time constant varsigma_i [s] (eq. 2)")
    mass: PositiveFloat = Field(1500.0, description="m_i [kg] (nonlinear plant only)")
    area: PositiveFloat = Field(2.2, description="frontal area A_i [m^2] (nonlinear plant only)")
    drag: NonNeg = Field(0.35, description="air drag coefficient c_di [-] (nonlinear plant only)")
    rolling: NonNeg = Field(0.01, description="rolling coefficient c_r [-] (nonlinear plant only)")
    state: Annotated[list[float], Field(min_length=3, max_length=3)] = Field(
        description="initial [p, v, a] [m, m/s, m/s^2]")


class LeaderSpec(Strict):
    varsigma: PositiveFloat = Field(description="[s]")
    position: float = Field(description="p_0(0) [m]")
    speed: NonNeg = Field(description="constant speed v_0 [m/s] (a_0 = u_0 = 0)")


class Topology(Strict):
    neighbours: list[list[PositiveInt]] = Field(description="N_i per follower 1..n: the followers i hears")
    a: Union[PositiveFloat, list[list[PositiveFloat]]] = Field(
        description="a_ij: one value, or per follower a list matching neighbours")


class Weights(Strict):
    Q: Weight = Field(description="Q_i: a multiple of I or its diagonal")
    R: PositiveFloat
    M: Weight
    N: Weight = Field(description="N_i (the neighbour weight of eq. 22)")


class Bounds(Strict):
    u: Pair = Field([-25.0, 25.0], description="[u_min, u_max] [m/s^2]")
    v: Pair = Field([0.0, 8.0], description="[v_min, v_max] [m/s]")
    a: Pair = Field([-6.0, 6.0], description="[a_min, a_max] [m/s^2]")
    jerk: Pair = Field([-3.0, 3.0], description="[Delta a_min, Delta a_max]")
    jerk_per_step: bool = Field(True, description="jerk bounds a(k+1) - a(k) [m/s^2] (true, the paper's "
                                                  "reading) or (a(k+1) - a(k)) / T [m/s^3]")

    @model_validator(mode="after")
    def _order(self):
        for name in ("u", "v", "a", "jerk"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name}: needs lower < upper")
        return self


class NoDelaySpec(Strict):
    type: Literal["none"]


class SequenceSpec(Strict):
    type: Literal["sequence"]
    values: list[NonNeg] = Field(min_length=1, description="tau of successive optimization rounds [s], "
                                                           "cyclic (the paper's eq. 34)")


class Latency(Strict):
    low: NonNeg = Field(description="[s]")
    high: NonNeg = Field(description="[s]")


class ChannelSpec(Strict):
    type: Literal["channel"]
    latency: Latency
    loss: Prob = Field(0.0, description="Bernoulli loss probability per packet (drawn from the run's "
                                         "random stream \"dmpc/channel\")")


DelaySpec = Annotated[Union[NoDelaySpec, SequenceSpec, ChannelSpec], Field(discriminator="type")]


class PlantSpec(Strict):
    type: Literal["linear", "nonlinear"] = "linear"
    mass_error: Annotated[float, Field(gt=-1)] = Field(0.0, description="relative error of the controller's "
                                                                      "mass estimate in (7) [-]")
    substeps: PositiveInt = Field(20, description="RK4 steps per T (nonlinear)")


class Tolerances(Strict):
    position: PositiveFloat = Field(0.05, description="[m]")
    speed: PositiveFloat = Field(0.05, description="[m/s]")
    acceleration: PositiveFloat = Field(0.05, description="[m/s^2]")


class DmpcSimulation(TimeBlock):
    dt: PositiveFloat = Field(description="sampling period T [s] of the discrete model (9)-(10)")
    record_period: None = Field(None, description="every sample is recorded")


class DmpcScenario(ScenarioHeader):
    schema_version: Literal[1]
    kind: Literal["dmpc"]
    simulation: DmpcSimulation
    horizon: PositiveInt = Field(description="prediction horizon N [steps]")
    d0: NonNeg = Field(description="desired spacing [m]")
    leader: LeaderSpec
    vehicles: list[VehicleSpec] = Field(min_length=1, description="the followers 1..n")
    topology: Topology
    weights: Weights
    bounds: Bounds = Bounds()
    eps: Union[PositiveFloat, Literal["auto"], list[PositiveFloat]] = Field(
        "auto", description="terminal set radius eps_i, one, per follower, or the largest of Lemma 1")
    delays: DelaySpec = NoDelaySpec(type="none")
    solver: Literal["fast", "cvxpy"] = "fast"
    plant: PlantSpec = PlantSpec()
    convergence: Tolerances = Tolerances()

    @property
    def T(self) -> float:
        """The sampling period [s] (``simulation.dt``)."""
        return self.simulation.dt

    @property
    def duration(self) -> float:
        return self.simulation.duration

    @model_validator(mode="after")
    def _sizes(self):
        if self.runs != 1:
            raise ValueError("runs: the dmpc kind runs one replica (runs = 1)")
        n = len(self.vehicles)
        if len(self.topology.neighbours) != n:
            raise ValueError(f"topology.neighbours: needs {n} lists (one per follower), got "
                             f"{len(self.topology.neighbours)}")
        for i, nb in enumerate(self.topology.neighbours, start=1):
            if any(j > n or j == i for j in nb) or len(set(nb)) != len(nb):
                raise ValueError(f"topology.neighbours: follower {i} lists {nb}; neighbours are other "
                                 f"followers 1..{n}, each once")
        if isinstance(self.topology.a, list) and [len(w) for w in self.topology.a] != [
                len(nb) for nb in self.topology.neighbours]:
            raise ValueError("topology.a: the lists must match topology.neighbours")
        if isinstance(self.eps, list) and len(self.eps) != n:
            raise ValueError(f"eps: needs {n} values, got {len(self.eps)}")
        if self.horizon < 2:
            raise ValueError("horizon: needs N >= 2")
        if self.delays.type == "channel" and self.delays.latency.low > self.delays.latency.high:
            raise ValueError("delays.latency: needs low <= high")
        return self
