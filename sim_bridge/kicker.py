"""Three-head kicker and ball handler of one simulated robot: pure state logic (chapter section 6).

Each robot has three kicker heads at 0, 2pi/3 and 4pi/3 in ``base_link`` (head index 0, 1, 2 as in
``omni_msgs/KickerCommand.head``). A head has a capacitor that is charged (``charge`` 1) or
recharging, and a ball handler that is on or off. The physics of the ball (where it is, how it is
carried and kicked) lives in :mod:`sim_bridge.world`; this module decides *whether*:

* **capture**: a ball in a head's capture zone (:func:`zone_head`), close to the ground and slow
  relative to the head, is taken when that head's handler is on, the robot itself is within the
  dribble limits and the head is not locked out (``regrab_time`` after a kick or a loss);
* **dribbling**: while held, robot speed above ``v_dribble_max`` or turn rate above
  ``omega_dribble_max`` loses the ball (:meth:`Kicker.must_drop`);
* **kick**: a head fires only when charged. The ball speed is linear in the power,
  ``speed = power * kick_speed_max`` (0 .. 8 m/s by default), relative to the head; then the head
  is uncharged for ``recharge_time`` (charge rises linearly from 0 to 1 over that time).

All times are sim seconds passed in by the caller (no clock here). The state of a robot matches
``omni_msgs/KickerState`` and ``omni_msgs/KickerHead`` field for field (:class:`KickerState`,
:class:`HeadState`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from omni_runtime.config import check_fields, from_mapping

__all__ = [
    "HEAD_ANGLES",
    "NO_HEAD",
    "HeadState",
    "Kicker",
    "KickerParams",
    "KickerState",
    "check_head",
    "check_power",
    "zone_head",
]

NO_HEAD = 255
"""``KickerState.ball_head`` when no head holds the ball (``omni_msgs/KickerState.NO_HEAD``)."""

HEAD_ANGLES: tuple[float, float, float] = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)
"""Mounting angles of heads 0, 1, 2 in ``base_link``, rad."""

_HEAD_CS = tuple((math.cos(a), math.sin(a)) for a in HEAD_ANGLES)
_EPS_T = 1e-9  # s: "recharged after 2 s" must hold at t = 2 s despite float sums of steps


@dataclass(frozen=True)
class KickerParams:
    """Kicker and ball-handler parameters (SI units). Invalid values raise ValueError."""

    recharge_time: float = 2.0
    """Time from a kick until the head is charged again, s; > 0."""
    kick_speed_max: float = 8.0
    """Ball speed (relative to the head) at power 1; speed is linear in power, m/s; > 0."""
    capture_depth: float = 0.06
    """How far in front of ball contact the capture zone reaches, m; > 0."""
    capture_back: float = 0.02
    """How far the zone reaches inside ball contact (a ball pressed into the bumper), m; > 0."""
    capture_half_width: float = 0.08
    """Half width of the capture zone across the head direction, m; > 0."""
    capture_height: float = 0.03
    """Largest height of the ball's bottom above the carpet that can be captured, m; > 0."""
    capture_speed: float = 1.0
    """Largest ball speed relative to the head point that can be captured, m/s; > 0."""
    hold_gap: float = 0.005
    """Gap between the robot's bumper and a held ball (no contact while held), m; > 0."""
    v_dribble_max: float = 2.0
    """Robot speed above which a held ball is lost (and none is captured), m/s; > 0."""
    omega_dribble_max: float = 3.0
    """Robot turn rate above which a held ball is lost (and none is captured), rad/s; > 0."""
    regrab_time: float = 0.5
    """After a kick or a loss the head cannot capture for this long, s; > 0."""

    def __post_init__(self) -> None:
        check_fields(self, lo_open=True)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> KickerParams:
        """From a YAML mapping; unknown keys are refused with the list of known ones."""
        return from_mapping(cls, data)


@dataclass(frozen=True)
class HeadState:
    """One head, as ``omni_msgs/KickerHead``."""

    angle: float
    """Mounting angle in ``base_link``, rad."""
    charged: bool
    """True when the head can kick."""
    charge: float
    """Charge level in [0, 1]."""
    ball_present: bool
    """True when the ball is in this head's capture zone (the handler's ball sensor)."""
    handler_on: bool
    """True while this head's ball handler is on."""


@dataclass(frozen=True)
class KickerState:
    """One robot's kicker, as ``omni_msgs/KickerState`` (without the header)."""

    heads: tuple[HeadState, HeadState, HeadState]
    ball_head: int
    """Index of the head holding the ball, or :data:`NO_HEAD`."""
    kicks: int
    """Kicks fired since start."""
    last_request_id: int = 0
    """Always 0 from a driver; the kicker node fills its own."""


def check_head(head: object) -> int:
    """``head`` as an index 0, 1 or 2; anything else raises ValueError."""
    if isinstance(head, bool) or not isinstance(head, int) or not 0 <= head <= 2:
        raise ValueError(f"kicker head {head!r} is invalid: must be 0, 1 or 2 "
                         "(0, 120, 240 deg in base_link)")
    return head


