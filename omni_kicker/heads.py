"""Omni-directional kicking (chapter 6): which head kicks, when it fires, how hard a pass is.

The robot has kicker heads at 0, 120 and 240 deg in ``base_link`` ("each kicker is assembled
between two omni directional wheels and forms a system with three heads"), so that it turns less
to direct the ball: the chapter counts 5 complete rotations a minute with one head and 2 with
three. Pure logic, no ROS; angles in rad (normalised by :func:`~omni_kinematics.geometry.wrap_angle`
only), field frame unless named, times in s from the caller's clock.

* :func:`choose_head`: a head at mounting angle ``a_i`` kicks along the field direction
  ``theta + a_i``, so the ball goes in ``direction`` once the robot faces
  ``direction - a_i``; the head chosen is the one needing the least turn. With three heads the
  turn is never more than 60 deg (pi / 3), with one head up to 180 deg; over uniformly spread
  directions the mean turn is 30 deg against 90 deg (``heads`` is a parameter so the two can be
  compared).
* :class:`KickSequence`: one :class:`Request` through ``WAIT_BALL`` (the ball must sit at a
  usable head: that head is then the one to kick with, even if another would turn less),
  ``WAIT_AIM`` (the pose's heading within the tolerance of the heading that head needs),
  ``WAIT_CHARGE`` (the head's capacitor charged), ``FIRE`` (a :class:`FireCommand` is emitted
  once; done when the kicker's kick counter goes up) to ``DONE``, or ``FAILED`` (timeout, kick
  not confirmed, superseded). Losing the ball goes back to ``WAIT_BALL``, losing the aim back to
  ``WAIT_AIM``.
* :func:`pass_power`: a pass to a receiver ``d`` m away arriving at ``v_arrive`` must leave at
  ``v = sqrt(v_arrive^2 + 2 a d)`` (a rolling ball decelerates at ``a``, 0.3 m/s^2 on the
  simulator's carpet); the kicker's speed is linear in the power, ``power = v / v_max``
  (``v_max`` 8 m/s at power 1).
* :func:`handler_head`: the head whose ball handler should be on: the one holding or sensing the
  ball, else the one facing a ball nearer than ``handler_near`` (kept on up to ``handler_far``).

Every number is validated: a bad one raises ValueError saying what is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum, IntEnum

from omni_kinematics.geometry import wrap_angle
from omni_runtime.config import check_fields, check_range

__all__ = [
    "KICK_SPEED_MAX",
    "ROLLING_DECEL",
    "FireCommand",
    "HeadChoice",
    "HeadReading",
    "KickSequence",
    "KickerConfig",
    "KickerReading",
    "Mode",
    "Phase",
    "Request",
    "choose_head",
    "handler_head",
    "head_angles",
    "pass_power",
    "pass_speed",
    "power_for_speed",
]

KICK_SPEED_MAX = 8.0
"""Ball speed at power 1, m/s (the simulated kicker's ``kick_speed_max``)."""
ROLLING_DECEL = 0.3
"""Deceleration of a rolling ball, m/s^2 (the simulator's ``ball_rolling_decel``)."""

_THREE = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)
_SECTOR = math.pi / 3.0  # a handler takes balls within +-60 deg of its head
_FINITE = -math.inf  # check_range lower bound meaning "any finite number"
_ID_MAX = 2**32 - 1


def head_angles(heads: int) -> tuple[float, ...]:
    """Mounting angles in ``base_link`` of a robot with ``heads`` heads: 1 -> (0,), 3 -> (0,
    2pi/3, 4pi/3) (head indices as ``omni_msgs/KickerCommand.head``)."""
    if isinstance(heads, bool) or heads not in (1, 3):
        raise ValueError(f"heads = {heads!r} is invalid: 1 (one head at 0 deg) or 3 (heads at "
                         "0, 120, 240 deg) are accepted")
    return _THREE[:heads]


@dataclass(frozen=True)
class HeadChoice:
    """The head to kick with and the turn it needs."""

    head: int
    """Head index (0 at 0 deg, 1 at 120 deg, 2 at 240 deg)."""
    heading: float
    """Field heading the robot must have for this head to point along the direction, rad."""
    turn: float
    """Signed turn from the current heading to :attr:`heading`, in [-pi, pi), rad."""


