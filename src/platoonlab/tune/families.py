"""Which gains of a scenario's controller can be tuned, and its linear form at any values of them.

A family maps the scenario's controller to linear_form.LinearForm as a function of named
parameters, each a scenario key (``controller.gains.0``, ``controller.c1``,
``controller.params.time_headway``) with default search bounds:

- adaptive-sync / linear-consensus: (rho, beta, gamma) of every link (for adaptive-sync the
  initial gains, the analysed fixed-gain form, as ``platoonlab certify --gains initial``);
- cacc: C1, xi, omega_n; flatbed: k_a, k_v, k_p; ploeg: h, k_p, k_d; acc: h, lambda (the gap
  law; the cruise-control override, a min, is outside the form: tune.json says so);
  consensus (PLEXE's): b, h, K (first, leader, neighbour), its form depending on the delay
  (analysis/linear_form.py, (2a));
- a controller component that implements ``linear_form`` (components/controller.py): its
  numeric ``Params`` fields.

Not covered: resilient-consensus (tuned by certify's own closed loop: not here yet), DMPC.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..core.errors import InputError
from ..analysis.linear_form import LinearForm, consensus_form
from ..analysis.plexe_forms import plexe_form


@dataclass(frozen=True)
class Parameter:
    key: str  # scenario key, as --set takes it
    low: float
    high: float
    initial: float
    unit: str = ""


@dataclass
class Family:
    name: str
    parameters: list[Parameter]
    form: Callable[[dict[str, float]], LinearForm]  # values by key -> linear form
    notes: str = ""

    def initial(self) -> dict[str, float]:
        return {p.key: p.initial for p in self.parameters}


def _uniform(values: np.ndarray, key: str) -> float:
    followers = np.asarray(values, dtype=float)[1:]
    if not np.allclose(followers, followers[0]):
        raise InputError("tune sets one value for every follower; this scenario's differ", field=key)
    return float(followers[0])


def _consensus(spec, model) -> Family:
    if spec.links:
        raise InputError("tune sets the gains of every link; remove the per-link overrides", field="controller.links")
    g = [float(x) for x in spec.gains]
    keys = [("controller.gains.0", 0.05, 10.0, "1/s^2"), ("controller.gains.1", 0.05, 20.0, "1/s"),
            ("controller.gains.2", 0.0, 10.0, "-")]
    params = [Parameter(k, lo, hi, g[i], u) for i, (k, lo, hi, u) in enumerate(keys)]
    links, lag = model.links, model.vehicles.lag

    def form(values):
        return consensus_form(links, lag, [values[k] for k, *_ in keys])

    return Family("consensus", params, form, "fixed-gain seed protocol (rho, beta, gamma) on every link")


def _plexe(spec, model) -> Family:
    ctrl, links, lag = model.controller, model.links, model.vehicles.lag
    if ctrl.fallback.kind != "none":
        raise InputError("a fallback makes the law switch (not linear); tune covers fallback.kind = \"none\"",
                         field="controller.fallback.kind")
    p = ctrl.p
    keys = {
        "cacc": [("c1", 0.05, 0.95, "-"), ("xi", 1.0, 3.0, "-"), ("omega_n", 0.05, 1.5, "rad/s")],
        "flatbed": [("flatbed_ka", 0.1, 10.0, "1/s"), ("flatbed_kv", 0.0, 5.0, "1/s"),
                    ("flatbed_kp", 0.1, 30.0, "1/s^2")],
        "ploeg": [("ploeg_h", 0.1, 3.0, "s"), ("ploeg_kp", 0.01, 2.0, "1/s^2"), ("ploeg_kd", 0.01, 3.0, "1/s")],
        "acc": [("acc_headway", 0.3, 3.0, "s"), ("acc_lambda", 0.01, 2.0, "1/s")],
        "consensus": [("consensus_b", 200.0, 6000.0, "1/s x 1000"), ("consensus_h", 0.1, 3.0, "s"),
                      ("consensus_k_first", 50.0, 3000.0, "1/s^2 x 1000"),
                      ("consensus_k_leader", 0.0, 1000.0, "1/s^2 x 1000"),
                      ("consensus_k_neighbour", 50.0, 3000.0, "1/s^2 x 1000")],
    }.get(spec.type)
    if keys is None:
        raise InputError(f"no linear form for {spec.type} (docs/tune.md)", field="controller.type")
    if spec.type == "consensus" and not np.any((links.sender == 0) & (links.receiver > 1)):
        keys = [k for k in keys if k[0] != "consensus_k_leader"]  # P-F: only vehicle 1 reads the leader

    def form(values):
        return plexe_form(spec.type, {**p, **{k.removeprefix("controller."): v for k, v in values.items()}},
                          links, lag, ctrl.dt)
    params = [Parameter(f"controller.{k}", lo, hi, _uniform(p[k], f"controller.{k}"), u) for k, lo, hi, u in keys]
    name = "plexe-consensus" if spec.type == "consensus" else spec.type  # "consensus" is the seed's protocol
    return Family(name, params, form, "PLEXE " + spec.type.upper())


def _component(spec, model) -> Family:
    ctrl = model.controller
    base = ctrl.params.model_dump()
    speed = float(model.leader_speed[0])
    if type(ctrl).linear_form(ctrl, speed) is None:
        raise InputError(f"the component {spec.type!r} declares no linear form (KernelController.linear_form)",
                         field="controller.type")
    params = []
    for name, info in type(ctrl.params).model_fields.items():
        value = base[name]
        if not isinstance(value, float):  # ints, bools, strings: not searched over a continuum
            continue
        params.append(Parameter(f"controller.params.{name}", 0.25 * value if value > 0 else -1.0,
                                4.0 * value if value > 0 else 1.0, float(value), info.description or ""))

    def form(values):
        new = {**base, **{k.rsplit(".", 1)[1]: v for k, v in values.items()}}
        law = type(ctrl)(type(ctrl.params)(**new), ctrl.context)
        return law.linear_form(speed)

    return Family(spec.type, params, form, f"component {type(ctrl).__module__}:{type(ctrl).__qualname__}")


def family_of(loaded, model) -> Family:
    from ..scenario import schema as S

    spec = loaded.scenario.controller
    if isinstance(spec, S.AdaptiveSyncSpec):
        return _consensus(spec, model)
    if isinstance(spec, S.PlexeSpec):
        return _plexe(spec, model)
    if isinstance(spec, S.ComponentControllerSpec):
        return _component(spec, model)
    raise InputError(f"no linear form for controller.type = {spec.type!r} (docs/tune.md lists what tune covers)",
                     field="controller.type")


def choose(family: Family, names: list[str] | None, bounds: list[str] | None) -> list[Parameter]:
    """The parameters --params names (all of the family's by default), with --bounds KEY=LO:HI."""
    known = {p.key: p for p in family.parameters}
    chosen = list(family.parameters)
    if names:
        chosen = []
        for name in names:
            if name not in known:
                raise InputError(f"{name!r} is not a tunable parameter of {family.name} "
                                 f"(known: {', '.join(known)})", field="--params")
            chosen.append(known[name])
    by_key = {p.key: p for p in chosen}
    for item in bounds or []:
        key, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            low, high = float(lo), float(hi)
        except ValueError:
            low = high = math.nan
        if not sep or not sep2 or not (math.isfinite(low) and math.isfinite(high)) or low >= high:
            raise InputError(f"{item!r} is not KEY=LOW:HIGH with LOW < HIGH", field="--bounds")
        if key.strip() not in by_key:
            raise InputError(f"{key.strip()!r} is not among the tuned parameters ({', '.join(by_key)})",
                             field="--bounds")
        p = by_key[key.strip()]
        by_key[p.key] = Parameter(p.key, low, high, p.initial, p.unit)
    return [by_key[p.key] for p in chosen]
