"""What the DMPC figures (Yan et al. 2020, Figs. 2-6, the waits and the modes) show, read
only from a run folder, once: the PNGs (:mod:`platoonlab.report.dmpc_plots`) and the page's
interactive figures (:mod:`platoonlab.report.dmpc_figures`) draw the same numbers.

Reads timeseries.parquet (run, time, vehicle, position, speed, acceleration, control,
speed_error and the DMPC's vehicle-record columns dmpc_mode, dmpc_n_k), links.parquet
(run, time, receiver, sender, age) and scenario.toml (bounds, period, lengths, spacing).
Run 0 only.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Figure stem -> caption (the PNG is ``plots/<stem>.png``).
CAPTIONS = {
    "dmpc_positions": "Positions (a) and tracking errors p_i - p_0 + d_i (b) of the vehicles (Yan 2020, Fig. 2).",
    "dmpc_speeds": "Speeds with the bounds [v_min, v_max] (a) and speed errors v_i - v_0 (b) (Fig. 3).",
    "dmpc_accelerations": "Accelerations with the bounds [a_min, a_max] (a) and errors a_i - a_0 (b) (Fig. 4).",
    "dmpc_jerks": "Jerks Delta a = a(k+1) - a(k) on the optimization grid T, with their bounds (Fig. 5).",
    "dmpc_inputs": "Commands u of the followers with the input bounds [u_min, u_max] (Fig. 6).",
    "dmpc_delays": "Information age of every link (lines) and, at each optimization round's start, the wait "
                   "n_k T the waiting mechanism chose (stems).",
    "dmpc_modes": "DMPC mode of each follower: 0 solved, 1 terminal law, 2 shifted plan, 3 terminal law "
                  "(fallback), 4 stored plan, 5 relaxed (no terminal constraint).",
}
MODE_NAMES = ("solved", "terminal", "shifted", "law (fb)", "stored", "relaxed")


@dataclass
class StatePanel:
    """A two-panel figure: a state of every vehicle (a) and its error to the leader (b)."""

    stem: str
    label: str
    unit: str
    title: str
    values: np.ndarray  # (T, N), the leader first
    error: np.ndarray  # (T, N - 1), the followers
    bounds: tuple[float, float] | None


@dataclass
class DmpcSeries:
    name: str  # the scenario's
    n: int  # vehicles, the leader included
    time: np.ndarray  # (T,)
    states: list[StatePanel]  # positions, speeds, accelerations (Figs. 2-4)
    jerk_time: np.ndarray  # (K,) the optimization grid's instants, the first dropped
    jerk: np.ndarray  # (K, N - 1)
    jerk_per_step: bool  # Delta a per period (true) or jerk [m/s^3]
    jerk_bounds: tuple[float, float]
    control: np.ndarray  # (T, N - 1) the followers' commands
    control_bounds: tuple[float, float]
    links: list[tuple[int, int, np.ndarray, np.ndarray]]  # (receiver, sender, time, age), sorted
    wait_start: np.ndarray | None  # each round's start [s] (dmpc_n_k recorded)
    wait: np.ndarray | None  # n_k T [s] of that round
    modes: np.ndarray | None  # (T, N - 1) dmpc_mode of the followers


def _per_vehicle(value, n: int) -> np.ndarray:
    return np.asarray(value if isinstance(value, list) else [value] * n, dtype=float)


def _grid(run_dir: Path, n: int) -> dict[str, np.ndarray]:
    """Every timeseries column of run 0 as (T, N) arrays (nulls: nan)."""
    import pyarrow.parquet as pq

    # Run 0 only: the filter skips the row groups of other runs (rows are grouped by run), so
    # memory does not grow with the number of runs.
    table = pq.read_table(run_dir / "timeseries.parquet", filters=[("run", "==", 0)])
    keep = table.column("run").to_numpy() == 0
    cols = {name: table.column(name).to_numpy(zero_copy_only=False)[keep].astype(float)
            for name in table.column_names}
    rows = cols["time"].size // n  # rows are ordered (run, time, vehicle)
    return {name: v.reshape(rows, n) for name, v in cols.items()}


def _links(run_dir: Path) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
    import pyarrow.parquet as pq

    links = pq.read_table(run_dir / "links.parquet", filters=[("run", "==", 0)])
    first = links.column("run").to_numpy() == 0
    lt = links.column("time").to_numpy()[first]
    rec, snd = links.column("receiver").to_numpy()[first], links.column("sender").to_numpy()[first]
    age = links.column("age").to_numpy()[first]
    out = []
    for i, j in sorted(set(zip(rec.tolist(), snd.tolist()))):
        pick = (rec == i) & (snd == j)
        out.append((int(i), int(j), lt[pick], age[pick]))
    return out


def read_dmpc_series(run_dir: Path) -> DmpcSeries:
    run_dir = Path(run_dir)
    sc = tomllib.loads((run_dir / "scenario.toml").read_text())
    ctl, plat = sc["controller"], sc["platoon"]
    n = int(plat["followers"]) + 1
    g = _grid(run_dir, n)
    t = g["time"][:, 0]
    length = _per_vehicle(plat.get("length", 4.0), n)
    offset = np.concatenate([[0.0], np.cumsum(length[:-1] + sc["spacing"]["distance"])])  # d_i
    bounds = lambda key: None if ctl.get(key) is None else tuple(ctl[key])  # noqa: E731
    states = [
        StatePanel("dmpc_positions", "position", "m", "positions (Fig. 2)", g["position"],
                   g["position"][:, 1:] - g["position"][:, :1] + offset[1:], None),
        StatePanel("dmpc_speeds", "speed", "m/s", "speeds (Fig. 3)", g["speed"], g["speed_error"][:, 1:],
                   bounds("speed")),
        StatePanel("dmpc_accelerations", "acceleration", "m/s²", "accelerations (Fig. 4)", g["acceleration"],
                   g["acceleration"][:, 1:] - g["acceleration"][:, :1], bounds("accel")),
    ]
    period = float(ctl["period"])
    on_grid = np.isclose(np.mod(t / period + 0.5, 1.0), 0.5, atol=1e-6)
    per_step = ctl.get("jerk_per_step", True)
    jerk = np.diff(g["acceleration"][on_grid][:, 1:], axis=0) / (1.0 if per_step else period)
    u_min, u_max = _per_vehicle(plat.get("u_min", -8.0), n), _per_vehicle(plat.get("u_max", 2.5), n)
    wait_start = wait = None
    if "dmpc_n_k" in g:
        n_k = g["dmpc_n_k"][:, 1]
        at = np.isfinite(n_k)
        wait_start = t[at] - (1 + n_k[at]) * period  # the round that ended at t started here
        wait = n_k[at] * period
    return DmpcSeries(
        name=sc.get("name", run_dir.name), n=n, time=t, states=states, jerk_time=t[on_grid][1:], jerk=jerk,
        jerk_per_step=per_step, jerk_bounds=tuple(ctl.get("jerk", [-3.0, 3.0])), control=g["control"][:, 1:],
        control_bounds=(float(u_min[1:].min()), float(u_max[1:].max())), links=_links(run_dir),
        wait_start=wait_start, wait=wait, modes=g["dmpc_mode"][:, 1:] if "dmpc_mode" in g else None)
