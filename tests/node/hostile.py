"""Hostile ROS messages of any rosidl type, drawn with hypothesis (issue 9, bad input).

:data:`recipes` draws one to four :class:`Hostile` mutations; :func:`apply` lays them on a
plausible message of a topic (the newest one a node published on it, or a default one): each
lands on one leaf found by walking the type's ``SLOT_TYPES`` and replaces it, by the leaf's
type, with NaN, infinities, huge or tiny numbers (floats); the extremes of the type (integers:
an unknown enum value for a ``uint8`` constant field); empty, nonsense or 100 kB strings (wrong
frame ids); empty, oversized or wrongly sized arrays and sequences; a nested message reset or a
sequence of them emptied or flooded; and for a ``builtin_interfaces/Time`` (header stamps) a
stale, duplicated, out-of-order, zero, far-future or non-normalised stamp, or a time jump either
way from the run's newest stamp. Nothing here knows a particular message type: a new topic or
field is fuzzed without a change.

What hypothesis draws does not depend on the message it is applied to (hypothesis requires
the same choices to give the same draws, while the bases change as the nodes publish).

:func:`non_finite` walks any message for NaN or infinity (the fuzz test checks each node's
output with it).
"""

from __future__ import annotations

import array
import copy
import importlib
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from hypothesis import strategies as st
from rosidl_parser import definition as d

__all__ = ["Hostile", "apply", "non_finite", "recipes"]

_FLOATS = {"float", "double", "long double"}
_INT_RANGES = {
    "int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1), "octet": (0, 2**8 - 1),
    "char": (0, 2**8 - 1), "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}
_HOSTILE_DOUBLES = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-308, -0.0, 1e9, -1e9)
_F32_MAX = 3.4028234663852886e38
_HOSTILE_STRINGS = ("", "nonsense", "field ", "map", "/cyan/r9", "cyan/r1/odom",
                    "\u00e9\u00df\u2603")
#: lengths of a variable sequence, as offsets from its length now (0, 1, -1) or absolute; the
#: largest is a 2 MB byte array (11 times a 240 px rgb8 frame); other sequences are capped
_SIZES = ("empty", "one", "three", "one less", "one more", "1000", "20000", "2000000")
_STAMPS = ("duplicate", "older", "zero", "jump ahead", "jump back", "max", "nanosec overflow",
           "slightly newer")
_INTS = ("min", "max", "zero", "max - 1", "min + 1", "any")


@dataclass(frozen=True)
class Hostile:
    """The values of one mutation; :func:`apply` uses those that fit the leaf it lands on."""

    where: int  # leaf index, modulo the number of leaves
    double: float
    single: float  # a float32's value
    integer: str  # one of _INTS
    raw: int  # for "any": reduced into the type's range
    boolean: bool
    text: str
    stamp: str  # one of _STAMPS
    offset: float  # seconds, for the relative stamp modes
    size: str  # one of _SIZES
    spot: int  # one element of a long sequence that differs from the rest
    spot_double: float


_doubles = st.one_of(st.sampled_from(_HOSTILE_DOUBLES), st.floats())
_singles = st.one_of(st.sampled_from(tuple(max(-_F32_MAX, min(_F32_MAX, v))
                                           if math.isfinite(v) else v
                                           for v in _HOSTILE_DOUBLES)),
                     st.floats(width=32))
#: one hostile mutation
hostile = st.builds(
    Hostile, where=st.integers(0, 2**16), double=_doubles, single=_singles,
    integer=st.sampled_from(_INTS), raw=st.integers(0, 2**64 - 1), boolean=st.booleans(),
    text=st.one_of(st.sampled_from(_HOSTILE_STRINGS), st.text(max_size=16),
                   st.just(100_000).map(lambda n: "x" * n)),
    stamp=st.sampled_from(_STAMPS), offset=st.sampled_from((0.001, 0.01, 0.5, 1.0, 30.0,
                                                            3600.0, 1e6)),
    size=st.sampled_from(_SIZES), spot=st.integers(0, 2**16), spot_double=_doubles)
#: what the fuzzer applies to one message
recipes = st.lists(hostile, min_size=1, max_size=4)


@dataclass
class _Leaf:
    owner: Any
    field: str
    slot: Any


def _fields(msg: Any) -> Iterator[tuple[str, Any]]:
    return zip(list(msg.get_fields_and_field_types()), msg.SLOT_TYPES, strict=True)


def _is_time(slot: Any) -> bool:
    return isinstance(slot, d.NamespacedType) and slot.namespaced_name() == (
        "builtin_interfaces", "msg", "Time")


def _leaves(msg: Any, max_elements: int = 8) -> list[_Leaf]:
    """Every mutable place of ``msg``: basic fields, strings, arrays and sequences, whole
    stamps, nested messages and their fields (of a sequence's first ``max_elements``)."""
    out: list[_Leaf] = []
    for name, slot in _fields(msg):
        out.append(_Leaf(msg, name, slot))
        if isinstance(slot, d.NamespacedType) and not _is_time(slot):
            out += _leaves(getattr(msg, name), max_elements)
        elif isinstance(slot, d.AbstractNestedType) and isinstance(
                slot.value_type, d.NamespacedType):
            for element in list(getattr(msg, name))[:max_elements]:
                out += _leaves(element, max_elements)
    return out


def _message_class(slot: Any) -> Any:
    return getattr(importlib.import_module(".".join(slot.namespaces)), slot.name)


