"""A node started with a bad parameter stops at once: exit code 2 and one line naming it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


@pytest.mark.parametrize(("override", "expected"), [
    ("position_rate_hz:=5", "a float parameter: give it a decimal point, as in 5.0"),
    ("position_rate_hz:=1000.0", "out of range Min: 1.0, Max: 100.0"),
    ("position_rate_hz:=fast", "of type 'STRING', expecting type 'DOUBLE'"),
    ("position_rate_hz:=60.0", "loop rates must satisfy position < velocity < acceleration"),
])
def test_a_bad_parameter_exits_2_with_one_line(override: str, expected: str) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(90 + os.getpid() % 9),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.run(
        [sys.executable, "-m", "omni_humanoid_control.position_loop_node", "--ros-args",
         "-p", override], env=env, capture_output=True, text=True, timeout=60, check=False)
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert len(errors) == 1 and "position_rate_hz" in errors[0] and expected in errors[0]
