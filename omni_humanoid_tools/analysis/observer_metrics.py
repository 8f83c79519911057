"""The observer metrics of a recorded run (``observer`` of ``metrics.json``).

The observer's estimate against ``/sim/ground_truth``, sample by sample;
:mod:`omni_humanoid_tools.analysis.metrics` composes the tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_tools.analysis.metric import Metric, by_key, largest, rms
from omni_humanoid_tools.analysis.run_data import RunData, nearest_indices


@dataclass(frozen=True)
class ObserverErrors:
    """Observer minus ground truth at each observer sample (nearest truth sample in time)."""

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    yaw_rad: FloatArray


def observer_errors(run: RunData, window_s: tuple[float, float] | None = None
                    ) -> ObserverErrors | None:
    """The observer's errors inside the ground-truth span, or inside ``window_s`` (s, stamp
    clock) within it; None without /observer/odom there."""
    obs, truth = run.observer, run.truth
    if obs is None:
        return None
    first, last = truth.t_s[0], truth.t_s[-1]
    if window_s is not None:
        first, last = max(first, window_s[0]), min(last, window_s[1])
    inside = (obs.t_s >= first) & (obs.t_s <= last)
    if not inside.any():
        return None
    k = nearest_indices(truth.t_s, obs.t_s[inside])
    return ObserverErrors(obs.t_s[inside], obs.x_m[inside] - truth.x_m[k],
                          obs.y_m[inside] - truth.y_m[k],
                          wrap_angle(obs.yaw_rad[inside] - truth.yaw_rad[k]))


OBSERVER_METRICS: tuple[Metric[ObserverErrors], ...] = (
    Metric("samples", "", "observer samples compared", lambda e: len(e.t_s)),
    Metric("x_rms_m", "m", "RMS error of x", lambda e: rms(e.x_m)),
    Metric("x_max_m", "m", "max abs error of x", lambda e: largest(np.abs(e.x_m))),
    Metric("y_rms_m", "m", "RMS error of y", lambda e: rms(e.y_m)),
    Metric("y_max_m", "m", "max abs error of y", lambda e: largest(np.abs(e.y_m))),
    Metric("position_rms_m", "m", "RMS of the planar position error",
           lambda e: rms(np.hypot(e.x_m, e.y_m)), "observer RMS position error"),
    Metric("yaw_rms_rad", "rad", "RMS yaw error (wrapped)", lambda e: rms(e.yaw_rad),
           "observer RMS yaw error"),
    Metric("yaw_max_rad", "rad", "max abs yaw error (wrapped)",
           lambda e: largest(np.abs(e.yaw_rad))),
)


OBSERVER = by_key(OBSERVER_METRICS)
