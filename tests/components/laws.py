"""A controller component defined in the tests (type = "python", entry = "tests.components.laws:...")."""

from collections import namedtuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from platoonlab.components import ACCELERATION, POSITION, SPEED, KernelController


class PdParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kp: float = Field(1.0, gt=0, description="[1/s^2]")
    kd: float = Field(2.0, gt=0, description="[1/s]")


PdConstants = namedtuple("PdConstants", "kp kd")
PdState = namedtuple("PdState", "updates")


class PredecessorPd(KernelController):
    """u_i = -kp (r_i - r_{i-1} - d_i) - kd (v_i - v_{i-1}) + a_{i-1}, from the predecessor's
    beacon; counts its updates per vehicle (a State) and records each link's position error."""

    name = "predecessor-pd"
    Params = PdParams
    Constants = PdConstants
    State = PdState
    link_records = ("position_error",)
    vehicle_records = ("updates",)

    def constants(self):
        return self.Constants(self.params.kp, self.params.kd)  # the subclasses below have their own class

    def initial_state(self, n_runs):
        return PdState(np.zeros((n_runs, self.links.n)))

    @staticmethod
    def command(c, s, io, u):
        for i in range(1, io.state.shape[0]):
            e = io.front_link[i]
            err = io.state[i, POSITION] - io.sender_state[e, POSITION] - (io.d_const[e] + io.d_speed[e]
                                                                           * io.state[i, SPEED])
            u[i] = -c.kp * err - c.kd * (io.state[i, SPEED] - io.sender_state[e, SPEED]) \
                + io.sender_state[e, ACCELERATION]
            s.updates[i] += 1.0

    @staticmethod
    def record(c, s, io, links_out, vehicles_out):
        for e in range(io.sender.size):
            i = io.receiver[e]
            links_out[0, e] = io.state[i, POSITION] - io.sender_state[e, POSITION] - io.d_const[e]
        for i in range(io.state.shape[0]):
            vehicles_out[0, i] = s.updates[i]


MisnamedConstants = namedtuple("SomethingElse", "kp")


class Misnamed(PredecessorPd):
    Constants = MisnamedConstants


LeaderWriterConstants = namedtuple("LeaderWriterConstants", "kp kd")


class LeaderWriter(PredecessorPd):
    """Breaks the contract: writes the leader's command."""

    Constants = LeaderWriterConstants

    @staticmethod
    def command(c, s, io, u):
        u[:] = 0.0


MutatorConstants = namedtuple("MutatorConstants", "kp kd")


class Mutator(PredecessorPd):
    """Breaks the contract: changes the beacons it reads."""

    Constants = MutatorConstants

    @staticmethod
    def command(c, s, io, u):
        io.sender_state[0, 0] += 1.0
        for i in range(1, u.size):
            u[i] = 0.0


LeanPdConstants = namedtuple("LeanPdConstants", "kp kd")


class LeanPd(PredecessorPd):
    """The same law, declaring that it reads only its links' copies (no own copies, no ages)."""

    Constants = LeanPdConstants
    link_reads = frozenset({"sender_state"})


MisdeclaredConstants = namedtuple("MisdeclaredConstants", "kp kd")


class Misdeclared(PredecessorPd):
    """Breaks the contract: reads the information age it declares it does not read."""

    Constants = MisdeclaredConstants
    link_reads = frozenset({"sender_state"})

    @staticmethod
    def command(c, s, io, u):
        for i in range(1, u.size):
            u[i] = -c.kp * io.age[io.front_link[i]]
