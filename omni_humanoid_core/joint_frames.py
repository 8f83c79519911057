"""The frames of the URDF's moving joints: what robot_state_publisher computes.

:func:`parse_joints` reads every ``<joint>`` of a URDF text once (type, parent, child,
``<origin xyz rpy>``, ``<axis>``); :class:`JointFrames` keeps the moving ones (revolute,
continuous, prismatic) and, for a set of joint positions (a /joint_states), gives each
one's ``parent -> child`` transform (docs/design.md "Frames and units"):

* revolute and continuous: ``origin * rotation(axis, q)``: the child at the origin's
  translation, turned by the origin's ``rpy`` and then by ``q`` rad about the axis (in
  the joint frame);
* prismatic: ``origin * translation(axis q)``: the child moved ``q`` m along the axis,
  unrotated.

The URDF's fixed joints are :func:`omni_humanoid_core.frames.fixed_frames` (/tf_static);
this module gives /tf the rest. Pure Python: a node packs the transforms into messages.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

from omni_humanoid_core.frames import (
    FrameError,
    Quat,
    Transform,
    Vec3,
    quaternion_multiply,
    rotate,
    rpy_quaternion,
)

#: The joint types a position moves (URDF ``type``).
MOVING_TYPES: tuple[str, ...] = ("revolute", "continuous", "prismatic")
#: Every joint type this module reads; ``floating`` and ``planar`` are refused.
KNOWN_TYPES: tuple[str, ...] = (*MOVING_TYPES, "fixed")


@dataclass(frozen=True)
class Joint:
    """One URDF joint.

    Attributes:
        name: joint name.
        kind: URDF type: revolute, continuous, prismatic or fixed.
        parent: parent link.
        child: child link.
        xyz: ``<origin xyz>`` (m), the child frame's origin in the parent at q = 0.
        rpy: ``<origin rpy>`` (rad), its rotation ``Rz(yaw) Ry(pitch) Rx(roll)``.
        axis: unit ``<axis xyz>`` in the joint frame (URDF default: x).
    """

    name: str
    kind: str
    parent: str
    child: str
    xyz: Vec3
    rpy: Vec3
    axis: Vec3


def _triple(text: str | None, default: Vec3, what: str) -> Vec3:
    if text is None:
        return default
    parts = text.split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise FrameError(f"{what}: {text!r} is not three finite numbers")
    return (values[0], values[1], values[2])


def parse_joints(urdf_text: str) -> list[Joint]:
    """Every ``<joint>`` of ``urdf_text``, in document order.

    Example:
        >>> urdf = ('<robot name="r"><link name="a"/><link name="b"/>'
        ...         '<joint name="j" type="continuous"><parent link="a"/><child link="b"/>'
        ...         '<origin xyz="0 0 1"/><axis xyz="0 0 2"/></joint></robot>')
        >>> parse_joints(urdf)[0].axis
        (0.0, 0.0, 1.0)

    Raises:
        FrameError: text that is no XML, a joint without a name, parent or child, an
            unknown type, a malformed triple or a zero axis.
    """
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise FrameError(f"URDF: not XML: {exc}") from None
    joints = []
    for element in root.iter("joint"):
        name = element.get("name", "")
        kind = element.get("type", "")
        parent, child = element.find("parent"), element.find("child")
        parent_link = "" if parent is None else parent.get("link", "")
        child_link = "" if child is None else child.get("link", "")
        if not name or not parent_link or not child_link:
            raise FrameError(f"URDF joint {name!r}: needs a name, a parent and a child link")
        if kind not in KNOWN_TYPES:
            raise FrameError(f"URDF joint {name!r}: type {kind!r} is not one of "
                             f"{list(KNOWN_TYPES)}")
        origin, axis_el = element.find("origin"), element.find("axis")
        xyz = _triple(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0),
                      f"joint {name!r} origin xyz")
        rpy = _triple(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0),
                      f"joint {name!r} origin rpy")
        axis = _triple(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0),
                       f"joint {name!r} axis")
        norm = math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
        if norm < 1e-12:
            raise FrameError(f"URDF joint {name!r}: zero axis")
        joints.append(Joint(name, kind, parent_link, child_link, xyz, rpy,
                            (axis[0] / norm, axis[1] / norm, axis[2] / norm)))
    return joints


def joint_transform(joint: Joint, position: float, stamp_ns: int = 0) -> Transform:
    """``joint.parent -> joint.child`` at ``position`` (rad, or m for a prismatic joint).

    Example:
        >>> j = Joint("j", "continuous", "a", "b", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0),
        ...           (0.0, 0.0, 1.0))
        >>> [round(v, 12) for v in joint_transform(j, math.pi).rotation_xyzw]
        [0.0, 0.0, 1.0, 0.0]
    """
    return _Moving(joint).transform(position, int(stamp_ns))


class _Moving:
    """One moving joint with its origin quaternion worked out once."""

    __slots__ = ("axis", "joint", "origin_q", "prismatic")

    def __init__(self, joint: Joint) -> None:
        if joint.kind not in MOVING_TYPES:
            raise FrameError(f"joint {joint.name!r}: a {joint.kind} joint does not move")
        self.joint = joint
        self.origin_q: Quat = rpy_quaternion(*joint.rpy)
        self.prismatic = joint.kind == "prismatic"
        self.axis = joint.axis

    def transform(self, position: float, stamp_ns: int) -> Transform:
        j = self.joint
        if not math.isfinite(position):
            raise FrameError(f"joint {j.name!r}: position {position} is not finite")
        ax, ay, az = self.axis
        if self.prismatic:
            moved = rotate(self.origin_q, (ax * position, ay * position, az * position))
            return Transform(j.parent, j.child, stamp_ns,
                             (j.xyz[0] + moved[0], j.xyz[1] + moved[1], j.xyz[2] + moved[2]),
                             self.origin_q)
        s, c = math.sin(0.5 * position), math.cos(0.5 * position)
        return Transform(j.parent, j.child, stamp_ns, j.xyz,
                         quaternion_multiply(self.origin_q, (ax * s, ay * s, az * s, c)))


class JointFrames:
    """The URDF's moving joints, ready to turn joint positions into transforms.

    Args:
        joints: the URDF's joints (:func:`parse_joints`); fixed ones are left out.
    """

    def __init__(self, joints: Sequence[Joint]) -> None:
        self._moving = {j.name: _Moving(j) for j in joints if j.kind in MOVING_TYPES}

    @classmethod
    def from_urdf(cls, urdf_text: str) -> JointFrames:
        """The moving joints of a URDF text (raises :class:`FrameError` as
        :func:`parse_joints`)."""
        return cls(parse_joints(urdf_text))

    @property
    def joints(self) -> tuple[Joint, ...]:
        """The moving joints, in URDF order."""
        return tuple(m.joint for m in self._moving.values())

    def transforms(self, stamp_ns: int, names: Sequence[str],
                   positions: Sequence[float]) -> list[Transform]:
        """Each named joint's transform at its position, stamped ``stamp_ns``, in the
        order of ``names`` (a joint the names leave out gets none, as with
        robot_state_publisher).

        Raises:
            FrameError: names and positions of different lengths, a name that is no
                moving joint of the URDF, or a non-finite position.
        """
        if len(names) != len(positions):
            raise FrameError(f"{len(names)} joint names but {len(positions)} positions")
        stamp = int(stamp_ns)
        out = []
        for name, position in zip(names, positions, strict=True):
            moving = self._moving.get(name)
            if moving is None:
                raise FrameError(f"joint {name!r} is no moving joint of the URDF")
            out.append(moving.transform(float(position), stamp))
        return out
