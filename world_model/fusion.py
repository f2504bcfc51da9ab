"""Team world-model construction: every robot's view fused into one model (chapter 7.1).

Pure, no ROS. Each robot reports a :class:`Report` (its LocalWorld as plain data): its own pose
with covariance and confidence, the ball and the other robots it saw, each an anisotropic
Gaussian with a confidence. Robots share *measurements*, not estimates, and
:class:`WorldModelConstructor` turns the reports of one vision tick into a :class:`TeamModel`:

* own robots from their own reports (pose, velocity, confidence, has_ball); a robot silent for
  longer than ``age_out`` is inactive and its sightings are no longer used, until it reports again;
* the ball and the opponents as tracks (:mod:`world_model.tracking`), each a first-order
  (constant-velocity) Kalman filter with a confidence.

The rules of 7.1, in the order a sighting meets them:

1. "Objects further than a specific distance could be said to be totally inaccurate": a sighting
   farther than ``max_sighting_distance`` from the robot that saw it is ignored.
2. "Closer objects are assumed to be of more accuracy": the reported covariance is widened
   until it is at least ``sigma(d)^2``, ``sigma(d) = sigma_base + sigma_per_metre * d``, along
   every axis (a floor, not a sum: a reporter that already grew it with the distance, as the
   localization node does, is not counted twice), then divided by the sighting's confidence;
   the fused position is the covariance-weighted mean, so the closer sighting dominates. A
   sighting older than the fusion time (a late report) is grown by the distance the object
   could have covered since, ``(max_speed * age / 3)^2``.
3. Teammates seen as obstacles are not opponents: an obstacle coloured as a teammate, or one
   within ``teammate_radius`` of an active teammate's reported pose (or within
   ``teammate_max_radius`` and inside the ``gate_chi2`` ellipse of both covariances), is dropped.
4. "An object in the field cannot move faster than an extreme value": a sighting may join a track
   only if the object could have got there at its ``max_speed`` since the track's last update.
   A sighting refused so (for the ball: by every ball track; for an opponent: by the track it
   lies on, within ``separation``) is counted in ``stats["speed gated"]`` and not fused.
5. "filters unwanted duplicates": per report, sightings are assigned to tracks by
   :func:`scipy.optimize.linear_sum_assignment` on the squared Mahalanobis distance to the
   prediction (an opponent pair is allowed inside ``gate_chi2`` or within ``separation``; a ball
   pair whenever the speed gate lets it, as there is one ball: so a kicked ball is followed,
   and the filter opens its velocity when the innovation exceeds ``maneuver_chi2``); the
   sightings of the same object by several robots therefore land on one track and are fused
   together. A sighting that joins nothing and lies farther than ``separation`` from every track
   starts a tentative track; tracks drawn closer than ``separation`` are merged.
6. Confidence: decays exponentially with time unseen, rises with each sighting (a low-pass filter
   towards the sightings' confidences); a track is output once its confidence reached
   ``confirm_confidence`` and deleted below ``delete_confidence``. The team's ball is the most
   confident confirmed ball track, changed only for one ``ball_switch_margin`` more confident,
   or for a confirmed one seen while the team's ball went unseen for ``ball_switch_after``.

Possession (NONE / OWN / OPPONENT / CONTESTED) follows who is near the ball: an own robot holding
it (has_ball) or within ``possession_enter`` of it, an opponent within that distance; a side
stays near until it is farther than ``possession_exit`` (hysteresis).

Times are seconds on one clock (sim time under the simulator); the caller passes them, so a test
runs at any speed.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields
from enum import IntEnum

import numpy as np
from scipy.optimize import linear_sum_assignment

from omni_localization.hysteresis import Hysteresis
from omni_runtime.config import check_range
from omni_runtime.names import FIELD_FRAME, ROBOTS, TEAMS
from world_model.tracking import (
    Sym2,
    Track,
    TrackParams,
    mahalanobis2,
    sym_add,
    sym_min_eigenvalue,
    sym_scale,
)

__all__ = [
    "ObjectEstimate",
    "ObjectKind",
    "Possession",
    "Report",
    "ReportError",
    "RobotEstimate",
    "Sighting",
    "TeamModel",
    "TrackParams",
    "WorldModelConstructor",
    "WorldModelParams",
]


class ObjectKind(IntEnum):
    """What a sighting or estimate is; the values of ``omni_msgs/WorldObject``."""

    BALL = 0
    TEAMMATE = 1
    OPPONENT = 2
    UNKNOWN = 3


class Possession(IntEnum):
    """Who has the ball; the values of ``omni_msgs/TeamWorldModel.POSSESSION_*``."""

    NONE = 0
    OWN = 1
    OPPONENT = 2
    CONTESTED = 3


class ReportError(ValueError):
    """A report refused as garbage; the message says what was wrong and what is accepted."""


# -- inputs -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sighting:
    """One object as one robot saw it, field frame."""

    kind: ObjectKind
    x: float
    y: float
    covariance: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """Position covariance, row-major ``[xx, xy, yx, yy]``, m^2."""
    confidence: float = 1.0
    """In [0, 1]."""
    z: float = 0.0
    """Height of the centre (ball), m."""


@dataclass(frozen=True)
class Report:
    """One robot's LocalWorld: own pose and what it saw, at ``stamp``."""

    team: str
    robot: str
    stamp: float
    """Time of the newest observation used, s."""
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    pose_covariance: tuple[float, ...] = (0.0,) * 9
    """Covariance of ``(x, y, theta)``, row-major 3x3, m^2 / m rad / rad^2."""
    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0
    pose_confidence: float = 1.0
    ball: Sighting | None = None
    """The ball, None when not seen this cycle."""
    obstacles: tuple[Sighting, ...] = ()
    has_ball: bool = False
    frame_id: str = FIELD_FRAME