def check_power(power: object) -> float:
    """``power`` as a float in [0, 1]; anything else (NaN included) raises ValueError."""
    if isinstance(power, bool) or not isinstance(power, (int, float)) \
            or not 0.0 <= float(power) <= 1.0:  # NaN fails the comparison
        raise ValueError(f"kick power {power!r} is invalid: must be a number in [0, 1]")
    return float(power)


def zone_head(dx: float, dy: float, reach_min: float, reach_max: float,
              half_width: float) -> int | None:
    """The head whose capture zone holds a ball at body-frame offset ``(dx, dy)``, or None.

    A head's zone is the box ``reach_min <= along <= reach_max``, ``|across| <= half_width``
    in the head's direction. The zones of different heads do not overlap when
    ``half_width < reach_min * tan(pi/3)``, which every sensible parameter set meets.
    """
    for i, (c, s) in enumerate(_HEAD_CS):
        along = c * dx + s * dy
        if reach_min <= along <= reach_max and abs(c * dy - s * dx) <= half_width:
            return i
    return None


class Kicker:
    """Charge, handler and hold state of one robot's three heads.

    Times are sim seconds from the caller. Heads start charged with handlers off.
    """

    def __init__(self, params: KickerParams) -> None:
        self.params = params
        self._fired_at = [-math.inf, -math.inf, -math.inf]
        self._locked_until = [-math.inf, -math.inf, -math.inf]
        self._handler = [False, False, False]
        self.held: int | None = None
        """Index of the head holding the ball, or None."""
        self.kicks = 0

    def charge(self, head: int, now: float) -> float:
        """Charge level of ``head`` in [0, 1] at time ``now``."""
        elapsed = now - self._fired_at[check_head(head)]
        return 1.0 if elapsed + _EPS_T >= self.params.recharge_time else \
            max(0.0, elapsed / self.params.recharge_time)

    def charged(self, head: int, now: float) -> bool:
        """True when ``head`` can kick at ``now`` (``recharge_time`` after its last kick)."""
        return now - self._fired_at[check_head(head)] + _EPS_T >= self.params.recharge_time

    def handler_on(self, head: int) -> bool:
        return self._handler[check_head(head)]

    @property
    def any_handler_on(self) -> bool:
        return self._handler[0] or self._handler[1] or self._handler[2]

    def set_handler(self, head: int, on: bool) -> bool:
        """Switch ``head``'s handler; True when this released the ball that head held."""
        self._handler[check_head(head)] = bool(on)
        if not on and self.held == head:
            self.held = None
            return True
        return False

    def can_capture(self, head: int, now: float, robot_speed: float, omega: float,
                    rel_speed: float) -> bool:
        """Whether ``head`` takes a ball in its zone moving at ``rel_speed`` relative to it."""
        p = self.params
        return (self.held is None and self._handler[head] and now >= self._locked_until[head]
                and rel_speed <= p.capture_speed and robot_speed <= p.v_dribble_max
                and abs(omega) <= p.omega_dribble_max)

    def capture(self, head: int) -> None:
        self.held = check_head(head)

    def must_drop(self, robot_speed: float, omega: float) -> bool:
        """True when a held ball is lost at this robot speed (m/s) and turn rate (rad/s)."""
        p = self.params
        return self.held is not None and (robot_speed > p.v_dribble_max
                                          or abs(omega) > p.omega_dribble_max)

    def drop(self, now: float) -> None:
        """Lose the held ball (dribble limit, tackle, teleport); the head is locked out."""
        if self.held is not None:
            self._locked_until[self.held] = now + self.params.regrab_time
            self.held = None

    def release(self) -> None:
        """Let the ball go without a lockout (it was moved away, e.g. placed by the referee)."""
        self.held = None

    def fire(self, head: int, power: float, now: float) -> float | None:
        """Fire ``head`` at ``power`` in [0, 1]: the ball speed relative to the head (m/s).

        None (and nothing changes) when the head is not charged. A fired head discharges, is
        locked out of capturing for ``regrab_time`` and releases a ball it held.
        """
        head = check_head(head)
        power = check_power(power)
        if not self.charged(head, now):
            return None
        self._fired_at[head] = now
        self._locked_until[head] = now + self.params.regrab_time
        if self.held == head:
            self.held = None
        self.kicks += 1
        return power * self.params.kick_speed_max

    def state(self, now: float, present_head: int | None) -> KickerState:
        """The state at ``now``; ``present_head`` is the head whose zone holds the ball."""
        heads = tuple(
            HeadState(angle=HEAD_ANGLES[i], charged=self.charged(i, now),
                      charge=self.charge(i, now), ball_present=present_head == i,
                      handler_on=self._handler[i])
            for i in range(3)
        )
        return KickerState(heads=(heads[0], heads[1], heads[2]),
                           ball_head=NO_HEAD if self.held is None else self.held,
                           kicks=self.kicks)
