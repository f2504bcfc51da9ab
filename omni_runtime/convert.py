"""Conversions between ROS message types and the cores' plain floats (planar poses)."""

from __future__ import annotations

import math

from geometry_msgs.msg import Quaternion

__all__ = ["quaternion_to_yaw", "set_yaw", "yaw_to_quaternion"]


def set_yaw(q: Quaternion, yaw: float) -> None:
    """A new message's own identity quaternion turned into a rotation about +z by ``yaw`` rad,
    in place: a node filling a message it builds needs no second Quaternion to copy in."""
    q.z = math.sin(yaw / 2.0)
    q.w = math.cos(yaw / 2.0)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about +z by ``yaw`` rad."""
    q = Quaternion()
    set_yaw(q, yaw)
    return q


def quaternion_to_yaw(q: Quaternion) -> float:
    """Yaw (rotation about +z) of ``q``, in (-pi, pi]."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
