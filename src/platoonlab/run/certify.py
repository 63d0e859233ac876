"""`platoonlab certify`: delay bounds of a fixed-gain platoon, side by side.

For a scenario with the seed's protocol (``linear-consensus``, or ``adaptive-sync`` at its
initial gains), one gain vector per vehicle and one common delay on every link:
- the largest delay certified by the reference LMI (analysis/certificates.py),
- the empirical delay margins by simulation, constant and time-varying
  (analysis/delay_margin.py) — a certificate above them would be a bug, and is reported,
- the spacing-error peak gains along the platoon at a given delay (analysis/string_stability.py).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from ..analysis.certificates import closed_loop, largest_certified_delay
from ..analysis.delay_margin import empirical_delay_margin
from ..analysis.string_stability import peak_gains
from ..control.adaptive_sync import AdaptiveSync
from ..core.errors import InputError
from ..scenario.build import build_model
from ..scenario.load import LoadedScenario
from .folders import atomic_folder


def certify_scenario(loaded: LoadedScenario, tau_string: float = 0.15, horizon: float = 300.0) -> dict:
    model = build_model(loaded)
    ctrl = model.controller
    if not isinstance(ctrl, AdaptiveSync):
        raise InputError("certificates cover the seed's protocol (adaptive-sync / linear-consensus) for now",
                         field="controller.type")
    links = model.links
    gains = ctrl.initial_gains  # (3, E)
    per_vehicle = np.zeros((links.n, 3))
    for i in range(1, links.n):
        mine = gains[:, links.receiver == i]
        if not np.allclose(mine, mine[:, :1]):
            raise InputError("the certificate needs one gain vector per vehicle (per-link gains differ)",
                             field="controller.links")
        per_vehicle[i] = mine[:, 0]
    alpha = links.adjacency()
    A0, Ad = closed_loop(alpha, model.vehicles.lag, per_vehicle)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # solver accuracy notes: the independent check decides
        cert = largest_certified_delay(A0, Ad, high=2.0)
    constant = empirical_delay_margin(loaded, "constant", high=2.0, duration=horizon)
    varying = empirical_delay_margin(loaded, "sinusoid", high=4.0, duration=horizon)
    peaks = peak_gains(alpha, model.vehicles.lag, per_vehicle, tau_string)
    gains_note = "initial gains (the adaptive law changes them)" if ctrl.adaptive else "fixed gains"
    return {
        "scenario": loaded.scenario.name, "gains": gains_note,
        "lmi_reference": {"condition": "Jensen-based Lyapunov-Krasovskii, constant delay", "tau": cert.tau,
                          "solver": cert.solver, "status": cert.status, "margin": cert.margin,
                          "accepted": bool(cert.feasible)},
        "empirical": {"constant": constant, "sinusoid_bound": varying, "horizon": horizon},
        "lmi_exceeds_empirical": bool(cert.feasible and cert.tau > constant + 0.01),
        "string_stability": {"tau": tau_string, "peak_spacing_error_gain": [float(x) for x in peaks],
                             "strictly_string_stable": bool(np.all(np.diff(peaks) <= 1e-9))},
        "matrices": {"P": None if cert.P is None else cert.P.tolist()},
    }


def write_certificate(result: dict, out_dir: Path, force: bool = False) -> Path:
    with atomic_folder(out_dir, force) as tmp:
        (tmp / "certificate.json").write_text(json.dumps(result, indent=2) + "\n")
    return Path(out_dir)
