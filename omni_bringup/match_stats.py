"""The statistics of a played match, from what the simulator and the referee published (pure).

No ROS here: :mod:`omni_bringup.match` turns the messages into the plain records below, and
:func:`summarize` computes the summary ``omni-match`` prints, writes as JSON and draws
(:mod:`omni_bringup.report`). Every figure comes from the ground truth (``/sim/ground_truth``),
the referee (``/referee/command``, ``/referee/state``), the kick counter of each robot's kicker
(``kicker_state.kicks``) and the Role Engines' ``role_status``.

Definitions
-----------
Touch
    A robot touches the ball on the sample where the ball centre comes within ``reach`` of the
    robot centre (robot radius + ball radius + a small margin for the ball handler and the
    sampling), having been farther on the sample before. A robot that keeps the ball does not
    touch it again until the ball has left its reach.
In play
    From a command that lets the ball be played (START and every set piece: KICKOFF, FREEKICK,
    GOALKICK, THROWIN, CORNER, PENALTY, DROPPED_BALL) to the next stoppage (STOP, GOAL, HALT,
    PARK, END_HALF, END_GAME). Before the first command the ball is not in play.
Possession
    The team of the robot that touched the ball last holds it, from that touch until a touch by
    the other team, counted only while the ball is in play and started anew at every stoppage
    (the robot nearest the ball holds it from the restart if the ball is within its reach, else
    nobody until the first touch). The shares are of the possessed time, so they sum to 1 when
    anyone had the ball (both 0 otherwise).
Shot
    A kick whose ball path heads into the opponent goal mouth: at the first ground-truth sample
    at or after the kick (the kick counter is sampled with the kicker state, so a kick is seen up
    to one camera frame late), the ball moves at least ``min_shot_speed`` towards the goal line
    the kicker's team attacks (from the referee's sides of that half), and the straight line along
    its velocity crosses that line with ``|y| <= goal_width / 2``.
Pass
    A kick after which the next robot to touch the ball, before the next stoppage, is a
    team-mate of the kicker (not the kicker itself).
Distance
    The length of each robot's ground-truth path; a step faster than ``teleport_speed`` is the
    referee placing the robot and is not counted.
Time per role
    From each ``role_status`` of a robot to its next one (or the end of the match): the time it
    ran that role.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from omni_runtime.field import FieldGeometry

__all__ = [
    "TEAMS",
    "Command",
    "Kick",
    "MatchStats",
    "Pass",
    "RoleChange",
    "Shot",
    "Touch",
    "Track",
    "aggregate",
    "mean_interval",
    "rotations_per_minute",
    "steps",
    "summarize",
    "touches",
    "wilson_interval",
]

TEAMS = ("cyan", "magenta")
#: Commands after which the ball may be played; every other command stops play.
PLAY_COMMANDS = frozenset({"START", "KICKOFF", "FREEKICK", "GOALKICK", "THROWIN", "CORNER",
                           "PENALTY", "DROPPED_BALL"})
ROBOT_RADIUS = 0.25  # sim_bridge.world.SimParams.robot_radius, m


@dataclass
class Track:
    """The ground truth of a match, one row per sample.

    ``t`` (N,) sim time, s, non-decreasing; ``ball`` (N, 2) and ``ball_velocity`` (N, 2) in the
    field frame, m and m/s; ``robots`` the keys ``"cyan/r1"`` ...; ``poses`` (N, R, 3) x, y,
    theta of each robot, m and rad."""

    t: np.ndarray
    ball: np.ndarray
    ball_velocity: np.ndarray
    robots: tuple[str, ...]
    poses: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.t)
        if (self.ball.shape != (n, 2) or self.ball_velocity.shape != (n, 2)
                or self.poses.shape != (n, len(self.robots), 3)):
            raise ValueError(f"Track: shapes t {self.t.shape}, ball {self.ball.shape}, "
                             f"ball_velocity {self.ball_velocity.shape}, poses "
                             f"{self.poses.shape} do not agree for {len(self.robots)} robots")
        if n > 1 and np.any(np.diff(self.t) < 0.0):
            raise ValueError("Track: sample times decrease")

    @classmethod
    def from_rows(cls, robots: Sequence[str],
                  rows: Sequence[Sequence[float]] | np.ndarray) -> Track:
        """From rows ``(t, ball x, ball y, ball vx, ball vy, x1, y1, theta1, x2, ...)``."""
        a = np.asarray(rows, dtype=float).reshape(-1, 5 + 3 * len(robots))
        return cls(a[:, 0], a[:, 1:3], a[:, 3:5], tuple(robots),
                   a[:, 5:].reshape(len(a), len(robots), 3))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


@dataclass(frozen=True)
class Command:
    """One referee command: sim time, name (``"KICKOFF"``), team (``"cyan"``, ``""``)."""

    t: float
    name: str
    team: str = ""


@dataclass(frozen=True)
class Kick:
    """A kick fired by ``robot`` (``"cyan/r2"``), seen at sim time ``t``."""

    t: float
    robot: str


@dataclass(frozen=True)
class RoleChange:
    """``robot`` runs ``role`` (``"ATTACKER"``) from sim time ``t``."""

    t: float
    robot: str
    role: str


@dataclass(frozen=True)
class Touch:
    t: float
    robot: str


@dataclass(frozen=True)
class Shot:
    """A kick heading into the goal mouth: where the ball was, and where it would cross."""

    t: float
    robot: str
    x: float
    y: float
    goal_x: float
    goal_y: float
    speed: float


@dataclass(frozen=True)
class Pass:
    t: float
    robot: str
    receiver: str
    received_t: float


@dataclass
class MatchStats:
    """What :func:`summarize` finds; ``to_dict`` gives the JSON summary's statistics."""

    sim_seconds: float
    in_play_seconds: float
    goals: list[Command]
    possession: dict[str, float]
    kicks: dict[str, int]
    shots: list[Shot]
    passes: list[Pass]
    touches: int
    distance: dict[str, float]
    role_time: dict[str, dict[str, float]]
    per_team: dict[str, dict[str, int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.per_team = {team: {
            "kicks": self.kicks.get(team, 0),
            "shots": sum(1 for s in self.shots if _team(s.robot) == team),
            "passes": sum(1 for p in self.passes if _team(p.robot) == team),
            "goals": sum(1 for g in self.goals if g.team == team)} for team in TEAMS}

    def to_dict(self) -> dict[str, object]:
        return {
            "in_play_seconds": round(self.in_play_seconds, 3),
            "possession": {k: round(v, 4) for k, v in self.possession.items()},
            "shots": {team: v["shots"] for team, v in self.per_team.items()},
            "passes": {team: v["passes"] for team, v in self.per_team.items()},
            "kicks": {team: v["kicks"] for team, v in self.per_team.items()},
            "touches": self.touches,
            "goals": [asdict(g) for g in self.goals],
            "shot_list": [asdict(s) for s in self.shots],
            "pass_list": [asdict(p) for p in self.passes],
            "distance_m": {k: round(v, 3) for k, v in self.distance.items()},
            "role_seconds": {k: {r: round(s, 3) for r, s in v.items()}
                             for k, v in self.role_time.items()},
        }


def _team(robot: str) -> str:
    return robot.split("/", 1)[0]


def _contact(track: Track, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Ball-robot centre distances (N, R) and which robots have the ball within ``reach``."""
    d = np.hypot(*(track.poses[:, :, :2] - track.ball[:, None, :]).transpose(2, 0, 1))
    return d, d <= reach


def touches(track: Track, reach: float) -> list[Touch]:
    """Every touch (see the module docstring) in time order; ties in robot order."""
    if not len(track.t):
        return []
    _, near = _contact(track, reach)
    entered = near & ~np.vstack([np.zeros((1, near.shape[1]), dtype=bool), near[:-1]])
    rows, cols = np.nonzero(entered)  # row-major: time order, then robot order
    return [Touch(float(track.t[i]), track.robots[j]) for i, j in zip(rows, cols, strict=True)]


def _play_intervals(commands: Sequence[Command], end: float) -> list[tuple[float, float]]:
    """The spans of sim time the ball is in play, from the command stream."""
    spans: list[tuple[float, float]] = []
    start: float | None = None
    for c in sorted(commands, key=lambda c: c.t):
        if c.name in PLAY_COMMANDS:
            if start is None:
                start = c.t
        elif start is not None:
            spans.append((start, c.t))
            start = None
    if start is not None and end > start:
        spans.append((start, end))
    return spans


def _stoppages(commands: Sequence[Command]) -> list[float]:
    return sorted(c.t for c in commands if c.name not in PLAY_COMMANDS)


def _in_spans(t: float, spans: Sequence[tuple[float, float]]) -> bool:
    return any(a <= t < b for a, b in spans)


def _possession(track: Track, events: Sequence[Touch], spans: Sequence[tuple[float, float]],
                reach: float) -> dict[str, float]:
    held = dict.fromkeys(TEAMS, 0.0)
    dist, near = _contact(track, reach) if len(track.t) else (None, None)
    for a, b in spans:
        inside = iter([e for e in events if a < e.t < b])
        nxt = next(inside, None)
        lo = max(int(np.searchsorted(track.t, a, side="right")) - 1, 0)
        hi = int(np.searchsorted(track.t, b, side="left"))
        holder: str | None = None  # started anew at every restart: the robot on the ball, if any
        if near is not None and dist is not None and near[lo].any():
            holder = _team(track.robots[int(np.argmin(dist[lo]))])
        for i in range(lo, min(hi, len(track.t) - 1)):
            while nxt is not None and nxt.t <= track.t[i]:
                holder, nxt = _team(nxt.robot), next(inside, None)
            if holder is not None:
                held[holder] += float(min(track.t[i + 1], b) - max(track.t[i], a))
    total = sum(held.values())
    return {team: (v / total if total > 0 else 0.0) for team, v in held.items()}


def _attacked_goal_x(team: str, t: float, sides: Sequence[tuple[float, bool]],
                     half_length: float) -> float:
    """x of the goal line ``team`` attacks at ``t``; ``sides``: (from t, cyan defends -x)."""
    cyan_neg = True
    for since, neg in sorted(sides):
        if since <= t:
            cyan_neg = neg
    attacks_positive = cyan_neg if team == "cyan" else not cyan_neg
    return half_length if attacks_positive else -half_length


def _shot(kick: Kick, track: Track, sides: Sequence[tuple[float, bool]], field_: FieldGeometry,
          min_speed: float) -> Shot | None:
    i = int(np.searchsorted(track.t, kick.t, side="left"))
    if i >= len(track.t):
        return None
    (x, y), (vx, vy) = track.ball[i], track.ball_velocity[i]
    speed = math.hypot(vx, vy)
    goal_x = _attacked_goal_x(_team(kick.robot), kick.t, sides, field_.half_length)
    toward = vx * math.copysign(1.0, goal_x)
    if speed < min_speed or toward <= 0.0:
        return None
    s = (goal_x - x) / vx
    cross_y = y + s * vy
    if s < 0.0 or abs(cross_y) > field_.goal_width / 2.0:
        return None
    return Shot(kick.t, kick.robot, float(x), float(y), goal_x, float(cross_y), speed)


def _pass(kick: Kick, events: Sequence[Touch], stoppages: Sequence[float]) -> Pass | None:
    stop = next((s for s in stoppages if s > kick.t), math.inf)
    nxt = next((e for e in events if kick.t < e.t < stop), None)
    if nxt is None or nxt.robot == kick.robot or _team(nxt.robot) != _team(kick.robot):
        return None
    return Pass(kick.t, kick.robot, nxt.robot, nxt.t)


def steps(xy: np.ndarray, t: np.ndarray, teleport_speed: float = 10.0) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """Lengths of the steps between samples of the paths ``xy`` (N, K, 2) and which of them are
    motion (no faster than ``teleport_speed``), not a placement by the referee: (N-1, K) each."""
    step = np.hypot(*np.diff(xy, axis=0).transpose(2, 0, 1))
    dt = np.diff(t)[:, None]
    return step, step <= teleport_speed * np.maximum(dt, 1e-9)


def _distance(track: Track, teleport_speed: float) -> dict[str, float]:
    if len(track.t) < 2:
        return dict.fromkeys(track.robots, 0.0)
    step, moved = steps(track.poses[:, :, :2], track.t, teleport_speed)
    return {r: float(step[moved[:, j], j].sum()) for j, r in enumerate(track.robots)}


def _role_time(changes: Sequence[RoleChange], start: float,
               end: float) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    by_robot: dict[str, list[RoleChange]] = {}
    for c in sorted(changes, key=lambda c: c.t):
        by_robot.setdefault(c.robot, []).append(c)
    for robot, seq in sorted(by_robot.items()):
        times: dict[str, float] = {}
        for c, nxt in zip(seq, [*seq[1:], None], strict=True):
            a, b = max(c.t, start), min(nxt.t if nxt else end, end)
            if b > a:
                times[c.role] = times.get(c.role, 0.0) + b - a
        out[robot] = dict(sorted(times.items()))
    return out


def rotations_per_minute(track: Track) -> dict[str, float]:
    """Complete rotations per minute of each robot (chapter 6, Fig. 14b): the total variation of
    its heading over the track, in turns, per minute of sim time."""
    minutes = max(track.duration, 1e-9) / 60.0
    if len(track.t) < 2:
        return dict.fromkeys(track.robots, 0.0)
    turned = np.abs(np.remainder(np.diff(track.poses[:, :, 2], axis=0) + math.pi,
                                 2.0 * math.pi) - math.pi).sum(axis=0)
    return {r: float(turned[j]) / (2.0 * math.pi) / minutes for j, r in enumerate(track.robots)}


def summarize(track: Track, *, commands: Sequence[Command] = (), kicks: Sequence[Kick] = (),
              roles: Sequence[RoleChange] = (), sides: Sequence[tuple[float, bool]] = (),
              field_: FieldGeometry | None = None, reach_margin: float = 0.05,
              min_shot_speed: float = 0.5, teleport_speed: float = 10.0) -> MatchStats:
    """The statistics of one match (definitions in the module docstring).

    ``sides``: ``(sim time, cyan_defends_negative_x)`` from the referee's states (cyan defends -x
    before the first). ``reach_margin``: added to robot and ball radius for a touch, m."""
    f = field_ or FieldGeometry()
    end = float(track.t[-1]) if len(track.t) else 0.0
    start = float(track.t[0]) if len(track.t) else 0.0
    reach = ROBOT_RADIUS + f.ball_radius + reach_margin
    events = touches(track, reach)
    spans = _play_intervals(commands, end)
    stops = _stoppages(commands)
    kicks = sorted(kicks, key=lambda k: k.t)
    kick_count = dict.fromkeys(TEAMS, 0)
    for k in kicks:
        kick_count[_team(k.robot)] = kick_count.get(_team(k.robot), 0) + 1
    shots = [s for k in kicks if (s := _shot(k, track, sides, f, min_shot_speed))]
    passes = [p for k in kicks if (p := _pass(k, events, stops))]
    return MatchStats(
        sim_seconds=end - start,
        in_play_seconds=sum(min(b, end) - max(a, start) for a, b in spans
                            if min(b, end) > max(a, start)),
        goals=[c for c in sorted(commands, key=lambda c: c.t) if c.name == "GOAL"],
        possession=_possession(track, events, spans, reach),
        kicks=kick_count, shots=shots, passes=passes, touches=len(events),
        distance=_distance(track, teleport_speed),
        role_time=_role_time(roles, start, end))


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % for the default ``z``)."""
    if n <= 0:
        return (0.0, 1.0)
    if not 0 <= successes <= n:
        raise ValueError(f"wilson_interval: {successes} successes out of {n}")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(values: Sequence[float],
                  confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean and Student-t confidence interval ``(mean, low, high)``; with fewer than two values
    the interval is unbounded (``-inf, inf``)."""
    from scipy.stats import t as student_t

    if not values:
        raise ValueError("mean_interval: no values")
    mean = statistics.fmean(values)
    if len(values) < 2:
        return (mean, -math.inf, math.inf)
    half = float(student_t.ppf(0.5 + confidence / 2.0, len(values) - 1)) * (
        statistics.stdev(values) / math.sqrt(len(values)))
    return (mean, mean - half, mean + half)


def aggregate(scores: Sequence[Mapping[str, int]]) -> dict[str, Any]:
    """Win / draw / loss of cyan over several matches, the win rate with its Wilson 95 %
    interval and the mean goal difference (cyan - magenta) with its t 95 % interval."""
    diffs = [int(s["cyan"]) - int(s["magenta"]) for s in scores]
    wins, draws = sum(d > 0 for d in diffs), sum(d == 0 for d in diffs)
    low, high = wilson_interval(wins, len(diffs))
    if not diffs:
        raise ValueError("aggregate: no matches")
    mean, dlow, dhigh = mean_interval(diffs)
    return {"matches": len(diffs), "cyan_wins": wins, "draws": draws,
            "cyan_losses": len(diffs) - wins - draws, "cyan_win_rate": wins / len(diffs),
            "cyan_win_rate_ci95": [low, high], "mean_goal_difference": mean,
            # JSON has no infinity: an unbounded end (one match) is null
            "mean_goal_difference_ci95": [v if math.isfinite(v) else None
                                          for v in (dlow, dhigh)]}