def choose_head(heading: float, direction: float, heads: int = 3,
                usable: Iterable[int] | None = None) -> HeadChoice:
    """The head (of ``usable``, default all) needing the least turn to kick along ``direction``.

    ``heading``: the robot's field heading; ``direction``: the wanted field direction of the
    ball (both rad, any finite value). Ties go to the lower index.
    """
    th = check_range("choose_head", "heading", heading, _FINITE, lo_open=True)
    d = check_range("choose_head", "direction", direction, _FINITE, lo_open=True)
    angles = head_angles(heads)
    idx = list(range(len(angles))) if usable is None else sorted(set(usable))
    if not idx or any(isinstance(i, bool) or i not in range(len(angles)) for i in idx):
        raise ValueError(f"choose_head: usable heads {idx!r} are invalid: a non-empty set of "
                         f"indices in 0..{len(angles) - 1} is needed")
    best: HeadChoice | None = None
    for i in idx:
        need = wrap_angle(d - angles[i])
        turn = wrap_angle(need - th)
        if best is None or abs(turn) < abs(best.turn) - 1e-12:
            best = HeadChoice(head=i, heading=need, turn=turn)
    assert best is not None
    return best


def power_for_speed(speed: float, kick_speed_max: float = KICK_SPEED_MAX) -> float:
    """Kick power in [0, 1] giving the ball ``speed`` m/s: ``speed / kick_speed_max``."""
    vmax = check_range("power_for_speed", "kick_speed_max", kick_speed_max, lo_open=True)
    v = check_range("power_for_speed", "speed", speed)
    if v > vmax:
        raise ValueError(f"power_for_speed: speed = {speed!r} m/s is invalid: the kicker reaches "
                         f"at most kick_speed_max = {vmax} m/s")
    return v / vmax


def pass_speed(distance: float, arrive_speed: float, decel: float = ROLLING_DECEL) -> float:
    """Speed (m/s) a rolling ball needs to arrive ``distance`` m away at ``arrive_speed`` m/s:
    ``sqrt(arrive_speed^2 + 2 decel distance)`` (constant rolling deceleration ``decel``)."""
    d = check_range("pass_speed", "distance", distance)
    va = check_range("pass_speed", "arrive_speed", arrive_speed)
    a = check_range("pass_speed", "decel", decel)
    return math.sqrt(va * va + 2.0 * a * d)


def pass_power(distance: float, arrive_speed: float, *, decel: float = ROLLING_DECEL,
               kick_speed_max: float = KICK_SPEED_MAX) -> float:
    """Power in [0, 1] for a pass (KickRequest PASS) reaching a receiver ``distance`` m away
    at ``arrive_speed`` m/s; ValueError when the kicker cannot kick that hard."""
    v = pass_speed(distance, arrive_speed, decel)
    try:
        return power_for_speed(v, kick_speed_max)
    except ValueError:
        raise ValueError(f"pass_power: a pass over {distance} m arriving at {arrive_speed} m/s "
                         f"needs {v:.3g} m/s, more than kick_speed_max = {kick_speed_max} m/s; "
                         "pass shorter or slower") from None


class Mode(IntEnum):
    """``omni_msgs/KickRequest.mode``."""

    KICK = 0
    PASS = 1


class Phase(Enum):
    """Where a :class:`KickSequence` is."""

    WAIT_BALL = "wait_ball"
    WAIT_AIM = "wait_aim"
    WAIT_CHARGE = "wait_charge"
    FIRE = "fire"
    DONE = "done"
    FAILED = "failed"


@dataclass(frozen=True)
class Request:
    """A kick request (``omni_msgs/KickRequest``), validated; ``direction`` stored wrapped."""

    request_id: int
    """Identifier in 1 .. 2^32 - 1 (0 means "no request" in KickerState.last_request_id)."""
    direction: float
    """Wanted ball direction, field frame, rad (any finite value)."""
    power: float
    """Strength in [0, 1]."""
    mode: Mode = Mode.KICK

    def __post_init__(self) -> None:
        rid = self.request_id
        if isinstance(rid, bool) or not isinstance(rid, int) or not 1 <= rid <= _ID_MAX:
            raise ValueError(f"Request.request_id = {rid!r} is invalid: an integer in "
                             f"1..{_ID_MAX} is needed (0 means none)")
        d = check_range("Request", "direction", self.direction, _FINITE, lo_open=True)
        object.__setattr__(self, "direction", wrap_angle(d))
        p = check_range("Request", "power", self.power)
        if p > 1.0:
            raise ValueError(f"Request.power = {self.power!r} is invalid: allowed range [0, 1]")
        object.__setattr__(self, "power", p)
        mode = self.mode
        if isinstance(mode, bool) or mode not in (Mode.KICK, Mode.PASS):
            raise ValueError(f"Request.mode = {mode!r} is invalid: KICK (0) or PASS (1)")
        object.__setattr__(self, "mode", Mode(mode))


