"""A metric component: the RMS jerk of each follower, a ride-comfort figure.

jerk_rms = sqrt(mean over followers and recorded instants of (da/dt)^2) [m/s^3], da/dt by
finite differences of the recorded acceleration; one value per run.
"""

from __future__ import annotations

import numpy as np

from platoonlab.components import Metric


class JerkRms(Metric):
    name = "jerk-rms"
    summary = "RMS jerk of the followers [m/s^3] (ride comfort)"

    def per_run(self, result) -> dict[str, np.ndarray]:
        accel = result.acceleration[:, :, 1:]  # (R, B, N-1)
        if accel.shape[0] < 2:
            return {"jerk_rms": np.full(accel.shape[1], np.nan)}
        jerk = np.diff(accel, axis=0) / np.diff(result.time)[:, None, None]
        return {"jerk_rms": np.sqrt(np.mean(jerk ** 2, axis=(0, 2)))}
