"""Generic helpers over rosidl message classes: list a package's types, fill every field.

``fill_message`` gives every field of a message (recursively) a pseudo-random value from a seeded
generator, so a round-trip test can check that every field of every type survives DDS.
"""

from __future__ import annotations

import importlib
import inspect
import random
from typing import Any

from rosidl_parser import definition as d

__all__ = ["fill_message", "message_class", "message_types"]

_INT_RANGES = {
    "int8": (-128, 127), "uint8": (0, 255), "char": (0, 255), "octet": (0, 255),
    "byte": (0, 255), "int16": (-(2**15), 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1), "uint64": (0, 2**64 - 1),
}


def message_types(package: str) -> list[type]:
    """Every message class of ``package`` (e.g. ``omni_msgs``), sorted by name."""
    module = importlib.import_module(f"{package}.msg")
    return sorted(
        (c for _n, c in inspect.getmembers(module, inspect.isclass) if hasattr(c, "SLOT_TYPES")),
        key=lambda c: c.__name__,
    )


def message_class(t: d.NamespacedType) -> type:
    """The message class a rosidl field type names (``geometry_msgs/msg/Point`` -> Point)."""
    cls: type = getattr(importlib.import_module(".".join(t.namespaces)), t.name)
    return cls


def _value(t: Any, rng: random.Random) -> Any:
    if isinstance(t, d.BasicType):
        name = t.typename
        if name == "boolean":
            return rng.random() < 0.5
        if name in ("float", "double"):
            # float32 fields keep only what float32 can hold exactly
            return float(rng.randint(-10_000, 10_000)) / 64.0
        if name in _INT_RANGES:
            lo, hi = _INT_RANGES[name]
            return rng.randint(lo, hi)
        raise TypeError(f"unsupported basic type {name}")
    if isinstance(t, (d.UnboundedString, d.BoundedString)):
        return "".join(rng.choice("abcxyz/_0123456789") for _ in range(rng.randint(0, 12)))
    if isinstance(t, d.NamespacedType):
        return fill_message(message_class(t), rng)
    if isinstance(t, d.Array):
        return [_value(t.value_type, rng) for _ in range(t.size)]
    if isinstance(t, (d.UnboundedSequence, d.BoundedSequence)):
        n = rng.randint(1, 4) if not hasattr(t, "maximum_size") else min(4, t.maximum_size)
        return [_value(t.value_type, rng) for _ in range(n)]
    raise TypeError(f"unsupported field type {t!r}")


def fill_message(cls: Any, rng: random.Random) -> Any:
    """An instance of ``cls`` with every field set from ``rng``."""
    msg = cls()
    for field, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True):
        setattr(msg, field, _value(slot, rng))
    return msg