@dataclass(frozen=True)
class HeadReading:
    """One head as the kicker reports it (``omni_msgs/KickerHead``)."""

    charged: bool = False
    ball_present: bool = False
    handler_on: bool = False


@dataclass(frozen=True)
class KickerReading:
    """The kicker as it reports itself (``omni_msgs/KickerState``)."""

    heads: tuple[HeadReading, HeadReading, HeadReading]
    ball_head: int | None = None
    """Head holding the ball, or None (``NO_HEAD``)."""
    kicks: int = 0
    """Kicks fired since start."""

    def __post_init__(self) -> None:
        if len(self.heads) != 3:
            raise ValueError(f"KickerReading.heads has {len(self.heads)} entries; 3 are needed")
        b = self.ball_head
        if b is not None and (isinstance(b, bool) or b not in (0, 1, 2)):
            raise ValueError(f"KickerReading.ball_head = {b!r} is invalid: 0, 1, 2 or None")
        if isinstance(self.kicks, bool) or not isinstance(self.kicks, int) or self.kicks < 0:
            raise ValueError(f"KickerReading.kicks = {self.kicks!r} is invalid: a count >= 0")

    def ball_at(self) -> int | None:
        """The head holding the ball, else the first one sensing it, else None."""
        if self.ball_head is not None:
            return self.ball_head
        for i, h in enumerate(self.heads):
            if h.ball_present:
                return i
        return None


@dataclass(frozen=True)
class KickerConfig:
    """Head count, aim tolerances, timeouts and handler distances (SI units)."""

    heads: int = 3
    """1 or 3 (see :func:`head_angles`)."""
    aim_tolerance: float = 0.05
    """KICK: largest heading error at which the head fires, rad; > 0."""
    pass_aim_tolerance: float = 0.03
    """PASS: the same, tighter (0.03 rad is 15 cm at 5 m), rad; > 0."""
    timeout: float = 5.0
    """A request not done this long after it came is FAILED, s; > 0."""
    confirm_timeout: float = 0.5
    """After FIRE, the kick must show in the kick counter within this, s; > 0."""
    handler_near: float = 0.6
    """Ball (from the robot centre) nearer than this: the facing head's handler goes on, m."""
    handler_far: float = 0.8
    """... and stays on until the ball is farther than this, m; >= handler_near."""

    def __post_init__(self) -> None:
        head_angles(self.heads)
        check_fields(self, ["aim_tolerance", "pass_aim_tolerance", "timeout", "confirm_timeout",
                            "handler_near", "handler_far"], lo_open=True)
        if self.handler_far < self.handler_near:
            raise ValueError(f"KickerConfig.handler_far = {self.handler_far} is invalid: it must "
                             f"be >= handler_near = {self.handler_near} m")
        if max(self.aim_tolerance, self.pass_aim_tolerance) >= math.pi:
            raise ValueError("KickerConfig: aim tolerances must be below pi rad")


@dataclass(frozen=True)
class FireCommand:
    """Fire ``head`` at ``power`` for request ``request_id`` (-> ``KickerCommand`` KICK)."""

    head: int
    power: float
    request_id: int


