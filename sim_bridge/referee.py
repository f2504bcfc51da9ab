"""Automatic referee of the simulated match, driven by sim time (pure Python, no ROS).

It plays the part of the MSL referee box: it watches the ball, the robots and who touched the ball
last, and issues the commands of ``omni_msgs/RefereeCommand`` (STOP, START, KICKOFF, GOALKICK,
THROWIN, CORNER, GOAL, DROPPED_BALL, END_HALF, END_GAME; FREEKICK, PENALTY, HALT and PARK exist in
the enum but are never issued, since no fouls are judged). The simulator teleports the ball and
the robots where the referee says.

API
---
``Referee(field: FieldGeometry, config: RefereeConfig = RefereeConfig())``

``referee.start()``
    Arms the match. The next ``update`` opens the first half: STOP plus the kick-off placements,
    then KICKOFF, then START (below). Calling it twice raises ``RuntimeError``.

``referee.update(t, ball, robots, last_touch) -> RefereeOutput``
    Call once per tick (any rate), with

    - ``t``: sim time, s; it must not decrease;
    - ``ball``: ``(x, y, z)`` of the ball centre in the field frame, m;
    - ``robots``: ``{"cyan/r1": (x, y), ...}`` in the field frame, m (a third element, theta, is
      allowed and unused); robots missing from a tick keep their last known position;
    - ``last_touch``: ``(team, robot)`` such as ``("cyan", "r2")``, or ``None``. Either the robot
      touching the ball this tick (``None`` when nobody does) or the most recent toucher (held):
      a touch is registered whenever the value differs from the previous tick's.

    ``RefereeOutput`` holds

    - ``commands``: the commands issued this tick, in order (each appears exactly once over the
      whole stream); a ``Command`` has ``command`` (``CommandType``), ``team`` (``Team``),
      ``counter`` (1, 2, 3, ... with no gaps), ``ball_placement`` (``(x, y)`` for set-piece
      commands, else ``None``), ``stamp`` (sim time), and ``name`` (``"KICKOFF"``);
    - ``ball_placement``: ``(x, y)`` to teleport the ball to now (resting on the carpet), or None;
    - ``robot_placements``: ``{"cyan/r1": (x, y, theta)}`` to teleport now (empty most ticks).

``referee.state -> RefereeState``
    ``stage`` (``Stage``), ``command``, ``team``, ``counter`` and ``ball_placement`` of the command
    in force, ``score_cyan``, ``score_magenta``, ``half_time_elapsed``, ``half_time_left`` (s),
    ``cyan_defends_negative_x``.

``referee.rejected``: a ``Counter`` of refused inputs by reason.

``CommandType``, ``Team`` and ``Stage`` are ``IntEnum`` s whose names *and* values are those of
``RefereeCommand.msg`` / ``RefereeState.msg`` (``CommandType.THROWIN == 5``,
``Team.MAGENTA == 2``, ``Stage.SECOND_HALF == 3``), so the node maps them 1:1.

Rules (where the MSL rules leave a choice, the choice is stated)
--------------------------------------------------------------
Sequence of a stoppage. STOP (with the ball placement, and for a kick-off the placement of every
robot, in ``RefereeOutput``) -> wait at least ``min_stop`` s and until every restricted robot is
``set_piece_distance`` (default 2.0 m, the distance of the MSL rules of the 12 m x 8 m era) from
the placed ball -> the set-piece command for the taking team (``KICKOFF cyan``, ``THROWIN
magenta``, ...): from now the taker may play the ball -> START (free play) as soon as a robot of
the taking team touches the ball, or the ball has moved ``ball_moved_distance`` from its spot (by
anyone), or ``take_timeout`` (10 s) has passed. The restricted robots are the opponents of the
taking team (both teams for a dropped ball, with ``dropped_ball_distance``, default 1.0 m). If
they still are too close ``distance_timeout`` s after the STOP, the referee moves each offender
itself: ``robot_placements`` puts it ``set_piece_distance + relocation_margin`` from the ball,
on the ray from the ball through the robot when that spot is inside the field and clear of the
other robots, else rotated in 15 degree steps; the command is issued on the same tick. The
command is never issued on the tick of its STOP (the robots' positions arrive a tick late). If
the ball has strayed from its spot when the command is issued, it is placed again. The distance
is not policed after the command, and an opponent's touch during the set piece is not punished.

Clock. The half clock runs only in free play, from START to the next stoppage (MSL: the clock is
stopped on STOP); the set-piece phase between the command and START (at most ``take_timeout``) does
not count. When it reaches ``half_length`` the half ends on that tick: STOP (if play was on),
END_HALF; after the first half the stage is HALF_TIME for ``half_time_break`` s, then the second
half opens with the sides swapped (cyan defends -x in the first half by default,
``cyan_defends_negative_x``) and the kick-off for the team that did not kick off the first half
(``first_kickoff``, default cyan). After the second half: STOP, END_HALF, END_GAME, stage ENDED; no
extra time. A goal or ball-out detected on the last tick of a half is scored/recorded but the set
piece that would follow is dropped.

Kick-off. Ball on the centre spot; every robot placed: keeper (``keeper``, r1) on its own goal
line (``keeper_inset`` in front of it), the kick-off taker (``kickoff_taker``, r2) of the
kick-off team ``taker_offset`` from the ball on its own side, its other robots on an arc of radius
``centre_circle_radius + relocation_margin`` in its own half, the opponents' field players on an
arc of radius ``set_piece_distance + relocation_margin`` in their own half; all facing the ball.
Kick-off goes to the team conceding a goal, and at a half's start as said above.

Goal. The ball centre crosses a goal line by more than the ball radius, and at the crossing
(interpolated between the last two ball positions) ``|y| <= goal_width / 2`` and
``z < goal_height``: STOP, GOAL for the team attacking that goal (an own goal counts for the
opponents), score up, then the kick-off for the other team.

Ball out. Over a touch line by more than its radius: THROWIN for the team that did not touch it
last, at the crossing point on the line moved ``line_inset`` into the field (and at least
``line_inset`` from the goal lines). Over a goal line, not a goal: GOALKICK for the defenders if
the attackers touched it last, CORNER for the attackers if the defenders did. Goal kick spot: the
corner of the penalty area (``penalty_area_depth`` from the goal line, ``penalty_area_width / 2``
to the side; the field defines no separate goal area) on the side the ball went out; corner
spot: the corner on that side, ``line_inset`` inside both lines. Nobody has touched the ball
yet: a touch-line out gives a DROPPED_BALL at the throw-in spot, a goal-line out a GOALKICK.

Stuck ball. In free play, a ball that has stayed within ``stuck_radius`` of one point for
``stuck_time`` s gives STOP, DROPPED_BALL (team NONE) where it lies, moved ``line_inset`` inside
the lines and out of a penalty area onto its front line.

Bad input. A non-finite or malformed ball is ignored for that tick (no ball event, the clock
still runs) and counted; unknown robot keys, non-finite robot positions and unknown
``last_touch`` values likewise. A time earlier than the previous one, or non-finite, is refused:
the whole tick is ignored (empty output) and counted, no exception. The same input sequence always
gives the same output sequence (no randomness, canonical iteration order).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from omni_runtime.config import check_fields, from_mapping
from omni_runtime.field import FieldGeometry
from omni_runtime.names import TEAMS
from omni_runtime.referee_codes import CommandType, Stage, Team

__all__ = [
    "Command",
    "CommandType",
    "Referee",
    "RefereeConfig",
    "RefereeOutput",
    "RefereeState",
    "Stage",
    "Team",
]

Point2 = tuple[float, float]
Point3 = tuple[float, float, float]
Pose2 = tuple[float, float, float]

_EPS = 1e-9


@dataclass(frozen=True)
class Command:
    """One issued command (``omni_msgs/RefereeCommand``)."""

    command: CommandType
    team: Team
    counter: int
    ball_placement: Point2 | None
    stamp: float

    @property
    def name(self) -> str:
        return self.command.name


@dataclass
class RefereeOutput:
    """What one ``update`` produced: new commands and teleports to apply now."""

    commands: list[Command] = field(default_factory=list)
    ball_placement: Point2 | None = None
    robot_placements: dict[str, Pose2] = field(default_factory=dict)


@dataclass(frozen=True)
class RefereeState:
    """The match as the referee sees it (``omni_msgs/RefereeState``)."""

    stage: Stage
    command: CommandType
    team: Team
    counter: int
    ball_placement: Point2 | None
    score_cyan: int
    score_magenta: int
    half_time_elapsed: float
    half_time_left: float
    cyan_defends_negative_x: bool


@dataclass(frozen=True)
class RefereeConfig:
    """Rules parameters (SI units). Invalid values raise ``ValueError``."""

    half_length: float = 600.0
    """Playing time of a half, s."""
    half_time_break: float = 60.0
    """Break between the halves, s of sim time."""
    first_kickoff: str = "cyan"
    """Team kicking off the first half; the other one kicks off the second."""
    cyan_defends_negative_x: bool = True
    """Side cyan defends in the first half (swapped in the second)."""
    team_size: int = 4
    """Robots per team, named r1 .. rN."""
    keeper: str = "r1"
    """Goalkeeper, placed in its goal at kick-offs."""
    kickoff_taker: str = "r2"
    """Robot placed next to the ball at its team's kick-offs."""
    set_piece_distance: float = 2.0
    """Distance the opponents keep from the ball at a set piece (and kick-off), m."""
    dropped_ball_distance: float = 1.0
    """Distance every robot keeps from the ball at a dropped ball, m."""
    min_stop: float = 1.0
    """Shortest time between STOP and the set-piece command, s."""
    distance_timeout: float = 5.0
    """Time after STOP after which offenders of the distance rule are moved by the referee, s."""
    take_timeout: float = 10.0
    """Time after the set-piece command after which START comes without a touch, s."""
    ball_moved_distance: float = 0.1
    """Ball displacement from its spot that counts as the set piece taken (and as strayed), m."""
    stuck_time: float = 15.0
    """Time the ball may stay still in play before a dropped ball, s."""
    stuck_radius: float = 0.2
    """Radius within which the ball counts as still, m."""
    line_inset: float = 0.25
    """Set-piece spots on a line are moved this far into the field, m."""
    relocation_margin: float = 0.3
    """Extra distance beyond the required one when the referee places robots, m."""
    robot_clearance: float = 0.6
    """Least centre distance between robots the referee places, m."""
    keeper_inset: float = 0.3
    """Keeper placed this far in front of its goal line at kick-offs, m."""
    taker_offset: float = 0.35
    """Kick-off taker placed this far from the ball, m."""
    place_robots: bool = False
    """Teleport every robot to its kick-off spot at a kick-off. Off by default, as in the MSL
    rules: during the STOP the robots take their positions themselves (and their
    self-localization never sees a jump); the referee only moves offenders of the distance rule
    after ``distance_timeout``. On: a fixture that starts every kick-off from the same spots."""

    def __post_init__(self) -> None:
        check_fields(self, [f.name for f in fields(self) if f.type in ("float", float)])
        for name in ("half_length", "set_piece_distance", "dropped_ball_distance",
                     "take_timeout", "ball_moved_distance", "stuck_time", "stuck_radius"):
            if getattr(self, name) <= 0:
                raise ValueError(f"RefereeConfig.{name} must be > 0")
        if self.first_kickoff not in TEAMS:
            raise ValueError(f"RefereeConfig.first_kickoff {self.first_kickoff!r} is not one of "
                             f"{', '.join(TEAMS)}")
        for flag in ("cyan_defends_negative_x", "place_robots"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"RefereeConfig.{flag} must be a bool")
        if isinstance(self.team_size, bool) or not isinstance(self.team_size, int) \
                or not 2 <= self.team_size <= 11:
            raise ValueError(f"RefereeConfig.team_size {self.team_size!r}: an int in 2..11")
        names = self.robot_names
        if self.keeper not in names or self.kickoff_taker not in names \
                or self.keeper == self.kickoff_taker:
            raise ValueError(f"RefereeConfig: keeper {self.keeper!r} and kickoff_taker "
                             f"{self.kickoff_taker!r} must be two different robots of {names}")

    @property
    def robot_names(self) -> tuple[str, ...]:
        return tuple(f"r{i}" for i in range(1, self.team_size + 1))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> RefereeConfig:
        """From a YAML mapping; unknown keys are refused with the list of known ones."""
        return from_mapping(cls, data)


