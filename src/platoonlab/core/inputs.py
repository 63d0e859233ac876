"""What a controller component's kernel reads in one step of one run (components/controller.py).

Every array is read-only for the law. Scalars: k (step), t = k dt [s], dt [s].
- state (N, 4): every vehicle's position [m], speed [m/s], acceleration [m/s^2] and the
  command applied over the last step [m/s^2] (the field order of core.history).
- Per link e, receiver[e] <- sender[e] (E links, in the topology's order; uint64):
  sender_state (E, 4) the sender's fields at the generation time t_gen of the freshest
  beacon (or the prescribed delay's instant), own_state (E, 4) the receiver's own fields
  at t_gen, age (E,) the information age t - t_gen [s], weight (E,) alpha_ij, d_const and
  d_speed (E,): the spacing policy's desired front-to-front distance d_ij = d_const +
  d_speed v_i [m] (r_i - r_j -> d_ij; zeros without [spacing]).
- Per vehicle (N,): leader_link and front_link, the index of link i <- 0 and i <- i-1
  (-1: none); gap [m] and rel_speed [m/s] from the radar (the vehicle physically ahead,
  now, with the scenario's radar noise; inf and 0 for the leader; only for a law that
  declares needs_radar); length [m], lag [s], u_min and u_max [m/s^2].
"""

from collections import namedtuple

def state_of_run(state: tuple, b: int) -> tuple:
    """A component's State tuple of run b: every field's slice [b] (compiled: engine/compiled/laws.py)."""
    return type(state)(*(field[b] for field in state))


StepInputs = namedtuple("StepInputs", [
    "k", "t", "dt", "state", "sender_state", "own_state", "age", "sender", "receiver", "weight", "d_const",
    "d_speed", "leader_link", "front_link", "gap", "rel_speed", "length", "lag", "u_min", "u_max"])
