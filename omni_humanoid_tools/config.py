"""The tools' node parameters: the recorder's (config/recorder.yaml), the Foxglove bridge's
(config/foxglove_bridge.yaml) and their checks.

:class:`RecorderConfig` with the checks of its ``topics`` (:func:`select_topics`) and
``custom_data`` (:func:`parse_custom_data`). No rclpy here: the harness reads the defaults
without loading it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from omni_humanoid_core.param_schema import LockstepParam, NodeConfig, ParameterError, param
from omni_humanoid_core.run_end import RunEndParam
from omni_humanoid_ros.topics import ALL_TOPICS, Topic
from omni_humanoid_tools.bag.mcap_file import COMPRESSIONS, DEFAULT_CHUNK_SIZE
from omni_humanoid_tools.bag.writer import MIN_SPLIT_SIZE


@dataclass(frozen=True, kw_only=True)
class RecorderConfig(LockstepParam, RunEndParam):
    """The recorder's parameters, as docs/recording.md#the-recorder lists them."""

    output: str = param(
        "", "Bag directory to create (required); an existing one is refused", in_file=False)
    topics: tuple[str, ...] = param(
        tuple(t.name for t in ALL_TOPICS),
        "Topics to record, each a name from the package's topic table (default: all)")
    chunk_size_bytes: int = param(
        DEFAULT_CHUNK_SIZE, "MCAP chunk size in bytes before a chunk is closed",
        4096, 64 * 1024 * 1024)
    poll_period_s: float = param(
        0.02, "Take every waiting message this often (s of wall time); the subscriptions' "
        "queues hold what arrives in between", 0.001, 1.0)
    flush_period_s: float = param(
        1.0, "Close the open chunk and flush to the OS this often (s): the most a SIGKILL "
        "loses", 0.05, 60.0)
    compression: str = param("none", "MCAP chunk compression: none, lz4 or zstd")
    queue_depth: int = param(
        1000, "Subscription history depth of best-effort topics (messages)", 1, 1_000_000)
    max_bag_size: int = param(
        0, "Split the bag (ros2 bag record --max-bag-size): a message starts a new storage "
        "file once the current one holds this many bytes (closed chunks); 0: no splitting, "
        f"else at least {MIN_SPLIT_SIZE}", 0, 10**12)
    max_bag_duration: int = param(
        0, "Split the bag (ros2 bag record --max-bag-duration): a message logged more than "
        "this many seconds after the current storage file's first starts a new file; 0: no "
        "splitting by time", 0, 10**7)
    lockstep_hold_s: float = param(
        1.0, "Lockstep: hold each message until /clock is this far past its stamp (s of sim "
        "time), then write in stamp order (docs/recording.md); a SIGKILL loses this much more",
        0.02, 60.0)
    tf: bool = param(
        True, "Write /tf and /tf_static (tf2_msgs/TFMessage) into the bag, built from each "
        "recorded /observer/odom, /sim/ground_truth and /joint_states (each moving joint of "
        "the URDF) by the frames modules (when one is recorded); /tf_static once, before "
        "the first message")
    custom_data: str = param(
        "", "Free metadata as comma-separated key=value pairs, e.g. 'operator=ana,seed=0'",
        in_file=False)
    controller: str = param(
        "", "Controller of the run (cascade or pid), kept in custom_data", in_file=False)
    scenario: str = param("", "Scenario name of the run, kept in custom_data", in_file=False)

    def __post_init__(self) -> None:
        if not self.output:
            raise ParameterError("parameter 'output' (the bag directory to create) is required")
        if self.compression not in COMPRESSIONS:
            raise ParameterError(
                f"parameter 'compression' must be one of {sorted(COMPRESSIONS)}, "
                f"got {self.compression!r}")
        if 0 < self.max_bag_size < MIN_SPLIT_SIZE:
            raise ParameterError(
                f"parameter 'max_bag_size' must be 0 (no splitting) or at least "
                f"{MIN_SPLIT_SIZE} bytes, got {self.max_bag_size}")
        select_topics(list(self.topics))
        parse_custom_data(self.custom_data)

    @property
    def all_custom_data(self) -> dict[str, str]:
        """``custom_data`` with the controller and scenario added."""
        data = parse_custom_data(self.custom_data)
        for key, value in (("controller", self.controller), ("scenario", self.scenario)):
            if value:
                data[key] = value
        return data


@dataclass(frozen=True, kw_only=True)
class FoxgloveBridgeConfig(NodeConfig):
    """The foxglove_bridge's parameters (docs/design.md "Live view")."""

    host: str = param(
        "127.0.0.1", "Interface the websocket server binds (an IP address); foxglove-sdk has "
        "no authentication, so anything but a loopback address exposes every topic, the TF "
        "and the URDF to whoever reaches it (docs/security.md)")
    port: int = param(8765, "TCP port of the websocket server (0: any free port)", 0, 65535)
    poll_period_s: float = param(
        0.02, "Take and forward every waiting message this often (s of wall time)",
        0.001, 1.0)
    queue_depth: int = param(
        10, "Subscription history depth (best effort, keep last: the bridge may drop, the "
        "control chain never waits for it) (messages)", 1, 10_000)
    latched_period_s: float = param(
        1.0, "Send /tf_static and the newest /robot_description and /goal_path again this "
        "often, for clients that connect late (s of wall time)", 0.1, 60.0)

    def __post_init__(self) -> None:
        if not self.host.strip():
            raise ParameterError("parameter 'host' must be an IP address, got ''")


def parse_custom_data(text: str) -> dict[str, str]:
    """``'a=1,b=x'`` as ``{'a': '1', 'b': 'x'}``.

    Raises:
        ParameterError: an entry without ``=`` or with an empty key.
    """
    result: dict[str, str] = {}
    for entry in (e.strip() for e in text.split(",")):
        if not entry:
            continue
        key, sep, value = entry.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"parameter 'custom_data': {entry!r} is not key=value")
        result[key.strip()] = value.strip()
    return result


def select_topics(names: Sequence[str]) -> list[Topic]:
    """The table entries of ``names``, in the given order.

    Raises:
        ParameterError: an unknown or repeated name, or an empty list.
    """
    table = {t.name: t for t in ALL_TOPICS}
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ParameterError(
            f"parameter 'topics': unknown {unknown}; known topics: {sorted(table)}"
        )
    if len(set(names)) != len(names) or not names:
        raise ParameterError("parameter 'topics' must list each topic once, and at least one")
    return [table[n] for n in names]