class _Phase:
    IDLE = "idle"          # before the match, or after it
    STOPPED = "stopped"    # a set piece is pending: waiting for time and distance
    TAKING = "taking"      # the set-piece command is out: waiting for the taker
    PLAY = "play"          # free play, the clock runs
    HALF_TIME = "half_time"


@dataclass
class _SetPiece:
    command: CommandType
    team: Team                 # taking team; NONE for a dropped ball
    spot: Point2
    distance: float
    restricted: tuple[str, ...]  # robot keys that must keep the distance
    since: float               # sim time of its STOP
    issued: float = math.nan   # sim time of the command


def _dist(a: Sequence[float], b: Sequence[float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _clamp(v: float, lim: float) -> float:
    return max(-lim, min(lim, v))


def _finite_tuple(value: Any, sizes: tuple[int, ...]) -> tuple[float, ...] | None:
    try:
        if isinstance(value, (str, bytes)) or len(value) not in sizes:
            return None
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        return None
    return out if all(math.isfinite(v) for v in out) else None


class Referee:
    """The automatic referee; see the module docstring for the API and the rules."""

    def __init__(self, field: FieldGeometry, config: RefereeConfig | None = None) -> None:
        self.field = field
        self.config = config if config is not None else RefereeConfig()
        self.rejected: Counter[str] = Counter()
        self._names = self.config.robot_names
        self._keys = tuple(f"{team}/{r}" for team in TEAMS for r in self._names)
        self._robots: dict[str, Point2] = {}
        self._stage = Stage.PRE_GAME
        self._phase = _Phase.IDLE
        self._armed = False
        self._open_with_kickoff = True
        self._counter = 0
        self._current = Command(CommandType.STOP, Team.NONE, 0, None, 0.0)
        self._score = {Team.CYAN: 0, Team.MAGENTA: 0}
        self._elapsed = 0.0
        self._cyan_neg = self.config.cyan_defends_negative_x
        self._t: float | None = None
        self._prev_ball: Point3 | None = None
        self._touch_input: tuple[str, str] | None = None
        self._last_toucher: Team = Team.NONE
        self._set_piece: _SetPiece | None = None
        self._half_end = 0.0
        self._stuck: tuple[Point2, float] = ((0.0, 0.0), 0.0)
        self._first_kickoff = Team.of(self.config.first_kickoff)

    # ------------------------------------------------------------------ public

    def start(self, kickoff: bool = True) -> None:
        """Arm the match; the next ``update`` opens the first half with its kick-off.

        ``kickoff=False`` opens it straight in free play (START, no placements), for scenario
        tests that place robots and ball themselves.
        """
        if self._armed or self._stage is not Stage.PRE_GAME:
            raise RuntimeError("Referee.start(): the match has already been started")
        self._armed = True
        self._open_with_kickoff = kickoff

    @property
    def state(self) -> RefereeState:
        half = self.config.half_length
        return RefereeState(
            stage=self._stage,
            command=self._current.command,
            team=self._current.team,
            counter=self._current.counter,
            ball_placement=self._current.ball_placement,
            score_cyan=self._score[Team.CYAN],
            score_magenta=self._score[Team.MAGENTA],
            half_time_elapsed=self._elapsed,
            half_time_left=max(0.0, half - self._elapsed),
            cyan_defends_negative_x=self._cyan_neg,
        )

    def update(self, t: float, ball: Sequence[float] | None,
               robots: Mapping[str, Sequence[float]],
               last_touch: tuple[str, str] | None = None) -> RefereeOutput:
        """One tick at sim time ``t``; see the module docstring."""
        out = RefereeOutput()
        try:
            t = float(t)
        except (TypeError, ValueError):
            self.rejected["malformed time"] += 1
            return out
        if not math.isfinite(t):
            self.rejected["non-finite time"] += 1
            return out
        if self._t is not None and t < self._t:
            self.rejected["time went backwards"] += 1
            return out
        dt = 0.0 if self._t is None else t - self._t
        self._t = t

        b = self._take_ball(ball)
        self._take_robots(robots)
        touch = self._take_touch(last_touch)

        phase = self._phase
        if phase == _Phase.PLAY:
            self._elapsed = min(self.config.half_length, self._elapsed + dt)

        if self._armed:
            self._armed = False
            if self._open_with_kickoff:
                self._begin_half(t, Stage.FIRST_HALF, out)
            else:
                self._stage = Stage.FIRST_HALF
                self._emit(CommandType.START, Team.NONE, None, t, out)
                self._phase = _Phase.PLAY
        elif phase == _Phase.HALF_TIME and t >= self._half_end + self.config.half_time_break:
            self._begin_half(t, Stage.SECOND_HALF, out)
        elif phase == _Phase.STOPPED:
            self._try_issue(t, b, out)
        elif phase == _Phase.TAKING:
            self._try_start(t, b, touch, out)

        if self._phase == _Phase.PLAY and b is not None:
            self._play(t, b, out)
        if phase == _Phase.PLAY and self._elapsed >= self.config.half_length - _EPS:
            self._end_half(t, out)

        if out.ball_placement is not None:
            self._prev_ball = (*out.ball_placement, self.field.ball_radius)
        elif b is not None:
            self._prev_ball = b
        return out

    # ------------------------------------------------------------------ input

    def _take_ball(self, ball: Any) -> Point3 | None:
        if ball is None:
            self.rejected["no ball position"] += 1
            return None
        b = _finite_tuple(ball, (3,))
        if b is None:
            self.rejected["non-finite or malformed ball position"] += 1
            return None
        return (b[0], b[1], b[2])

    def _take_robots(self, robots: Any) -> None:
        if not isinstance(robots, Mapping):
            self.rejected["malformed robots mapping"] += 1
            return
        for key, value in robots.items():
            if key not in self._keys:
                self.rejected["unknown robot key"] += 1
                continue
            p = _finite_tuple(value, (2, 3))
            if p is None:
                self.rejected["non-finite or malformed robot position"] += 1
                continue
            self._robots[key] = (p[0], p[1])

    def _take_touch(self, last_touch: Any) -> Team | None:
        """The team of a new touch this tick, else None."""
        if last_touch is None:
            self._touch_input = None
            return None
        ok = (not isinstance(last_touch, (str, bytes)) and isinstance(last_touch, Sequence)
              and len(last_touch) == 2 and last_touch[0] in TEAMS
              and last_touch[1] in self._names)
        if not ok:
            self.rejected["unknown last_touch"] += 1
            return None
        value = (str(last_touch[0]), str(last_touch[1]))
        new = value != self._touch_input
        self._touch_input = value
        team = Team.of(value[0])
        self._last_toucher = team
        return team if new else None

    # ------------------------------------------------------------------ sides

    def _defends_negative(self, team: Team) -> bool:
        return self._cyan_neg if team is Team.CYAN else not self._cyan_neg

    def _defender_of(self, positive_end: bool) -> Team:
        """The team defending the goal at +x (``positive_end``) or at -x."""
        cyan_here = self._cyan_neg != positive_end
        return Team.CYAN if cyan_here else Team.MAGENTA

    def _team_keys(self, team: Team) -> tuple[str, ...]:
        return tuple(f"{team.label}/{r}" for r in self._names)

    # ------------------------------------------------------------------ commands

    def _emit(self, command: CommandType, team: Team, placement: Point2 | None, t: float,
              out: RefereeOutput) -> None:
        self._counter += 1
        c = Command(command, team, self._counter, placement, t)
        self._current = c
        out.commands.append(c)

    def _stop(self, t: float, out: RefereeOutput) -> None:
        """STOP, unless play is already stopped."""
        if self._phase in (_Phase.PLAY, _Phase.TAKING):
            self._emit(CommandType.STOP, Team.NONE, None, t, out)
            self._phase = _Phase.STOPPED

    def _pend(self, t: float, command: CommandType, team: Team, spot: Point2,
              out: RefereeOutput) -> None:
        """STOP and a pending set piece with its ball placement."""
        self._stop(t, out)
        if team is Team.NONE:
            distance = self.config.dropped_ball_distance
            restricted = self._keys
        else:
            distance = self.config.set_piece_distance
            restricted = self._team_keys(team.other())
        self._set_piece = _SetPiece(command, team, spot, distance, restricted, t)
        self._phase = _Phase.STOPPED
        out.ball_placement = spot

    def _begin_half(self, t: float, stage: Stage, out: RefereeOutput) -> None:
        self._stage = stage
        self._elapsed = 0.0
        if stage is Stage.SECOND_HALF:
            self._cyan_neg = not self.config.cyan_defends_negative_x
            team = self._first_kickoff.other()
        else:
            team = self._first_kickoff
        self._emit(CommandType.STOP, Team.NONE, None, t, out)
        self._kickoff(t, team, out)

    def _kickoff(self, t: float, team: Team, out: RefereeOutput) -> None:
        self._pend(t, CommandType.KICKOFF, team, (0.0, 0.0), out)
        if not self.config.place_robots:
            return
        placements = self._kickoff_placements(team)
        out.robot_placements.update(placements)
        for key, (x, y, _) in placements.items():
            self._robots[key] = (x, y)

    def _end_half(self, t: float, out: RefereeOutput) -> None:
        self._elapsed = self.config.half_length
        self._stop(t, out)
        self._set_piece = None
        out.ball_placement = None
        out.robot_placements.clear()
        self._emit(CommandType.END_HALF, Team.NONE, None, t, out)
        if self._stage is Stage.FIRST_HALF:
            self._stage = Stage.HALF_TIME
            self._phase = _Phase.HALF_TIME
            self._half_end = t
        else:
            self._emit(CommandType.END_GAME, Team.NONE, None, t, out)
            self._stage = Stage.ENDED
            self._phase = _Phase.IDLE

    def _try_issue(self, t: float, ball: Point3 | None, out: RefereeOutput) -> None:
        sp = self._set_piece
        assert sp is not None
        cfg = self.config
        if t - sp.since < cfg.min_stop - _EPS or t <= sp.since:
            return
        offenders = [k for k in sp.restricted
                     if k in self._robots and _dist(self._robots[k], sp.spot) < sp.distance]
        if offenders:
            if t - sp.since < max(cfg.distance_timeout, cfg.min_stop) - _EPS:
                return
            placements = self._relocate(offenders, sp)
            out.robot_placements.update(placements)
            for key, (x, y, _) in placements.items():
                self._robots[key] = (x, y)
        if ball is not None and _dist(ball, sp.spot) > cfg.ball_moved_distance:
            out.ball_placement = sp.spot
        self._emit(sp.command, sp.team, sp.spot, t, out)
        sp.issued = t
        self._phase = _Phase.TAKING

    def _try_start(self, t: float, ball: Point3 | None, touch: Team | None,
                   out: RefereeOutput) -> None:
        sp = self._set_piece
        assert sp is not None
        taken = (touch is not None and (sp.team is Team.NONE or touch is sp.team)) \
            or (ball is not None and _dist(ball, sp.spot) > self.config.ball_moved_distance) \
            or t - sp.issued >= self.config.take_timeout - _EPS
        if not taken:
            return
        self._emit(CommandType.START, Team.NONE, None, t, out)
        self._set_piece = None
        self._phase = _Phase.PLAY
        where = (ball[0], ball[1]) if ball is not None else sp.spot
        self._stuck = (where, t)

    # ------------------------------------------------------------------ free play

    def _play(self, t: float, ball: Point3, out: RefereeOutput) -> None:
        f = self.field
        r = f.ball_radius
        X = f.half_length + r
        Y = f.half_width + r
        x1, y1 = ball[0], ball[1]
        if abs(x1) > X or abs(y1) > Y:
            self._ball_out(t, self._prev_ball or ball, ball, X, Y, out)
            return
        anchor, since = self._stuck
        if _dist(ball, anchor) > self.config.stuck_radius:
            self._stuck = ((x1, y1), t)
        elif t - since >= self.config.stuck_time - _EPS:
            self._pend(t, CommandType.DROPPED_BALL, Team.NONE, self._dropped_spot(x1, y1), out)

    def _ball_out(self, t: float, p0: Point3, p1: Point3, X: float, Y: float,
                  out: RefereeOutput) -> None:
        def frac(a0: float, a1: float, lim: float) -> float:
            if abs(a1) <= lim:
                return math.inf
            if abs(a0) >= lim:
                return 0.0
            return (math.copysign(lim, a1) - a0) / (a1 - a0)

        s_x = frac(p0[0], p1[0], X)
        s_y = frac(p0[1], p1[1], Y)
        s = min(s_x, s_y)
        cx, cy, cz = (p0[i] + s * (p1[i] - p0[i]) for i in range(3))
        f = self.field
        cfg = self.config
        side = 1.0 if cy >= 0.0 else -1.0
        toucher = self._last_toucher
        if s_x <= s_y:  # over a goal line
            positive = p1[0] > 0.0
            end = 1.0 if positive else -1.0
            defender = self._defender_of(positive)
            attacker = defender.other()
            if abs(cy) <= f.goal_width / 2.0 and cz < f.goal_height:
                self._stop(t, out)
                self._score[attacker] += 1
                self._emit(CommandType.GOAL, attacker, None, t, out)
                self._kickoff(t, defender, out)
                return
            if toucher is defender:
                corner = (end * (f.half_length - cfg.line_inset),
                          side * (f.half_width - cfg.line_inset))
                self._pend(t, CommandType.CORNER, attacker, corner, out)
            else:
                gy = min(f.penalty_area_width / 2.0, f.half_width - cfg.line_inset)
                gx = max(f.half_length - f.penalty_area_depth, 0.0)
                self._pend(t, CommandType.GOALKICK, defender, (end * gx, side * gy), out)
            return
        # over a touch line
        spot = (_clamp(cx, f.half_length - cfg.line_inset), side * (f.half_width - cfg.line_inset))
        if toucher is Team.NONE:
            self._pend(t, CommandType.DROPPED_BALL, Team.NONE, spot, out)
        else:
            self._pend(t, CommandType.THROWIN, toucher.other(), spot, out)

    def _dropped_spot(self, x: float, y: float) -> Point2:
        f = self.field
        inset = self.config.line_inset
        x = _clamp(x, f.half_length - inset)
        y = _clamp(y, f.half_width - inset)
        front = f.half_length - f.penalty_area_depth
        if abs(x) > front and abs(y) <= f.penalty_area_width / 2.0:
            x = math.copysign(front, x)
        return (x, y)

    # ------------------------------------------------------------------ placements

    def _kickoff_placements(self, kick_team: Team) -> dict[str, Pose2]:
        f = self.field
        cfg = self.config
        out: dict[str, Pose2] = {}
        lim_x = f.half_length - 0.3
        lim_y = f.half_width - 0.3
        for team in (Team.CYAN, Team.MAGENTA):
            g = -1.0 if self._defends_negative(team) else 1.0  # sign of the own half
            spots: dict[str, Point2] = {cfg.keeper: (g * (f.half_length - cfg.keeper_inset), 0.0)}
            field_players = [r for r in self._names if r != cfg.keeper]
            if team is kick_team:
                spots[cfg.kickoff_taker] = (g * cfg.taker_offset, 0.0)
                field_players.remove(cfg.kickoff_taker)
                radius = f.centre_circle_radius + cfg.relocation_margin
            else:
                radius = cfg.set_piece_distance + cfg.relocation_margin
            n = len(field_players)
            for i, r in enumerate(field_players):
                a = math.radians(-60.0 + 120.0 * i / (n - 1)) if n > 1 else 0.0
                x = g * min(radius * math.cos(a), lim_x)
                y = _clamp(radius * math.sin(a), lim_y)
                spots[r] = (x, y)
            for r in self._names:
                x, y = spots[r]
                out[f"{team.label}/{r}"] = (x, y, math.atan2(-y, -x))
        return out

    def _relocate(self, offenders: list[str], sp: _SetPiece) -> dict[str, Pose2]:
        f = self.field
        cfg = self.config
        sx, sy = sp.spot
        lim_x = f.half_length - 0.3
        lim_y = f.half_width - 0.3
        placed: dict[str, Pose2] = {}
        fixed = [p for k, p in sorted(self._robots.items()) if k not in offenders]
        base_r = sp.distance + cfg.relocation_margin
        for key in offenders:
            rx, ry = self._robots[key]
            if math.hypot(rx - sx, ry - sy) > 1e-6:
                base = math.atan2(ry - sy, rx - sx)
            else:
                g = -1.0 if self._defends_negative(Team.of(key.split("/")[0])) else 1.0
                base = math.atan2(-sy, g * f.half_length - sx)
            others = fixed + [(p[0], p[1]) for p in placed.values()]
            choice: Point2 | None = None
            for radius in (base_r, base_r + 0.5, base_r + 1.0, base_r + 2.0):
                for k in range(25):  # 0, +15, -15, +30, ... , +180 degrees
                    step = (k + 1) // 2 * (1 if k % 2 else -1)
                    a = base + math.radians(15.0 * step)
                    p = (sx + radius * math.cos(a), sy + radius * math.sin(a))
                    if abs(p[0]) <= lim_x and abs(p[1]) <= lim_y \
                            and all(_dist(p, q) >= cfg.robot_clearance for q in others):
                        choice = p
                        break
                if choice is not None:
                    break
            if choice is None:  # crowded field: far enough from the ball, ignore the others
                for k in range(25):
                    step = (k + 1) // 2 * (1 if k % 2 else -1)
                    a = base + math.radians(15.0 * step)
                    p = (sx + base_r * math.cos(a), sy + base_r * math.sin(a))
                    if abs(p[0]) <= lim_x and abs(p[1]) <= lim_y:
                        choice = p
                        break
            if choice is None:
                choice = (_clamp(sx + base_r * math.cos(base), lim_x),
                          _clamp(sy + base_r * math.sin(base), lim_y))
            placed[key] = (choice[0], choice[1], math.atan2(sy - choice[1], sx - choice[0]))
        return placed
