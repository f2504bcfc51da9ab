"""One object of a kind per rclpy ``Context``: a process's intra-process bus, tap, match
reporter."""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Any, Generic, TypeVar

__all__ = ["PerContext"]

T = TypeVar("T")


class PerContext(Generic[T]):
    """Made by ``make()`` on the first :meth:`enable` of a context, kept as long as it lives."""

    def __init__(self, make: Callable[[], T]) -> None:
        self._make = make
        self._of: weakref.WeakKeyDictionary[Any, T] = weakref.WeakKeyDictionary()

    def enable(self, context: Any) -> T:
        """The object of ``context``, made on the first call (by ``run_nodes``)."""
        obj = self._of.get(context)
        if obj is None:
            obj = self._of[context] = self._make()
        return obj

    def get(self, context: Any) -> T | None:
        """The object of ``context``, or None where it has none."""
        return self._of.get(context)
