"""Lockstep bookkeeping of a simulator that stands in for the robots' hardware (DESIGN.md "Time").

The simulator publishes the sensor data of tick k (all stamped ``t_k = k * dt``), collects every
robot's motor voltages stamped ``t_k``, then steps the physics by ``dt`` with them. A robot whose
command is missing keeps its last voltages; once no command has arrived for ``watchdog`` seconds of
sim time its voltages are zeroed (and it is reported). Commands are checked here, in one place:
non-finite voltages are refused, finite ones clipped to ``+-u_max``. No NaN reaches a motor.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

__all__ = ["Lockstep", "Voltages"]

Voltages = tuple[float, float, float]
_ZERO: Voltages = (0.0, 0.0, 0.0)


@dataclass
class _Robot:
    voltages: Voltages = _ZERO
    last_command: float = 0.0  # sim time of the newest accepted command
    answered: bool = False
    zeroed: bool = False


@dataclass
class Lockstep:
    """Tick counter, command collection and watchdog for ``robots`` (names)."""

    robots: Sequence[str]
    dt: float
    u_max: float
    watchdog: float = 0.15
    tick: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    _state: dict[str, _Robot] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"Lockstep: dt = {self.dt!r} s must be finite and > 0")
        if len(set(self.robots)) != len(self.robots):
            raise ValueError(f"Lockstep: robot names {list(self.robots)} are not unique")
        self._state = {r: _Robot() for r in self.robots}

    @property
    def time(self) -> float:
        """Sim time of the current tick, s."""
        return self.tick * self.dt

    def stamp_tick(self, t: float) -> int:
        """The tick a stamp of ``t`` seconds belongs to."""
        return round(t / self.dt)

    def command(self, robot: str, t: float, voltages: Sequence[float], *,
                any_tick: bool = False) -> bool:
        """Take ``robot``'s voltages stamped ``t``; False (and counted) when refused.

        In lockstep a command must answer the current tick; ``any_tick`` (realtime mode) takes
        the newest command whatever its stamp.
        """
        state = self._state.get(robot)
        if state is None:
            self.rejected["command for an unknown robot"] += 1
            return False
        if len(voltages) != 3 or not all(math.isfinite(v) for v in voltages):
            self.rejected["non-finite or malformed voltages"] += 1
            return False
        if not any_tick and self.stamp_tick(t) != self.tick:
            self.rejected["command stamped for another tick"] += 1
            return False
        lim = self.u_max
        state.voltages = (max(-lim, min(lim, float(voltages[0]))),
                          max(-lim, min(lim, float(voltages[1]))),
                          max(-lim, min(lim, float(voltages[2]))))
        state.last_command = self.time
        state.answered = True
        state.zeroed = False
        return True

    def ready(self) -> bool:
        """True when every robot has answered the current tick."""
        return all(s.answered for s in self._state.values())

    def missing(self) -> list[str]:
        return [r for r, s in self._state.items() if not s.answered]

    def advance(self) -> dict[str, Voltages]:
        """Close the current tick: the voltages to apply for the next ``dt``, per robot."""
        out: dict[str, Voltages] = {}
        for name, state in self._state.items():
            if not state.answered and self.time - state.last_command >= self.watchdog - 1e-9:
                state.voltages = _ZERO
                state.zeroed = True
            out[name] = state.voltages
            state.answered = False
        self.tick += 1
        return out

    def zeroed(self) -> Iterable[str]:
        """Robots whose voltages the watchdog has zeroed."""
        return [r for r, s in self._state.items() if s.zeroed]

