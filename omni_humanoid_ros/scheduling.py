"""The Linux scheduling policy of a node process, named by an environment variable.

``omni-humanoid run`` starts every node with ``OMNI_HUMANOID_SCHED_POLICY=batch``;
:func:`omni_humanoid_ros.node_main.run_nodes` applies it before ``rclpy.init``. The same
works for a node started by hand: ``OMNI_HUMANOID_SCHED_POLICY=batch ros2 run ...`` (or
``chrt --batch 0 ros2 run ...``). No rclpy import here: the harness CLI reads the names.
"""

from __future__ import annotations

import os

#: The environment variable naming the Linux scheduling policy a node process runs under
#: (``omni-humanoid run`` sets ``batch``; unset leaves the policy the process started with).
SCHED_POLICY_ENV = "OMNI_HUMANOID_SCHED_POLICY"
#: Its values. ``batch`` (SCHED_BATCH) keeps a woken thread from preempting a running one
#: before its time slice: on 2 cores the stack's 250 Hz chain otherwise preempts itself
#: about 4800 times a second (measured on four_points), each costing cache refills.
SCHED_POLICIES = {"other": "SCHED_OTHER", "batch": "SCHED_BATCH"}


def apply_sched_policy(value: str | None) -> str | None:
    """Put every thread of this process under the policy named ``value`` (None: leave it).

    Call it before ``rclpy.init``: the DDS threads created after it inherit the policy.
    Returns the policy's name (``SCHED_BATCH``), or None if ``value`` is None.

    Raises:
        ValueError: ``value`` is not a key of :data:`SCHED_POLICIES`.
    """
    if value is None:
        return None
    if value not in SCHED_POLICIES:
        raise ValueError(f"{SCHED_POLICY_ENV}={value!r}: expected one of "
                         f"{', '.join(SCHED_POLICIES)}")
    name = SCHED_POLICIES[value]
    policy, param = getattr(os, name), os.sched_param(0)
    for tid in os.listdir("/proc/self/task"):  # numpy's import may have started threads
        try:
            os.sched_setscheduler(int(tid), policy, param)
        except ProcessLookupError:  # the thread ended meanwhile
            continue
    return name
