"""Checks for the frozen parameter dataclasses that YAML sections build (pure, no ROS).

:func:`from_mapping` builds a dataclass from a mapping and refuses unknown keys;
:func:`check_range` checks one number and :func:`check_fields` applies it to fields of a frozen
dataclass from its ``__post_init__``. Every error is a ``ValueError`` that names
``Owner.field``, the value and what is allowed, so a user can mend the parameter file.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import fields
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = ["check_fields", "check_range", "from_mapping"]

_D = TypeVar("_D", bound="DataclassInstance")


def from_mapping(cls: type[_D], data: Mapping[str, Any]) -> _D:
    """``cls(**data)`` for the dataclass ``cls``: missing keys keep their defaults.

    Unknown keys raise ValueError naming the class, the unknown keys with their values and the
    allowed keys (in field order), so a typo in a YAML section is refused with its fix.
    """
    allowed = [f.name for f in fields(cls)]
    unknown = sorted((key for key in data if key not in allowed), key=str)
    if unknown:
        given = ", ".join(f"{key} = {data[key]!r}" for key in unknown)
        raise ValueError(f"{cls.__name__}: unknown keys {unknown} ({given}); allowed keys: "
                         f"{', '.join(allowed)}")
    return cls(**dict(data))


def check_range(owner: str, name: str, value: float, lo: float = 0.0, *, lo_open: bool = False,
                allow_inf: bool = False) -> float:
    """Return ``value`` as a float if it is a number ``>= lo`` (``> lo`` if ``lo_open``).

    ``+inf`` passes only with ``allow_inf``; NaN never (``lo = -inf``: any finite number). Otherwise
    raise ValueError naming ``owner.name``, the value and the accepted range (ending the message,
    so a caller may append a unit), so a user can mend the parameter.
    """
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    v = float(value) if number else math.nan
    if not ((v > lo if lo_open else v >= lo) and (math.isfinite(v) or (allow_inf and v > 0))):
        rng = f"{'(' if lo_open else '['}{lo}, {'inf]' if allow_inf else 'inf)'}"
        finite = "" if allow_inf else "must be a finite number, "
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: {finite}allowed range {rng}")
    return v


def check_fields(obj: DataclassInstance, names: Iterable[str] | None = None, lo: float = 0.0, *,
                 lo_open: bool = False) -> None:
    """:func:`check_range` on the fields ``names`` (default: all) of the frozen dataclass ``obj``.

    Each checked field is stored back as a float; the owner in messages is ``obj``'s class name.
    """
    owner = type(obj).__name__
    for name in [f.name for f in fields(obj)] if names is None else names:
        value = check_range(owner, name, getattr(obj, name), lo, lo_open=lo_open)
        object.__setattr__(obj, name, value)
