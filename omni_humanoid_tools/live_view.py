"""What the foxglove_bridge serves, without rclpy: channel schemas, assets, the bind check.

* :func:`channel_schema`: each topic of the table as a Foxglove channel of raw CDR
  (message encoding ``cdr``) with its ``ros2msg`` schema, the full text a rosbag2 MCAP
  holds (:func:`omni_humanoid_tools.bag.message_definitions.full_text`);
* :class:`AssetServer`: the ``package://omni_humanoid/urdf/...`` files a client may
  fetch (the URDF the 3D panel draws), and nothing else of the disk;
* :func:`exposure_warning`: what binding an interface other than loopback exposes
  (foxglove-sdk has no authentication; docs/security.md).
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from pathlib import Path

from omni_humanoid_core.robot_config import default_robot_config_path
from omni_humanoid_ros.topics import Topic
from omni_humanoid_tools.bag.message_definitions import full_text, normalize_type

PACKAGE = "omni_humanoid"
#: The URDF a layout loads: ``package://`` URIs are fetched from the bridge.
URDF_URI = f"package://{PACKAGE}/urdf/omni_humanoid.urdf"
#: The folders of the package's share directory whose files are served as assets.
ASSET_DIRS = ("urdf",)


@dataclass(frozen=True)
class ChannelSchema:
    """A channel's message encoding and schema (name, encoding, text)."""

    message_encoding: str
    name: str
    encoding: str
    data: bytes


def channel_schema(topic: Topic) -> ChannelSchema:
    """The raw-CDR channel of ``topic``: schema ``pkg/msg/Type`` in ``ros2msg`` full text.

    Example:
        >>> from omni_humanoid_ros.topics import WHEEL_CMD
        >>> schema = channel_schema(WHEEL_CMD)
        >>> (schema.message_encoding, schema.name, schema.encoding)
        ('cdr', 'sensor_msgs/msg/JointState', 'ros2msg')
    """
    name = normalize_type(topic.type)
    return ChannelSchema("cdr", name, "ros2msg", full_text(name).encode("utf-8"))


def share_dir() -> Path:
    """The package's share directory (the checkout, or ``share/omni_humanoid``)."""
    return default_robot_config_path().parent.parent


class AssetServer:
    """Answers a client's asset fetch: a file of :data:`ASSET_DIRS`, or None.

    Args:
        root: the share directory (default :func:`share_dir`).
    """

    def __init__(self, root: Path | None = None) -> None:
        self.root = (root or share_dir()).resolve()
        self.fetched = 0
        self.refused = 0

    def path(self, uri: str) -> Path | None:
        """The file ``uri`` names, if it is one the bridge serves.

        ``package://omni_humanoid/<dir>/<file>`` with ``<dir>`` in :data:`ASSET_DIRS`; no
        other package, scheme, folder or ``..`` escape.

        Example:
            >>> AssetServer().path(URDF_URI).name
            'omni_humanoid.urdf'
            >>> AssetServer().path("package://omni_humanoid/config/../../etc/passwd") is None
            True
        """
        prefix = f"package://{PACKAGE}/"
        if not uri.startswith(prefix):
            return None
        relative = uri[len(prefix):]
        candidate = (self.root / relative).resolve()
        allowed = [(self.root / d).resolve() for d in ASSET_DIRS]
        if not any(candidate.parent == d for d in allowed) or not candidate.is_file():
            return None
        return candidate

    def __call__(self, uri: str) -> bytes | None:
        """The bytes of the asset ``uri`` (foxglove-sdk's asset handler), or None."""
        path = self.path(uri)
        if path is None:
            self.refused += 1
            return None
        self.fetched += 1
        return path.read_bytes()


def is_loopback(host: str) -> bool:
    """True for a loopback address (``127.0.0.0/8``, ``::1``) or ``localhost``.

    Example:
        >>> is_loopback("127.0.0.1"), is_loopback("::1"), is_loopback("0.0.0.0")
        (True, True, False)
    """
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip()).is_loopback
    except ValueError:
        return False


def exposure_warning(host: str, port: int) -> str | None:
    """The WARN to log when ``host`` is not loopback, else None."""
    if is_loopback(host):
        return None
    return (f"foxglove_bridge binds {host}:{port}, not a loopback address: anyone who can "
            f"reach it sees every topic, the TF and the URDF, without authentication "
            f"(foxglove-sdk has none); bind 127.0.0.1 unless that is intended")
