"""The linear form (linear_form.py, eq. (1)) of a PLEXE law at its own parameters: what
`platoonlab certify` analyses for CACC, PLOEG, FLATBED, ACC and CONSENSUS, and what `tune`
evaluates at each trial's values.

Read from the law by its name and its per-vehicle parameter arrays (control/plexe.py's
``p``, ``dt``), not its class: analysis/ does not import control/ (control reads analysis)."""

from __future__ import annotations

import numpy as np

from .linear_form import LinearForm, acc_form, cacc_form, flatbed_form, plexe_consensus_form, ploeg_form

PLEXE_LAWS = ("cacc", "ploeg", "flatbed", "acc", "consensus")


def plexe_form(name: str, p: dict, links, lag, dt: float) -> LinearForm:
    """name: one of PLEXE_LAWS; p: parameter name -> (N,) array (or a number for every vehicle)."""
    commanded = np.asarray(p.get("use_controller_acceleration", 1.0)) > 0.5
    if name == "cacc":
        return cacc_form(links, lag, p["c1"], p["xi"], p["omega_n"], commanded)
    if name == "flatbed":
        return flatbed_form(links, lag, p["flatbed_ka"], p["flatbed_kv"], p["flatbed_kp"], p["flatbed_h"])
    if name == "ploeg":
        return ploeg_form(links, lag, p["ploeg_h"], p["ploeg_kp"], p["ploeg_kd"], commanded)
    if name == "acc":
        return acc_form(links, lag, p["acc_headway"], p["acc_lambda"])
    if name == "consensus":
        return plexe_consensus_form(links, lag, p["consensus_b"], p["consensus_h"], p["consensus_k_first"],
                                    p["consensus_k_leader"], p["consensus_k_neighbour"], dt)
    raise ValueError(f"no PLEXE law {name!r} (one of {', '.join(PLEXE_LAWS)})")