# -- outputs ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobotEstimate:
    """One own robot in the team model."""

    name: str
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0
    confidence: float = 0.0
    active: bool = False
    has_ball: bool = False
    last_report: float | None = None
    """Stamp of the newest report, s; None before the first."""


@dataclass(frozen=True)
class ObjectEstimate:
    """A fused ball or opponent, field frame."""

    kind: ObjectKind
    id: int
    x: float
    y: float
    z: float
    vx: float
    vy: float
    covariance: tuple[float, float, float, float]
    """Position covariance, row-major ``[xx, xy, yx, yy]``, m^2."""
    confidence: float
    last_seen: float


@dataclass(frozen=True)
class TeamModel:
    """The team's fused world model at ``stamp``."""

    stamp: float
    team: str
    robots: tuple[RobotEstimate, ...]
    ball: ObjectEstimate | None
    """The ball; when not known, the last known one with confidence 0 (None if never seen)."""
    ball_known: bool
    opponents: tuple[ObjectEstimate, ...]
    possession: Possession


# -- parameters ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class WorldModelParams:
    """Thresholds of the construction (module docstring). SI units; bad values: ValueError."""

    max_sighting_distance: float = 6.0
    """Sightings farther from their robot are ignored, m; > 0."""
    sigma_base: float = 0.02
    """Least position noise of a sighting at distance 0, m; >= 0."""
    sigma_per_metre: float = 0.04
    """Growth of that noise with the distance from the robot, m/m; >= 0."""
    min_sighting_confidence: float = 0.05
    """Sightings less confident are ignored; in [0, 1]."""
    gate_chi2: float = 13.8
    """Association gate on the squared Mahalanobis distance (13.8: 99.9 % in 2-D); > 0."""
    maneuver_chi2: float = 16.0
    """A fused innovation beyond this opens the velocity (a kick); > 0."""
    speed_gate_sigmas: float = 3.0
    """Noise allowance of the speed gate, standard deviations; >= 0."""
    confidence_gain: float = 0.3
    """Each sighting moves a track's confidence this share of the way towards 1; in (0, 1]."""
    confirm_confidence: float = 0.5
    """A track is output from this confidence on; in (0, 1]."""
    delete_confidence: float = 0.1
    """A track is deleted below this confidence; in [0, confirm_confidence)."""
    ball_switch_margin: float = 0.2
    """Another ball track replaces the team's ball only when this much more confident; >= 0."""
    ball_switch_after: float = 0.1
    """... or when it is seen while the team's ball has gone unseen this long, s; >= 0."""
    teammate_radius: float = 0.4
    """An obstacle this near a teammate's reported pose is that teammate, m; >= 0."""
    teammate_max_radius: float = 0.8
    """... or this near and inside both covariances' gate, m; >= teammate_radius."""
    age_out: float = 1.0
    """A robot silent for longer is inactive, s; > 0."""
    robot_decay_time: float = 0.5
    """A robot's pose confidence falls by 1/e per this time since its report, s; > 0."""
    possession_enter: float = 0.45
    """A side is near the ball (possession) within this centre distance, m; > 0."""
    possession_exit: float = 0.6
    """... and stays near until farther than this, m; > possession_enter."""
    max_tracks: int = 16
    """Most tracks per kind (ball candidates, opponents); >= 1."""
    ball: TrackParams = field(default_factory=lambda: TrackParams(
        max_speed=12.0, accel_noise=0.5, decay_time=1.5, separation=0.5, initial_speed_sigma=3.0))
    opponent: TrackParams = field(default_factory=lambda: TrackParams(
        max_speed=4.0, accel_noise=4.0, decay_time=1.0, separation=0.4, initial_speed_sigma=1.0))

    def __post_init__(self) -> None:
        owner = type(self).__name__
        positive = ("max_sighting_distance", "gate_chi2", "maneuver_chi2", "age_out",
                    "robot_decay_time", "possession_enter")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("ball", "opponent"):
                if not isinstance(value, TrackParams):
                    raise ValueError(f"{owner}.{f.name} = {value!r} is invalid: a TrackParams "
                                     "is needed")
            elif f.name == "max_tracks":
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise ValueError(f"{owner}.max_tracks = {value!r} is invalid: an integer "
                                     ">= 1 is needed")
            else:
                object.__setattr__(self, f.name, check_range(owner, f.name, value,
                                                             lo_open=f.name in positive))
        for name in ("min_sighting_confidence", "confidence_gain", "confirm_confidence"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"{owner}.{name} = {getattr(self, name)!r} is invalid: "
                                 "allowed range [0, 1]")
        if not self.confidence_gain > 0.0 or not self.confirm_confidence > 0.0:
            raise ValueError(f"{owner}: confidence_gain and confirm_confidence must be > 0")
        if not self.delete_confidence < self.confirm_confidence:
            raise ValueError(f"{owner}: delete_confidence {self.delete_confidence} must be below "
                             f"confirm_confidence {self.confirm_confidence}")
        if self.teammate_max_radius < self.teammate_radius:
            raise ValueError(f"{owner}: teammate_max_radius {self.teammate_max_radius} must be "
                             f">= teammate_radius {self.teammate_radius}")
        if not self.possession_exit > self.possession_enter:
            raise ValueError(f"{owner}: possession_exit {self.possession_exit} must be above "
                             f"possession_enter {self.possession_enter}")


