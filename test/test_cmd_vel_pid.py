"""/cmd_vel on the PID baseline's stack: the same command, ramp and timeout as the cascade's
(``test_cmd_vel.py``), sent through the inverse kinematics as /wheel_cmd."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from test_cmd_vel import Stack, forward_and_stop, started

pytestmark = pytest.mark.integration

#: Without lower loops only the plant's wheel response lags the ramp (about 50 ms).
PLANT_LAG_S = 0.05


@pytest.fixture(scope="module")
def pid_stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    yield from started(Stack(tmp_path_factory.mktemp("cmd_vel_pid"), controller="pid"))


def test_pid_rejects_a_bad_command_and_follows_a_stream(pid_stack: Stack) -> None:
    before = pid_stack.counts()
    t0, start = pid_stack.watch.sim_time(), pid_stack.watch.position()
    pid_stack.stream(0.15, vx=math.nan)
    pid_stack.watch.spin_sim(0.5)
    moved = max(float(np.linalg.norm(s.xy - start)) for s in pid_stack.watch.truth_since(t0))
    print(f"pid, bad command: moved {1000 * moved:.2f} mm")
    assert moved < 0.001
    assert pid_stack.counts()["/cmd_vel non_finite"] > before.get("/cmd_vel non_finite", 0)
    forward_and_stop(pid_stack, PLANT_LAG_S)
