"""omni_runtime.fast_init: the fast constructor gives what rosidl's gives, for every message type
the stack uses, and rclpy's conversions through it keep every field."""

from __future__ import annotations

import array
import random
from typing import Any

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser import definition as d

from omni_runtime.fast_init import speed_up
from omni_runtime.messages import fill_message, message_class, message_types

PACKAGES = ("omni_msgs", "std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs",
            "builtin_interfaces", "diagnostic_msgs", "rosgraph_msgs", "tf2_msgs",
            "visualization_msgs", "rcl_interfaces")
TYPES = [cls for pkg in PACKAGES for cls in message_types(pkg)]


def _original(cls: Any) -> Any:
    msg = cls.__new__(cls)
    getattr(cls.__init__, "__wrapped__", cls.__init__)(msg)
    return msg


def _same_kinds(a: Any, b: Any, where: str) -> None:
    """Field by field, recursively: the same kinds of values (and array types)."""
    assert type(a) is type(b), where
    if isinstance(a, np.ndarray):
        assert (a.dtype, a.shape) == (b.dtype, b.shape), where
        assert (a == b).all(), where
    elif isinstance(a, array.array):
        assert (a.typecode, list(a)) == (b.typecode, list(b)), where
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same_kinds(x, y, f"{where}[{i}]")
    elif hasattr(type(a), "SLOT_TYPES"):
        for name in type(a).get_fields_and_field_types():
            _same_kinds(getattr(a, name), getattr(b, name), f"{where}.{name}")
    else:
        assert a == b, where


def _has_bytes(t: Any) -> bool:
    """Whether a type holds byte or char fields (``fill_message`` gives them ints, which rclpy
    does not read back as it took them: not a round trip to check)."""
    if isinstance(t, type):
        return any(_has_bytes(s) for s in getattr(t, "SLOT_TYPES", ()))
    if isinstance(t, d.BasicType):
        return t.typename in ("byte", "char", "octet")
    if isinstance(t, d.NamespacedType):
        return _has_bytes(message_class(t))
    if isinstance(t, d.AbstractNestedType):
        return _has_bytes(t.value_type)
    return False


def _mutable(msg: Any, where: str = "") -> list[tuple[str, Any]]:
    out = []
    for name in type(msg).get_fields_and_field_types():
        value = getattr(msg, name)
        if isinstance(value, (list, array.array, np.ndarray)) or hasattr(type(value),
                                                                       "SLOT_TYPES"):
            out.append((f"{where}.{name}", value))
        if hasattr(type(value), "SLOT_TYPES"):
            out += _mutable(value, f"{where}.{name}")
    return out


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: f"{c.__module__.split('.')[0]}/{c.__name__}")
def test_the_fast_constructor_gives_what_rosidl_gives(cls: Any) -> None:
    assert speed_up(cls), f"{cls.__name__} is left with rosidl's constructor"
    fast, ref = cls(), _original(cls)
    for name in cls.get_fields_and_field_types():  # the C getters read the field's own slot
        assert getattr(fast, name) is object.__getattribute__(fast, f"_{name}"), name
    assert fast == ref
    _same_kinds(fast, ref, cls.__name__)
    # (serialized bytes are not compared: rmw leaves the CDR padding unset)
    assert deserialize_message(serialize_message(fast), cls) == ref
    # nothing mutable is shared between two instances (nor with the class's defaults)
    other = cls()
    for (where, a), (_w, b) in zip(_mutable(fast), _mutable(other), strict=True):
        assert a is not b, f"{cls.__name__}{where} is shared"
    # keyword arguments take rosidl's path; a message taken by rclpy (convert_to_py, which
    # makes it with no arguments) keeps every field
    filled = fill_message(cls, random.Random(7))
    fields = list(cls.get_fields_and_field_types())
    assert cls(**{n: getattr(filled, n) for n in fields}) == filled
    if not _has_bytes(cls):
        assert deserialize_message(serialize_message(filled), cls) == filled


def test_setters_that_convert_still_convert() -> None:
    from omni_msgs.msg import LocalWorld, WorldObject
    from sensor_msgs.msg import JointState

    for cls in (JointState, LocalWorld, WorldObject):
        assert speed_up(cls)
    js = JointState()
    js.position = [1.0, 2.0]  # a sequence of doubles: into array.array('d')
    assert isinstance(js.position, array.array) and js.position.typecode == "d"
    js.name = names = ["a", "b"]  # a sequence of strings: stored as it is
    assert js.name is names
    w = WorldObject()
    w.covariance = [1.0, 2.0, 3.0, 4.0]  # a fixed array of doubles: into numpy
    assert isinstance(w.covariance, np.ndarray) and w.covariance.dtype == np.float64
    lw = LocalWorld()
    lw.obstacles = obstacles = [w]
    assert lw.obstacles is obstacles and lw.obstacles[0] is w
    lw.pose_confidence = 0.5
    assert lw.pose_confidence == 0.5


def test_a_class_laid_out_otherwise_is_left_alone() -> None:
    class NotAMessage:
        __slots__ = ("_x",)

        @classmethod
        def get_fields_and_field_types(cls) -> dict[str, str]:
            return {"y": "double"}

    assert not speed_up(NotAMessage)
    assert not speed_up(None)
    assert "_omni_fast_init" not in NotAMessage.__dict__