# -- helpers ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Seen:
    """A sighting ready for association: position, covariances, confidence, stamp."""

    x: float
    y: float
    r_geom: Sym2
    """Reported covariance plus the distance model (and the age growth), m^2."""
    r: Sym2
    """``r_geom`` divided by the confidence: the weight in the fusion, m^2."""
    confidence: float
    stamp: float
    z: float


def _finite(values: Iterable[float]) -> bool:
    try:
        return all(map(math.isfinite, values))  # a third of a generator's cost
    except TypeError:
        return False


#: The largest covariance entry a report may carry, m^2 (a standard deviation of 1 km): beyond
#: it a sighting is garbage (and its products overflow, a fuzzer found: 5e96 squared raised).
MAX_COVARIANCE = 1e6


def _check_sighting(s: Sighting, what: str, kinds: tuple[ObjectKind, ...]) -> str | None:
    if s.kind not in kinds:
        return (f"{what} has kind {int(s.kind)}; allowed: "
                f"{', '.join(f'{k.name} ({int(k)})' for k in kinds)}")
    if len(s.covariance) != 4 or not _finite((s.x, s.y, s.z, s.confidence, *s.covariance)):
        return f"{what} has a non-finite position, covariance or confidence"
    if not 0.0 <= s.confidence <= 1.0:
        return f"{what}: confidence outside [0, 1]"
    if s.covariance[0] < 0.0 or s.covariance[3] < 0.0:
        return f"{what}: covariance with a negative variance"
    if max(map(abs, s.covariance)) > MAX_COVARIANCE:
        return f"{what}: covariance beyond {MAX_COVARIANCE:g} m^2"
    return None


_OBSTACLE_KINDS = (ObjectKind.TEAMMATE, ObjectKind.OPPONENT, ObjectKind.UNKNOWN)


