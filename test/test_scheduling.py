"""The scheduling policy a node process runs under (``omni_humanoid_ros.scheduling``).

The harness's live test (test_closed_loop.py, the SIGINT run) checks that every thread of
every node of a run is under SCHED_BATCH.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from omni_humanoid_ros.scheduling import SCHED_POLICY_ENV, apply_sched_policy


def test_unset_leaves_the_policy_alone() -> None:
    before = os.sched_getscheduler(0)
    assert apply_sched_policy(None) is None
    assert os.sched_getscheduler(0) == before


def test_a_bad_policy_name_is_refused_with_the_choices() -> None:
    with pytest.raises(ValueError, match=r"OMNI_HUMANOID_SCHED_POLICY='fifo'.*other, batch"):
        apply_sched_policy("fifo")


def test_batch_reaches_the_threads_started_before_and_after() -> None:
    # In a child process: the policy would otherwise stay on pytest's threads.
    script = textwrap.dedent("""
        import os, threading
        from omni_humanoid_ros.scheduling import apply_sched_policy
        gate = threading.Event()
        before = threading.Thread(target=gate.wait)
        before.start()
        name = apply_sched_policy("batch")
        after = threading.Thread(target=gate.wait)
        after.start()
        policies = {int(t): os.sched_getscheduler(int(t)) for t in os.listdir("/proc/self/task")}
        gate.set()
        print(name, len(policies), sorted(set(policies.values())) == [os.SCHED_BATCH])
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True, timeout=60).stdout.split()
    assert out[0] == "SCHED_BATCH"
    assert int(out[1]) >= 3
    assert out[2] == "True"


def test_a_node_with_a_bad_policy_exits_2_naming_the_variable() -> None:
    env = dict(os.environ, **{SCHED_POLICY_ENV: "realtime"})
    proc = subprocess.run([sys.executable, "-m", "omni_humanoid_sim.encoders_node"], env=env,
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    assert "OMNI_HUMANOID_SCHED_POLICY='realtime'" in proc.stderr
    assert "Traceback" not in proc.stderr
