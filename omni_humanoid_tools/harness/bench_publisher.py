"""The publisher of ``omni-humanoid bench recorder``: every named topic at one rate.

``python -m omni_humanoid_tools.harness.bench_publisher --rate HZ --duration S TOPIC...``
publishes a default message of each topic's type (header stamped with the wall clock) at
``HZ`` for ``S`` seconds, waits for the subscribers to match first, and prints the count
sent per topic as JSON on stdout.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence

import rclpy
from rclpy.signals import SignalHandlerOptions

from omni_humanoid_ros.conversions import ns_to_stamp
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_ros.topics import ALL_TOPICS, message_class

#: Wall time to wait for the recorder's subscriptions to match (s).
MATCH_TIMEOUT_S = 20.0


def main(argv: Sequence[str] | None = None) -> int:
    """Publish, then print ``{topic: count}``."""
    parser = argparse.ArgumentParser(prog="bench_publisher")
    parser.add_argument("--rate", type=float, required=True)
    parser.add_argument("--duration", type=float, required=True)
    parser.add_argument("topics", nargs="+")
    args = parser.parse_args(argv)
    table = {t.name: t for t in ALL_TOPICS}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = LeanNode("bench_publisher")
    publishers = {name: node.publisher(table[name]) for name in args.topics}
    deadline = time.monotonic() + MATCH_TIMEOUT_S
    while (any(p.get_subscription_count() < 1 for p in publishers.values())
           and time.monotonic() < deadline):
        time.sleep(0.05)
    time.sleep(1.0)  # discovery is asymmetric: let the recorder's side match too
    messages = {name: message_class(table[name].type)() for name in args.topics}
    sent = dict.fromkeys(args.topics, 0)
    period = 1.0 / args.rate
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < args.duration:
        stamp = ns_to_stamp(time.time_ns())
        for name, msg in messages.items():
            if hasattr(msg, "header"):
                msg.header.stamp = stamp
            publishers[name].publish(msg)
            sent[name] += 1
        k += 1
        time.sleep(max(0.0, start + k * period - time.monotonic()))
    time.sleep(0.5)
    print(json.dumps(sent))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