class WorldModelConstructor:
    """Reports of a team's robots in, the team world model out (module docstring).

    ``add`` checks and queues a report; ``fuse(t)`` fuses every queued report stamped up to
    ``t`` and returns the model at ``t``; ``step(t, reports)`` does both. ``stats`` counts what
    the rules filtered (``speed gated``, ``beyond max distance``, ``teammates dropped`` ...).
    """

    def __init__(self, team: str, robots: Sequence[str] = ROBOTS,
                 params: WorldModelParams | None = None) -> None:
        if team not in TEAMS:
            raise ValueError(f"team {team!r} is not one of {', '.join(TEAMS)}")
        if not robots or len(set(robots)) != len(robots):
            raise ValueError(f"robots {list(robots)!r} must be a non-empty list of distinct names")
        self.team = team
        self.robots = tuple(robots)
        self.params = params or WorldModelParams()
        self.stats: Counter[str] = Counter()
        self.model: TeamModel | None = None
        self._latest: dict[str, Report] = {}
        """Newest fused report per robot."""
        self._accepted: dict[str, float] = {}
        """Stamp of the newest accepted report per robot (fused or queued)."""
        self._queue: list[Report] = []
        self._balls: list[Track] = []
        self._opponents: list[Track] = []
        self._main_ball: Track | None = None
        self._last_ball: ObjectEstimate | None = None
        self._next_id = 1
        self._t: float | None = None
        self._start: float | None = None
        self._own_near = Hysteresis(self.params.possession_enter, self.params.possession_exit)
        self._opp_near = Hysteresis(self.params.possession_enter, self.params.possession_exit)

    # -- configuration --------------------------------------------------------------------
    def configure(self, params: WorldModelParams) -> None:
        """New thresholds from now on; tracks and robots are kept."""
        self.params = params
        self._own_near.inner, self._own_near.outer = params.possession_enter, params.possession_exit
        self._opp_near.inner, self._opp_near.outer = params.possession_enter, params.possession_exit

    # -- input ----------------------------------------------------------------------------
    def check(self, report: Report) -> str | None:
        """None for a usable report, else why it is garbage."""
        if report.team != self.team:
            return f"report of team {report.team!r}; this world model is {self.team!r}'s"
        if report.robot not in self.robots:
            return f"report of robot {report.robot!r}, not one of {', '.join(self.robots)}"
        if report.frame_id != FIELD_FRAME:
            return (f"report of {report.robot} in frame {report.frame_id!r}; "
                    f"{FIELD_FRAME!r} is needed")
        if not _finite((report.stamp,)):
            return f"report of {report.robot} has a non-finite stamp"
        last = self._accepted.get(report.robot)
        if last is not None and report.stamp <= last:
            return f"report of {report.robot} not newer than its last one"
        pose = (report.x, report.y, report.theta, report.vx, report.vy, report.omega,
                report.pose_confidence)
        if len(report.pose_covariance) != 9 or not _finite((*pose, *report.pose_covariance)):
            return f"report of {report.robot} has a non-finite pose, velocity or covariance"
        if not 0.0 <= report.pose_confidence <= 1.0:
            return f"report of {report.robot}: pose confidence outside [0, 1]"
        if max(map(abs, report.pose_covariance)) > MAX_COVARIANCE:
            return f"report of {report.robot}: pose covariance beyond {MAX_COVARIANCE:g}"
        if report.ball is not None:
            reason = _check_sighting(report.ball, f"ball of {report.robot}", (ObjectKind.BALL,))
            if reason:
                return reason
        for i, s in enumerate(report.obstacles):
            reason = _check_sighting(s, f"obstacle {i} of {report.robot}", _OBSTACLE_KINDS)
            if reason:
                return reason
        return None

    def add(self, report: Report, *, checked: bool = False) -> None:
        """Queue ``report`` for the next :meth:`fuse`; :class:`ReportError` if it is garbage.
        ``checked``: :meth:`check` found it usable and no report was added since."""
        reason = None if checked else self.check(report)
        if reason is not None:
            raise ReportError(reason)
        self._accepted[report.robot] = report.stamp
        if self._start is None:
            self._start = report.stamp
        self._queue.append(report)

    def last_stamp(self, robot: str) -> float | None:
        """Stamp of the newest accepted report of ``robot``."""
        return self._accepted.get(robot)

    def awaited(self, t: float) -> frozenset[str]:
        """Robots whose report for ``t`` is expected: active ones, and at the start all.

        A robot is expected while its newest report is at most ``age_out`` older than ``t``;
        one that never reported is expected during the first ``age_out`` after the first
        report of anyone (so the first tick waits for the whole team).
        """
        out = set()
        for name in self.robots:
            last = self._accepted.get(name)
            if last is not None:
                if t - last <= self.params.age_out:
                    out.add(name)
            elif self._start is not None and t - self._start <= self.params.age_out:
                out.add(name)
        return frozenset(out)

    def step(self, t: float, reports: Iterable[Report]) -> TeamModel:
        """:meth:`add` every report, then :meth:`fuse` at ``t``."""
        for r in reports:
            self.add(r)
        return self.fuse(t)

    # -- fusion ---------------------------------------------------------------------------
    def fuse(self, t: float) -> TeamModel:
        """Fuse the queued reports stamped up to ``t``; the team model at ``t``."""
        if not math.isfinite(t) or (self._t is not None and t < self._t):
            raise ValueError(f"fusion time {t!r} must be finite and not before the last "
                             f"({self._t!r})")
        p = self.params
        batch = sorted((r for r in self._queue if r.stamp <= t), key=lambda r: (r.stamp, r.robot))
        self._queue = [r for r in self._queue if r.stamp > t]
        for r in batch:
            self._latest[r.robot] = r
        active = {n: r for n, r in self._latest.items() if t - r.stamp <= p.age_out}
        teammates = [self._teammate_at(r, t) for r in active.values()]
        dt = 0.0 if self._t is None else t - self._t
        for tracks, tp in ((self._balls, p.ball), (self._opponents, p.opponent)):
            for tr in tracks:
                tr.predict(t, tp)
                tr.decay(dt, tp)
        for r in batch:
            if r.robot not in active:
                continue  # a report older than the age-out: its sightings are not used
            balls, obstacles = self._sightings(r, t, teammates)
            self._associate(balls, self._balls, p.ball, t, ball=True)
            self._associate(obstacles, self._opponents, p.opponent, t, ball=False)
        for tracks, tp in ((self._balls, p.ball), (self._opponents, p.opponent)):
            for tr in tracks:
                if tr.update(tp, p.maneuver_chi2):
                    self.stats["manoeuvres"] += 1
                tr.settle_confidence(p.confidence_gain, p.confirm_confidence)
        self._balls = self._prune(self._balls, p.ball)
        self._opponents = self._prune(self._opponents, p.opponent)
        self._opponents = self._off_teammates(self._opponents, teammates)
        self._choose_ball()
        self._t = t
        self.model = self._model(t, active)
        return self.model

    def _teammate_at(self, r: Report, t: float) -> tuple[float, float, Sym2]:
        """A teammate's reported position moved on by its velocity to ``t``, and covariance."""
        age = min(max(t - r.stamp, 0.0), self.params.age_out)
        c = r.pose_covariance
        return (r.x + r.vx * age, r.y + r.vy * age, (c[0], 0.5 * (c[1] + c[3]), c[4]))

    def _sightings(self, r: Report, t: float, teammates: list[tuple[float, float, Sym2]]
                   ) -> tuple[list[_Seen], list[_Seen]]:
        """Rules 1-3 on one report: its ball and opponent sightings, weighted."""
        p = self.params
        age = max(0.0, t - r.stamp)
        balls: list[_Seen] = []
        obstacles: list[_Seen] = []
        raw = ([r.ball] if r.ball is not None else []) + list(r.obstacles)
        for s in raw:
            if s.confidence < p.min_sighting_confidence or s.confidence <= 0.0:
                self.stats["low confidence"] += 1
                continue
            d = math.hypot(s.x - r.x, s.y - r.y)
            if d > p.max_sighting_distance:
                self.stats["beyond max distance"] += 1
                continue
            is_ball = s.kind == ObjectKind.BALL
            sigma = p.sigma_base + p.sigma_per_metre * d
            grow = ((p.ball if is_ball else p.opponent).max_speed * age / 3.0) ** 2
            c = s.covariance
            reported = (c[0], 0.5 * (c[1] + c[2]), c[3])
            add = max(0.0, sigma * sigma - sym_min_eigenvalue(reported)) + grow
            r_geom = (reported[0] + add, reported[1], reported[2] + add)
            if not r_geom[0] * r_geom[2] - r_geom[1] * r_geom[1] > 0.0:
                self.stats["singular covariance"] += 1
                continue
            seen = _Seen(s.x, s.y, r_geom, sym_scale(r_geom, 1.0 / s.confidence), s.confidence,
                         r.stamp, s.z)
            if is_ball:
                balls.append(seen)
            elif s.kind == ObjectKind.TEAMMATE or self._on_teammate(seen, teammates):
                self.stats["teammates dropped"] += 1
            else:
                obstacles.append(seen)
        return balls, obstacles

    def _on_teammate(self, s: _Seen, teammates: list[tuple[float, float, Sym2]]) -> bool:
        p = self.params
        for x, y, cov in teammates:
            dx, dy = s.x - x, s.y - y
            d = math.hypot(dx, dy)
            if d <= p.teammate_radius:
                return True
            if d <= p.teammate_max_radius and mahalanobis2(
                    dx, dy, sym_add(s.r_geom, cov)) <= p.gate_chi2:
                return True
        return False

    def _associate(self, seen: list[_Seen], tracks: list[Track], tp: TrackParams, t: float,
                   *, ball: bool) -> None:
        """Rules 4-5 for one report's sightings of one kind: join tracks or start new ones."""
        if not seen:
            return
        p = self.params
        n, m = len(seen), len(tracks)
        big = 1e12
        cost = np.full((n, m), big)
        feasible = np.zeros((n, m), dtype=bool)
        for i, s in enumerate(seen):
            for j, tr in enumerate(tracks):
                if not self._reachable(tr, s, tp):
                    continue
                d2 = tr.innovation2(s.x, s.y, s.r)
                tx, ty = tr.xy
                # one ball: any ball track that could have got there may take the sighting
                if ball or d2 <= p.gate_chi2 or math.hypot(s.x - tx, s.y - ty) <= tp.separation:
                    cost[i, j] = d2
                    feasible[i, j] = True
        assigned: set[int] = set()
        if feasible.any():
            rows, cols = linear_sum_assignment(cost)
            for i, j in zip(rows.tolist(), cols.tolist(), strict=True):
                if feasible[i, j]:
                    s = seen[i]
                    tracks[j].give(s.x, s.y, s.r, s.confidence, s.stamp, s.z)
                    assigned.add(i)
        for i, s in enumerate(seen):
            if i in assigned:
                continue
            near = [tr for tr in tracks
                    if math.hypot(s.x - tr.xy[0], s.y - tr.xy[1]) <= tp.separation]
            if near:
                # on an object already tracked: too fast for it, or a second sighting of it
                if any(self._reachable(tr, s, tp) for tr in near):
                    self.stats["duplicates in one report"] += 1
                else:
                    self.stats["speed gated"] += 1
                continue
            if ball:
                # one ball: a sighting no known ball could have reached is gated out of all of
                # them; it may only start a candidate, confirmed if the ball really is there
                known = [tr for tr in tracks if tr.confirmed]
                if known and not any(self._reachable(tr, s, tp) for tr in known):
                    self.stats["speed gated"] += 1
            if len(tracks) >= p.max_tracks:
                self.stats["track limit"] += 1
                continue
            tr = Track.start(self._next_id, t, s.x, s.y, s.r, s.z, tp)
            self._next_id += 1
            tr.hit(s.confidence, s.stamp, s.z)
            tracks.append(tr)

    def _reachable(self, tr: Track, s: _Seen, tp: TrackParams) -> bool:
        return tr.reachable(s.x, s.y, s.stamp, s.r_geom, tp, self.params.speed_gate_sigmas)

    def _prune(self, tracks: list[Track], tp: TrackParams) -> list[Track]:
        """Delete tracks below ``delete_confidence``; merge tracks closer than ``separation``."""
        p = self.params
        alive = [tr for tr in tracks if tr.confidence >= p.delete_confidence]
        # best first: confirmed, then confident, then old; a worse track near a kept one goes
        alive.sort(key=lambda tr: (not tr.confirmed, -tr.confidence, tr.id))
        kept: list[Track] = []
        for tr in alive:
            x, y = tr.xy
            if any(math.hypot(x - k.xy[0], y - k.xy[1]) < tp.separation for k in kept):
                self.stats["tracks merged"] += 1
                continue
            kept.append(tr)
        kept.sort(key=lambda tr: tr.id)
        return kept

    def _off_teammates(self, tracks: list[Track], teammates: list[tuple[float, float, Sym2]]
                       ) -> list[Track]:
        """Opponent tracks that ended up on an active teammate are that teammate: deleted."""
        r = self.params.teammate_radius
        out = []
        for tr in tracks:
            x, y = tr.xy
            if any(math.hypot(x - tx, y - ty) <= r for tx, ty, _ in teammates):
                self.stats["opponent tracks on teammates"] += 1
            else:
                out.append(tr)
        return out

    def _choose_ball(self) -> None:
        confirmed = [tr for tr in self._balls if tr.confirmed]
        main = self._main_ball
        if not confirmed:
            self._main_ball = None
            return
        def best(tracks: list[Track]) -> Track:
            return max(tracks, key=lambda tr: (tr.confidence, -tr.id))

        if main is None or main not in confirmed:
            self._main_ball = best(confirmed)
            return
        p = self.params
        # the team's ball lost (a bounce, a kick it could not follow) and found elsewhere
        found = [tr for tr in confirmed if tr.last_seen - main.last_seen >= p.ball_switch_after]
        if found:
            self._main_ball = best(found)
        elif best(confirmed).confidence > main.confidence + p.ball_switch_margin:
            self._main_ball = best(confirmed)

    # -- output ---------------------------------------------------------------------------
    @staticmethod
    def _estimate(tr: Track, kind: ObjectKind) -> ObjectEstimate:
        x, y = tr.xy
        vx, vy = tr.velocity
        c = tr.position_covariance
        return ObjectEstimate(kind=kind, id=tr.id, x=x, y=y, z=tr.height, vx=vx, vy=vy,
                              covariance=(c[0], c[1], c[1], c[2]),
                              confidence=min(1.0, max(0.0, tr.confidence)),
                              last_seen=tr.last_seen)

    def _model(self, t: float, active: dict[str, Report]) -> TeamModel:
        p = self.params
        robots = []
        for name in self.robots:
            r = self._latest.get(name)
            if r is None:
                robots.append(RobotEstimate(name=name))
                continue
            on = name in active
            conf = r.pose_confidence * math.exp(-max(0.0, t - r.stamp) / p.robot_decay_time)
            robots.append(RobotEstimate(
                name=name, x=r.x, y=r.y, theta=r.theta, vx=r.vx, vy=r.vy, omega=r.omega,
                confidence=conf if on else 0.0, active=on, has_ball=r.has_ball and on,
                last_report=r.stamp))
        ball: ObjectEstimate | None
        if self._main_ball is not None:
            ball = self._estimate(self._main_ball, ObjectKind.BALL)
            self._last_ball = ball
        elif self._last_ball is not None:
            lb = self._last_ball
            ball = ObjectEstimate(kind=ObjectKind.BALL, id=lb.id, x=lb.x, y=lb.y, z=lb.z,
                                  vx=0.0, vy=0.0, covariance=lb.covariance, confidence=0.0,
                                  last_seen=lb.last_seen)
        else:
            ball = None
        opponents = tuple(self._estimate(tr, ObjectKind.OPPONENT)
                          for tr in self._opponents if tr.confirmed)
        possession = self._possession(ball if self._main_ball is not None else None,
                                      [rb for rb in robots if rb.active], opponents)
        return TeamModel(stamp=t, team=self.team, robots=tuple(robots), ball=ball,
                         ball_known=self._main_ball is not None, opponents=opponents,
                         possession=possession)

    def _possession(self, ball: ObjectEstimate | None, own: list[RobotEstimate],
                    opponents: tuple[ObjectEstimate, ...]) -> Possession:
        """Who is near the ball, each side with its own hysteresis."""
        far = 1e9  # the hysteresis keeps its state on a non-finite value; "nobody" is far
        holders = [rb for rb in own if rb.has_ball]
        if ball is not None:
            bx, by = ball.x, ball.y
        elif holders:
            bx, by = holders[0].x, holders[0].y
        else:
            self._own_near.update(far)
            self._opp_near.update(far)
            return Possession.NONE
        d_own = 0.0 if holders else min((math.hypot(rb.x - bx, rb.y - by) for rb in own),
                                        default=far)
        d_opp = min((math.hypot(o.x - bx, o.y - by) for o in opponents), default=far)
        own_near = self._own_near.update(d_own)
        opp_near = self._opp_near.update(d_opp)
        if own_near and opp_near:
            return Possession.CONTESTED
        if own_near:
            return Possession.OWN
        if opp_near:
            return Possession.OPPONENT
        return Possession.NONE
