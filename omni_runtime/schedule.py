"""When a periodic stream (camera frames, markers) has a frame: one rule for every node (pure).

The simulator renders an image on the ticks this says, and localization waits for the vision of
exactly those ticks, so the two must agree; both call :func:`frame_due`.
"""

from __future__ import annotations

import math

__all__ = ["frame_due"]


def frame_due(t: float, t_prev: float | None, period: float) -> bool:
    """True when a multiple of ``period`` falls into ``(t_prev, t]`` (first stamp: ``t`` itself).

    On control ticks ``t_k = k dt``, frame j falls on the first tick at or after ``j period``;
    tick 0 always carries one. ``period <= 0`` means no stream.
    """
    if period <= 0.0:
        return False
    now = math.floor(t / period + 1e-9)
    before = math.floor((t - 1e-6 if t_prev is None else t_prev) / period + 1e-9)
    return now > before