class KickSequence:
    """One request from WAIT_BALL to DONE or FAILED (see the module docstring).

    Feed it with :meth:`step` at every new input (kicker state or pose); ``now`` is the caller's
    clock (the input's stamp), ``heading`` the robot's field heading (None before a pose).
    """

    def __init__(self, request: Request, config: KickerConfig, start: float) -> None:
        self.request = request
        self.config = config
        self.start = check_range("KickSequence", "start", start, _FINITE, lo_open=True)
        self.phase = Phase.WAIT_BALL
        self.head: int | None = None
        """The head chosen (the ball's head once it sits at one)."""
        self.heading: float | None = None
        """The field heading the robot needs for :attr:`head`, rad."""
        self.turn: float | None = None
        """Signed turn still needed, rad (None before a pose)."""
        self.reason = ""
        """Why the sequence FAILED (empty otherwise)."""
        self._fired_at = 0.0
        self._kicks_at_fire = 0

    @property
    def finished(self) -> bool:
        return self.phase in (Phase.DONE, Phase.FAILED)

    @property
    def tolerance(self) -> float:
        c = self.config
        return c.pass_aim_tolerance if self.request.mode is Mode.PASS else c.aim_tolerance

    def fail(self, reason: str) -> None:
        """End the request as FAILED (e.g. superseded by a new one)."""
        if not self.finished:
            self.phase, self.reason = Phase.FAILED, reason

    def _waiting_for(self) -> str:
        if self.phase is Phase.WAIT_BALL:
            return "the ball at a head"
        if self.phase is Phase.WAIT_AIM:
            left = "no pose" if self.turn is None else f"{abs(self.turn):.3f} rad to turn"
            return f"the aim ({left})"
        if self.phase is Phase.WAIT_CHARGE:
            return f"the charge of head {self.head}"
        return "the kick to show in the kick counter"

    def step(self, now: float, heading: float | None,
             reading: KickerReading | None) -> FireCommand | None:
        """Advance with the newest inputs; the command to fire, once, or None."""
        if self.finished:
            return None
        t = check_range("KickSequence.step", "now", now, _FINITE, lo_open=True)
        if heading is not None:
            heading = check_range("KickSequence.step", "heading", heading, _FINITE,
                                  lo_open=True)
        cfg = self.config
        if self.phase is Phase.FIRE:
            if reading is not None and reading.kicks > self._kicks_at_fire:
                self.phase = Phase.DONE
            elif t - self._fired_at > cfg.confirm_timeout:
                self.fail(f"kick of head {self.head} not confirmed within "
                          f"{cfg.confirm_timeout} s")
            return None
        if t - self.start > cfg.timeout:
            self.fail(f"timeout after {cfg.timeout} s waiting for {self._waiting_for()}")
            return None
        usable = range(cfg.heads)
        ball = reading.ball_at() if reading is not None else None
        if ball is not None and ball not in usable:
            ball = None  # at a head this robot does not kick with
        if heading is not None:
            c = choose_head(heading, self.request.direction, cfg.heads,
                            None if ball is None else [ball])
            self.head, self.heading, self.turn = c.head, c.heading, c.turn
        elif ball is not None:
            self.head = ball
            self.heading = wrap_angle(self.request.direction - head_angles(cfg.heads)[ball])
            self.turn = None
        if ball is None or reading is None:
            self.phase = Phase.WAIT_BALL
            return None
        self.phase = Phase.WAIT_AIM
        if self.turn is None or abs(self.turn) > self.tolerance:
            return None
        self.phase = Phase.WAIT_CHARGE
        if not reading.heads[ball].charged:
            return None
        self.phase = Phase.FIRE
        self._fired_at, self._kicks_at_fire = t, reading.kicks
        return FireCommand(head=ball, power=self.request.power,
                           request_id=self.request.request_id)


def handler_head(ball_body: tuple[float, float] | None, reading: KickerReading | None,
                 current: int | None, config: KickerConfig) -> int | None:
    """The head whose ball handler should be on now, or None (all off).

    The head holding or sensing the ball; else, for a ball at ``ball_body`` (robot frame, m)
    within +-60 deg of a usable head, that head when the ball is nearer than ``handler_near``,
    or when it is ``current`` and the ball nearer than ``handler_far`` (hysteresis).
    """
    usable = range(config.heads)
    if reading is not None:
        at = reading.ball_at()
        if at is not None and at in usable:
            return at
    if ball_body is None:
        return None
    bx = check_range("handler_head", "ball_body[0]", ball_body[0], _FINITE, lo_open=True)
    by = check_range("handler_head", "ball_body[1]", ball_body[1], _FINITE, lo_open=True)
    d = math.hypot(bx, by)
    c = choose_head(0.0, math.atan2(by, bx), config.heads)
    if abs(c.turn) > _SECTOR:
        return None
    if d <= config.handler_near or (c.head == current and d <= config.handler_far):
        return c.head
    return None
