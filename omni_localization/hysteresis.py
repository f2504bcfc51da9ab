"""A two-threshold switch: the hysteresis strip of chapter 5.3 (Fig. 13). Pure, no ROS.

Near a corner the localization changes from arcs to the flag; "once the method changes to usage
of flag (robot crosses the inner ring), it sticks to the new algorithm till the robot moves out
of the outer ring". :class:`Hysteresis` is that rule for any scalar: it turns on when the value
falls below ``inner`` and off only when it rises above ``outer``; in between it keeps its state,
so jitter inside the strip never flips it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Hysteresis"]


@dataclass
class Hysteresis:
    """On below ``inner``, off above ``outer`` (``inner < outer``); unchanged in the strip."""

    inner: float
    outer: float
    active: bool = False
    switches: int = 0
    """How often the state changed."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.inner) and math.isfinite(self.outer)
                and 0.0 <= self.inner < self.outer):
            raise ValueError(f"Hysteresis: inner {self.inner!r} and outer {self.outer!r} must be "
                             "finite with 0 <= inner < outer")

    def update(self, value: float) -> bool:
        """Feed the current value (e.g. the distance to the nearest corner); the new state.

        A non-finite value leaves the state as it is.
        """
        if not math.isfinite(value):
            return self.active
        new = value < self.inner if not self.active else value <= self.outer
        if new != self.active:
            self.active = new
            self.switches += 1
        return self.active
