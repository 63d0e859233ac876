#!/usr/bin/env python
"""Closed form vs model (docs/network.md, "Validation"), run from the repository root:

    PYTHONPATH=src:. python benchmarks/closed_form_80211p.py

Closed form vs model: isolated link in the platoon loop (analytical level, compiled
engine, 20 runs x 1001 beacons) and isolated pair at the frame level (threshold and NIST,
1500 beacons per direction)."""
import math
import numpy as np
from scipy.special import gammaincc
from platoonlab.network.radio.analytical import pdr_exact, pdr_table
from platoonlab.network.radio.frame import line_experiment
from platoonlab.network.radio.params import Radio80211p
from tests.helpers import run
from tests.network.test_analytical import isolated_link, friis_dbm

print("| d [m] | closed form (F-1) | table | analytical level (20 x 1001 beacons) | frame level, threshold (2 x 1500) | NIST (A-2) | frame level, NIST (2 x 1500) |")
print("|---|---|---|---|---|---|---|")
for d in (150.0, 500.0, 1000.0, 1500.0, 2100.0, 2700.0, 3500.0):
    m = 1.5 if d < 80 else 0.75
    cf = gammaincc(m, m * 10 ** ((-93.0 - friis_dbm(d)) / 10))
    tab = pdr_table(Radio80211p()).at(np.array([d]))[0]
    st = run(isolated_link(d, runs=20)).radio
    ana = st.delivered[0] / st.sent[0]
    cells = []
    for em in ("threshold", "nist"):
        r = Radio80211p(level="frame", error_model=em)
        out = line_experiment(r, 2, d, 10.0, 151.0, seed=11, offsets=[0.0, 0.05])
        fr = (out["delivered"][1, 0] + out["delivered"][0, 1]) / (out["sent"][1, 0] + out["sent"][0, 1])
        cells.append((float(pdr_exact(r, np.array([d]))[0]), fr))
    print(f"| {d:g} | {cf:.4f} | {tab:.4f} | {ana:.4f} | {cells[0][1]:.4f} | {cells[1][0]:.4f} | {cells[1][1]:.4f} |")