def _is_float(slot: Any) -> bool:
    return isinstance(slot, d.BasicType) and slot.typename in _FLOATS


def _basic(slot: Any, h: Hostile, *, spot: bool = False) -> Any:
    """``h``'s value for a basic or string slot."""
    if isinstance(slot, d.AbstractString):
        limit = getattr(slot, "maximum_size", None)
        return h.text[:limit] if limit else h.text
    kind = slot.typename
    if kind == "float":
        return h.single
    if kind in _FLOATS:
        return h.spot_double if spot else h.double
    if kind == "boolean":
        return h.boolean
    lo, hi = _INT_RANGES[kind]
    return {"min": lo, "max": hi, "zero": 0, "max - 1": hi - 1, "min + 1": lo + 1,
            "any": lo + h.raw % (hi - lo + 1)}[h.integer]


def _stamp(current: Any, h: Hostile, reference: float) -> Any:
    """A hostile ``builtin_interfaces/Time`` from ``reference`` (the run's newest stamp, s)."""
    out = copy.copy(current)
    if h.stamp == "max":
        out.sec, out.nanosec = 2**31 - 1, 999_999_999
        return out
    if h.stamp == "nanosec overflow":
        out.sec, out.nanosec = int(max(0.0, reference)), 2**32 - 1
        return out
    t = {"duplicate": reference, "older": reference - h.offset, "zero": 0.0,
         "jump ahead": reference + h.offset, "jump back": reference - h.offset,
         "slightly newer": reference + 0.01}[h.stamp]
    t = max(0.0, min(t, 2**31 - 2.0))
    out.sec = int(t)
    out.nanosec = min(999_999_999, round((t - int(t)) * 1e9))
    return out


def _size(slot: Any, h: Hostile, n: int) -> int:
    want = {"empty": 0, "one": 1, "three": 3, "one less": max(0, n - 1), "one more": n + 1,
            "1000": 1_000, "20000": 20_000, "2000000": 2_000_000}[h.size]
    if isinstance(slot, d.BoundedSequence):
        want = min(want, slot.maximum_size)
    return want


def _sequence(slot: Any, current: Any, h: Hostile) -> Any:
    """``h``'s value for an array (length kept) or a sequence slot."""
    inner = slot.value_type
    n = len(current) if isinstance(slot, d.Array) else _size(slot, h, len(current))
    if isinstance(inner, d.NamespacedType):
        if isinstance(slot, d.Array):
            return list(current)
        base = list(current) or [_message_class(inner)()]
        return [copy.deepcopy(base[i % len(base)]) for i in range(min(n, 100))]
    if isinstance(inner, d.BasicType) and inner.typename in ("uint8", "octet") \
            and not isinstance(slot, d.Array):
        return bytes([h.raw % 256]) * n  # an image's data
    n = min(n, 20_000)
    value = _basic(inner, h)
    if isinstance(value, str):  # many strings, but not gigabytes of them
        n, value = min(n, 1_000), value[:64]
    values = [value] * n
    if n:
        values[h.spot % n] = _basic(inner, h, spot=True)
    if _is_float(inner) and not isinstance(slot, d.Array):
        return array.array("f" if inner.typename == "float" else "d", values)
    return values


def _shown(value: Any) -> str:
    if hasattr(value, "__len__") and len(value) > 8:
        return f"<{type(value).__name__} of {len(value)}>"
    text = repr(value)
    return text if len(text) < 60 else text[:40] + "..."


def apply(base: Any, recipe: list[Hostile], reference: float) -> tuple[Any, list[str]]:
    """A copy of ``base`` with ``recipe`` applied; and what was done, ``Type.field=value``
    words for a failure report. ``reference``: the run's newest stamp, s."""
    msg = copy.deepcopy(base)
    done = []
    for h in recipe:
        places = _leaves(msg)
        if not places:
            break
        leaf = places[h.where % len(places)]
        slot = leaf.slot
        current = getattr(leaf.owner, leaf.field)
        if _is_time(slot):
            value = _stamp(current, h, reference)
        elif isinstance(slot, d.AbstractNestedType):
            value = _sequence(slot, current, h)
        elif isinstance(slot, d.NamespacedType):
            value = _message_class(slot)()  # a nested message reset to its defaults
        else:
            value = _basic(slot, h)
        try:
            setattr(leaf.owner, leaf.field, value)
        except (AssertionError, TypeError, ValueError) as err:
            raise AssertionError(f"hostile value for {leaf.field} ({slot!r}) refused by "
                                 f"the message class: {err}") from err
        done.append(f"{type(leaf.owner).__name__}.{leaf.field}={_shown(value)}")
    return msg, done


def non_finite(msg: Any, path: str = "") -> str | None:
    """The path of the first NaN or infinity in ``msg``, or None when every float is finite."""
    for name, slot in _fields(msg):
        value = getattr(msg, name)
        here = f"{path}.{name}" if path else name
        if _is_float(slot):
            if not math.isfinite(value):
                return here
        elif isinstance(slot, d.NamespacedType):
            found = non_finite(value, here)
            if found:
                return found
        elif isinstance(slot, d.AbstractNestedType):
            inner = slot.value_type
            if isinstance(inner, d.NamespacedType):
                for i, element in enumerate(value):
                    found = non_finite(element, f"{here}[{i}]")
                    if found:
                        return found
            elif _is_float(inner):
                for i, v in enumerate(value):
                    if not math.isfinite(v):
                        return f"{here}[{i}]"
    return None
