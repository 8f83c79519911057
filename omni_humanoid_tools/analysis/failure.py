"""How a run failed, from its bag alone: the failure column of ``compare --markdown``.

A run fails when it did not reach every goal it was sent (cancelled goals aside), or when a
goal it announced reached was truly farther from the goal than the run's tolerance (a false
reach: the observer's error took more than the share of the tolerance the controller leaves
it). :func:`classify_failure` names the cause from the run's metrics and its
:class:`RunEnvelope`; for the goals left unreached the first rule that holds wins:

1. **diverged**: the ground truth left the goal workspace, is not finite, or its peak speed
   exceeded :data:`DIVERGED_SPEED_FACTOR` times the planar velocity limit;
2. **never moved**: its peak speed stayed below :data:`NEVER_MOVED_MPS`;
3. **timeout**: it moved, within bounds, and the run ended with goals left.

False reaches are added to any of these (or are the whole failure when every goal was
announced). The tolerance and the workspace are the goal node's parameters in the run
directory's ``params.yaml`` (``position_loop``, or ``pid_baseline`` for the PID), else the
``/**`` defaults of the shipped config/cascade.yaml.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from omni_humanoid_core.goals import Workspace
from omni_humanoid_core.robot_config import default_robot_config_path
from omni_humanoid_tools.analysis.run_data import (
    DEFAULT_LIMITS_FILE,
    RUN_PARAMS_FILE,
    RunData,
    node_parameters,
)

#: A run whose peak ground-truth speed exceeds this many times the planar velocity limit
#: (the hypotenuse of the x and y ``max_velocity``) diverged.
DIVERGED_SPEED_FACTOR = 1.5
#: A run whose peak ground-truth speed stays below this never moved (m/s); the loops'
#: dither at rest is far below it, the slowest segment of a route far above.
NEVER_MOVED_MPS = 0.05
#: The node holding the goal parameters of each controller.
GOAL_NODES = {"cascade": "position_loop", "pid": "pid_baseline"}


@dataclass(frozen=True)
class RunEnvelope:
    """What the failure rules compare a run with.

    Attributes:
        tolerance_m: the goal tolerance the run was given (m); None if unknown.
        workspace: the accepted goal bounds in odom (m); None if unknown.
        speed_limit_mps: the planar velocity limit, hypot of the x and y limits (m/s).
        extent_m: (x_min, x_max, y_min, y_max) of the ground-truth positions (m).
    """

    tolerance_m: float | None
    workspace: Workspace | None
    speed_limit_mps: float | None
    extent_m: tuple[float, float, float, float]


def _goal_parameters(run_dir: Path, controller: str) -> dict[str, Any]:
    """The goal node's parameters from params.yaml, else from the shipped defaults."""
    node = GOAL_NODES.get(controller, GOAL_NODES["cascade"])
    for path in (run_dir / RUN_PARAMS_FILE,
                 default_robot_config_path().parent / DEFAULT_LIMITS_FILE):
        try:
            params = node_parameters(yaml.safe_load(path.read_text(encoding="utf-8")), node)
        except (OSError, yaml.YAMLError):
            continue
        if "goal_tolerance_m" in params:
            return params
    return {}


def _workspace(value: Any) -> Workspace | None:
    try:
        x_min, x_max, y_min, y_max = (float(v) for v in value)
        return Workspace(x_min, x_max, y_min, y_max)
    except (TypeError, ValueError):
        return None


def run_envelope(run: RunData, run_dir: str | Path) -> RunEnvelope:
    """The envelope of a loaded run whose bag is (or is in) ``run_dir``."""
    path = Path(run_dir)
    params = _goal_parameters(path if path.is_dir() else path.parent, run.controller)
    tolerance = params.get("goal_tolerance_m")
    limits = run.limits
    truth = run.truth
    return RunEnvelope(
        float(tolerance) if isinstance(tolerance, int | float) else None,
        _workspace(params.get("workspace")),
        None if limits is None else math.hypot(*limits.max_velocity[:2]),
        (float(np.min(truth.x_m)), float(np.max(truth.x_m)),
         float(np.min(truth.y_m)), float(np.max(truth.y_m))))


def _diverged(metrics: Mapping[str, Any], envelope: RunEnvelope) -> str | None:
    x_min, x_max, y_min, y_max = envelope.extent_m
    if not all(math.isfinite(v) for v in envelope.extent_m):
        return "diverged: non-finite ground truth"
    ws = envelope.workspace
    if ws is not None and not (ws.contains(x_min, y_min) and ws.contains(x_max, y_max)):
        return (f"diverged: left the workspace (ground truth spans x {x_min:.2f} to "
                f"{x_max:.2f} m, y {y_min:.2f} to {y_max:.2f} m)")
    peak, limit = metrics.get("peak_speed_mps"), envelope.speed_limit_mps
    if peak is not None and not math.isfinite(peak):
        return "diverged: non-finite ground-truth speed"
    if peak is not None and limit is not None and peak > DIVERGED_SPEED_FACTOR * limit:
        return (f"diverged: peak speed {peak:.2f} m/s above {DIVERGED_SPEED_FACTOR:g} x "
                f"the {limit:.2f} m/s limit")
    return None


def _unreached(metrics: Mapping[str, Any], envelope: RunEnvelope, reached: int,
               active: int) -> str:
    diverged = _diverged(metrics, envelope)
    if diverged is not None:
        return diverged
    peak = metrics.get("peak_speed_mps")
    if peak is not None and peak < NEVER_MOVED_MPS:
        return f"never moved (peak speed {peak * 1e3:.1f} mm/s)"
    return f"timeout: {reached}/{active} reached"


def false_reaches(metrics: Mapping[str, Any], tolerance_m: float | None
                  ) -> list[tuple[int, float]]:
    """(goal index, true final error m) of each goal announced reached beyond the tolerance.

    Example:
        >>> false_reaches({"goals": [{"index": 1, "reached": True, "final_error_m": 0.004},
        ...                          {"index": 2, "reached": True, "final_error_m": 0.013}]},
        ...               0.01)
        [(2, 0.013)]
    """
    if tolerance_m is None:
        return []
    return [(int(g["index"]), float(g["final_error_m"])) for g in metrics.get("goals") or []
            if g.get("reached") and g.get("final_error_m") is not None
            and g["final_error_m"] > tolerance_m]


def classify_failure(metrics: Mapping[str, Any], envelope: RunEnvelope) -> str | None:
    """How the run failed, as one line (module docstring); None if it did not fail.

    Args:
        metrics: the run's metrics (:func:`metrics.compute_metrics` or metrics.json);
            keys it lacks count as unknown.
        envelope: the run's tolerance, workspace, speed limit and extent.
    """
    goals = metrics.get("goals") or []
    if not goals:
        return "no goal was sent"
    active = sum(not g.get("cancelled") for g in goals)
    reached = sum(bool(g.get("reached")) for g in goals)
    causes = [] if reached >= active else [_unreached(metrics, envelope, reached, active)]
    false = false_reaches(metrics, envelope.tolerance_m)
    if false:
        causes.append("false reach: " + "; ".join(
            f"goal {index} announced with a true error of {error * 1e3:.1f} mm"
            for index, error in false))
    return "; ".join(causes) or None
