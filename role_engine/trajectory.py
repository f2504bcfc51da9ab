"""The trajectory module (chapter 7.2.3, 7.3): collision-free paths among moving robots.

A behaviour such as *behCatchBall* "fetches the best path to the destination from trajectory
module and then issues appropriate commands for the control module". This module is that path:
:func:`plan` gives a field-frame polyline from a start to a goal that keeps every robot (own or
opponent, each a circle moving at constant velocity) and every forbidden area (e.g. the goal
areas, :func:`goal_areas`) clear, inside the field bounds, *while the robot drives it* the way the
controller drives a ``MotionGoal`` PATH: one rest-to-rest trapezoidal speed profile in
``Limits.v_max`` / ``Limits.a_max`` along the whole polyline
(:class:`omni_control.goals.PathGoal`). :class:`Planner` keeps the last plan and replans with
hysteresis, so the path does not flip between the two sides of an obstacle. Pure (numpy only),
no ROS. Field frame, SI units.

Method, and why
---------------
*Visibility graph with time-parameterised edge checks, A* and shortcut smoothing.*

1. Each obstacle is inflated by ``robot_radius + margin`` (the clearance ``R``) and predicted
   along its velocity to the time ``t_meet`` the robot needs to reach it (fixed-point iteration of
   the robot's profile time over the distance). A ring of ``ring_vertices`` points around that
   predicted centre, at ``R / cos(pi / n)`` so the ring's chords stay outside the circle, gives
   the graph's nodes, with the start, the goal and the corners of the inflated forbidden areas;
   nodes are clamped into the bounds, those inside another inflated obstacle are dropped.
2. A* (length cost, straight-line heuristic) expands nodes; each expansion checks all its edges
   at once (numpy), only those ending tangent to their node's polygon (as shortest paths do;
   from the start, all). Areas are static: their distances to all node pairs are computed once.
   An edge is checked *in time*: the robot's arrival times along it come from the speed profile
   at its arc length, the obstacles sit where their velocity takes them at those times, and the
   smallest distance of the relative motion must be >= ``R``. Where the robot cruises the
   relative motion is a straight line (one exact chord); where it accelerates or brakes it is
   cut into chords of at most ``edge_dt``, each allowed ``a_max dt^2 / 8`` for its sag (the
   relative path bends only with the robot's acceleration). The profile before the goal is
   "accelerate to v_max and cruise" (the total length is unknown during the search); an edge
   into the goal uses the exact rest-to-rest profile of its path length. Near the goal (closer
   than the braking distance ``v_max^2 / 2 a_max``) the robot may be late by up to
   ``(2 - sqrt 2) v_max / a_max`` against the cruise model; such edges are checked at the middle
   of that window with the obstacle grown by its speed times half the window, which covers
   every time in it.
3. Shortcuts: from each kept point, the farthest later point reachable by a clear straight edge.
4. The result is verified with the exact profile of its own length, sampled every ``check_dt``
   (same chord rule): :attr:`Plan.clear` and :attr:`Plan.clearance` come from that check, not
   from the search.

Why not a grid: a 12 m x 8 m field at a few cm per cell costs more than the whole graph, and
rounds the clearance. Why not velocity obstacles alone: they choose the next velocity, not a path
the controller can follow to the goal (a PATH goal), and they oscillate in crowds. A visibility
graph over seven robots has ~60 nodes, is exact for circles up to the ring's chord, and the time
check makes it safe for moving robots as long as they keep their velocity; replanning at 10 Hz
(:class:`Planner`) corrects for the rest. Limits of the method: A* closes a node at its first
expansion, so a route that is valid only when a node is reached later (after an obstacle passed)
can be missed; the robot never waits, it only detours; after the plan's end (the robot standing
at the goal) obstacles are not checked.

Also: a start already inside some clearance only needs to leave it (the first edge must head
away from such an obstacle, which is ignored until that edge ends, and may not come closer to
such an area than the start is; :attr:`Plan.clear` is then False). A goal outside the
bounds is clamped in; a goal inside an obstacle's clearance (at the time the robot would get
there) or a forbidden area moves to the nearest free point (:attr:`Plan.goal`); if there is none,
or no path is found at all, the plan is the straight line with ``clear = False``.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from omni_control.goals import Limits, trapezoid_duration
from omni_runtime.config import check_fields, check_range
from omni_runtime.field import FieldGeometry

__all__ = [
    "Box",
    "Obstacle",
    "Plan",
    "Planner",
    "PlannerConfig",
    "goal_areas",
    "plan",
    "verify",
]

Point = tuple[float, float]
"""Field-frame point ``(x, y)``, m."""

_FINITE = -math.inf  # check_range lower bound meaning "any finite number"
_BIG_V = 1e6  # m/s: an infinite speed limit, for the arithmetic of the profile
_BIG_A = 1e9  # m/s^2: an infinite acceleration limit
_L_CRUISE = 1e12  # m: "no end in sight", the profile that accelerates and cruises
_MAX_SAMPLES = 16  # chords per accelerating or braking part of an edge in the search
_MAX_CHECK = 4000  # time samples of a plan's verification
_EPS = 1e-9


@dataclass(frozen=True)
class Obstacle:
    """A robot (or any round thing) at ``(x, y)`` m moving at ``(vx, vy)`` m/s, field frame."""

    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    radius: float = 0.25
    """Body radius, m; > 0 (the robot's own radius and the margin are added by the planner)."""

    def __post_init__(self) -> None:
        check_fields(self, ["x", "y", "vx", "vy"], _FINITE, lo_open=True)
        check_fields(self, ["radius"], lo_open=True)

    def at(self, t: float) -> Point:
        """Where the obstacle is after ``t`` s at its velocity."""
        return (self.x + self.vx * t, self.y + self.vy * t)


@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle of the field frame, m: the bounds, or a forbidden area."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def __post_init__(self) -> None:
        check_fields(self, None, _FINITE, lo_open=True)
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ValueError(f"Box({self.x_min}, {self.x_max}, {self.y_min}, {self.y_max}) is "
                             "invalid: x_min < x_max and y_min < y_max are needed (m)")

    @classmethod
    def field(cls, geometry: FieldGeometry, beyond: float = 0.0) -> Box:
        """The field inside its lines grown by ``beyond`` m (``geometry.margin``: the walls)."""
        b = check_range("Box.field", "beyond", beyond, -min(geometry.half_length,
                                                            geometry.half_width), lo_open=True)
        return cls(-geometry.half_length - b, geometry.half_length + b,
                   -geometry.half_width - b, geometry.half_width + b)

    def shrunk(self, d: float) -> Box | None:
        """The box with every side moved ``d`` m inwards; None when nothing is left."""
        if 2.0 * d >= min(self.x_max - self.x_min, self.y_max - self.y_min):
            return None
        return Box(self.x_min + d, self.x_max - d, self.y_min + d, self.y_max - d)

    def contains(self, p: Point, tol: float = 0.0) -> bool:
        return (self.x_min - tol <= p[0] <= self.x_max + tol
                and self.y_min - tol <= p[1] <= self.y_max + tol)

    def clamp(self, p: Point) -> Point:
        return (min(max(p[0], self.x_min), self.x_max), min(max(p[1], self.y_min), self.y_max))

    def distance(self, p: Point) -> float:
        """Distance from ``p`` to the box, 0 inside."""
        dx = max(self.x_min - p[0], 0.0, p[0] - self.x_max)
        dy = max(self.y_min - p[1], 0.0, p[1] - self.y_max)
        return math.hypot(dx, dy)


def goal_areas(geometry: FieldGeometry, depth: float | None = None,
               width: float | None = None) -> tuple[Box, Box]:
    """The areas in front of the yellow (-x) and blue (+x) goals, to forbid to field players.

    ``depth`` x ``width`` m (default: the penalty area of ``geometry``), from the goal line into the
    field, reaching back to the goal's back so no path runs through the goal either.
    """
    d = check_range("goal_areas", "depth", geometry.penalty_area_depth if depth is None
                    else depth, lo_open=True)
    w = check_range("goal_areas", "width", geometry.penalty_area_width if width is None
                    else width, lo_open=True)
    hl, back = geometry.half_length, geometry.half_length + geometry.goal_depth
    return (Box(-back, -hl + d, -w / 2.0, w / 2.0), Box(hl - d, back, -w / 2.0, w / 2.0))


@dataclass(frozen=True)
class PlannerConfig:
    """How the planner inflates obstacles, samples time and switches paths (SI units)."""

    robot_radius: float = 0.25
    """Own body radius, m (sim_bridge robots: 0.25 m); > 0."""
    margin: float = 0.1
    """Extra distance kept from every obstacle, forbidden area and the bounds, m; >= 0."""
    ring_vertices: int = 8
    """Graph nodes around each obstacle (the path bows out by 1/cos(pi/n) - 1: 8 % at 8); >= 4."""
    edge_dt: float = 0.2
    """Longest time chord of an edge check where the robot accelerates or brakes, s; > 0."""
    check_dt: float = 0.02
    """Time step of a plan's final verification, s; > 0."""
    switch_margin: float = 0.3
    """Planner: a new path replaces a still-clear old one only when shorter by this, m; >= 0."""
    switch_ratio: float = 0.05
    """Planner: ... or by this share of the old length, whichever is more; >= 0."""
    keep_slack: float = 0.05
    """Planner: a kept path is blocked only when some clearance is short by more than this, m
    (hysteresis on the margin: plan with ``margin``, keep down to ``margin - keep_slack``);
    in [0, margin]."""
    goal_tolerance: float = 0.1
    """Planner: a goal that moved less than this keeps the old path, m; >= 0."""
    path_tolerance: float = 0.5
    """Planner: the robot farther than this from its kept path gets a new one, m; > 0."""

    def __post_init__(self) -> None:
        check_fields(self, ["robot_radius", "edge_dt", "check_dt", "path_tolerance"],
                     lo_open=True)
        check_fields(self, ["margin", "switch_margin", "switch_ratio", "goal_tolerance",
                            "keep_slack"])
        if self.keep_slack > self.margin:
            raise ValueError(f"PlannerConfig.keep_slack = {self.keep_slack} is invalid: it must "
                             f"not exceed margin = {self.margin} m (bodies would touch)")
        n = self.ring_vertices
        if isinstance(n, bool) or not isinstance(n, int) or not 4 <= n <= 64:
            raise ValueError(f"PlannerConfig.ring_vertices = {n!r} is invalid: an integer in "
                             "[4, 64] is needed")

    @property
    def clearance(self) -> float:
        """What the robot centre keeps from an obstacle's body, an area or the bounds, m."""
        return self.robot_radius + self.margin


@dataclass(frozen=True)
class Plan:
    """A path for a ``MotionGoal`` PATH: ``omni_msgs/Waypoint(x=x, y=y)`` for each waypoint."""

    waypoints: tuple[Point, ...]
    """Field-frame points from the start to :attr:`goal`, at least two (both may coincide), m."""
    length: float
    """Polyline length, m."""
    duration: float
    """Time of the rest-to-rest trapezoidal profile over the length (as the controller), s."""
    clear: bool
    """True when, driven at that profile, the robot keeps every clearance all along."""
    goal: Point
    """The goal planned to: the asked one, or the nearest free point to it, m."""
    clearance: float = math.inf
    """Smallest spare distance beyond the required clearance over the plan (< 0: a violation), m."""


# --- the speed profile, vectorised -------------------------------------------------------------


class _Timing:
    """The rest-to-rest trapezoidal profile of :func:`omni_control.goals.trapezoid`, on arrays.

    ``L = _L_CRUISE`` is "accelerate and cruise" (the end unknown). Infinite limits become
    :data:`_BIG_V` and :data:`_BIG_A` (times then vanish).
    """

    def __init__(self, limits: Limits) -> None:
        self.v = min(limits.v_max, _BIG_V)
        self.a = min(limits.a_max, _BIG_A)
        self.d_brake = self.v * self.v / (2.0 * self.a)
        self.delay = (2.0 - math.sqrt(2.0)) * self.v / self.a
        """Most the real profile lags "accelerate and cruise" at any arc length, s."""

    def knots(self, t0: np.ndarray, t1: np.ndarray, L: np.ndarray, k: int
              ) -> tuple[np.ndarray, np.ndarray]:
        """Sample times of ``[t0[e], t1[e]]`` on the profiles over ``L[e]``, shape (E, 2k + 2),
        and the sag allowed for their chords, (E,).

        ``k`` chords where the profile accelerates, one where it cruises (the relative motion
        of the robot and an obstacle keeping its velocity is a straight line there, so the chord
        is exact), ``k`` where it brakes. A chord of ``dt`` departs from the relative path by at
        most ``a dt^2 / 8`` where the robot accelerates.
        """
        _, ta, _, T = self._shape(np.asarray(L, dtype=float))
        a_end = np.clip(ta, t0, t1)
        b_start = np.clip(np.maximum(T - ta, ta), t0, t1)
        u = np.arange(k + 1) / k
        times = np.concatenate([t0[:, None] + (a_end - t0)[:, None] * u,
                                b_start[:, None] + (t1 - b_start)[:, None] * u], axis=1)
        dt = np.maximum(a_end - t0, t1 - b_start) / k
        return times, self.a * dt * dt / 8.0

    def _shape(self, L: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        vp = np.minimum(self.v, np.sqrt(L * self.a))
        ta = vp / self.a
        sa = 0.5 * vp * ta
        T = 2.0 * ta + (L - 2.0 * sa) / vp
        return vp, ta, sa, T

    def s_at(self, t: np.ndarray, L: np.ndarray) -> np.ndarray:
        """Arc length at times ``t`` of the profile over ``L`` (broadcast)."""
        vp, ta, _, T = self._shape(np.asarray(L, dtype=float))
        a = self.a
        rest = T - t
        s = np.where(t <= ta, 0.5 * a * t * t,
                     np.where(rest < ta, L - 0.5 * a * rest * rest, vp * (t - 0.5 * ta)))
        return np.clip(np.where(t >= T, L, s), 0.0, L)

    def t_at(self, s: np.ndarray, L: np.ndarray) -> np.ndarray:
        """Time at arc lengths ``s`` of the profile over ``L`` (broadcast)."""
        vp, ta, sa, T = self._shape(np.asarray(L, dtype=float))
        a = self.a
        s = np.clip(s, 0.0, L)
        return np.where(s <= sa, np.sqrt(2.0 * s / a),
                        np.where(s >= L - sa, T - np.sqrt(np.maximum(2.0 * (L - s) / a, 0.0)),
                                 s / vp + 0.5 * ta))


# --- geometry, vectorised ----------------------------------------------------------------------


def _seg_point_dist(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray,
                    px: np.ndarray | float, py: np.ndarray | float) -> np.ndarray:
    """Distance from points p to segments a-b (broadcast)."""
    dx, dy = bx - ax, by - ay
    den = np.maximum(dx * dx + dy * dy, 1e-300)
    u = np.minimum(np.maximum(((px - ax) * dx + (py - ay) * dy) / den, 0.0), 1.0)
    return np.hypot(ax + u * dx - px, ay + u * dy - py)


def _seg_box_dist(p0: np.ndarray, p1: np.ndarray, boxes: np.ndarray,
                  near: float = math.inf) -> np.ndarray:
    """Distance of segments ``p0[e] -> p1[e]`` (E, 2) to boxes (B, 4), shape (E, B).

    Disjoint convex sets are nearest at a vertex of one of them: the segment's ends against the
    box, the box's corners against the segment; 0 when the segment crosses the box (slabs).
    Pairs whose bounding boxes are ``near`` m or more apart get that gap (a lower bound) instead:
    a caller asking "closer than ``near``?" needs no more.
    """
    x0, y0, x1, y1 = p0[:, 0:1], p0[:, 1:2], p1[:, 0:1], p1[:, 1:2]
    xmin, xmax, ymin, ymax = (boxes[None, :, k] for k in range(4))
    gap = np.hypot(np.maximum(np.maximum(xmin - np.maximum(x0, x1), np.minimum(x0, x1) - xmax),
                              0.0),
                   np.maximum(np.maximum(ymin - np.maximum(y0, y1), np.minimum(y0, y1) - ymax),
                              0.0))
    e, k = np.nonzero(gap < near)
    if len(e) == 0:
        return gap
    x0, y0, x1, y1 = x0[e, 0], y0[e, 0], x1[e, 0], y1[e, 0]
    bx0, bx1, by0, by1 = (boxes[k, j] for j in range(4))

    def point_box(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.hypot(np.maximum(np.maximum(bx0 - x, x - bx1), 0.0),
                        np.maximum(np.maximum(by0 - y, y - by1), 0.0))

    d = np.minimum(point_box(x0, y0), point_box(x1, y1))
    for cx, cy in ((bx0, by0), (bx0, by1), (bx1, by0), (bx1, by1)):
        d = np.minimum(d, _seg_point_dist(x0, y0, x1, y1, cx, cy))
    dx, dy = x1 - x0, y1 - y0
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = np.zeros_like(d), np.ones_like(d)
        for o, dd, bmin, bmax in ((x0, dx, bx0, bx1), (y0, dy, by0, by1)):
            flat = np.abs(dd) < 1e-15
            inside = (o >= bmin) & (o <= bmax)
            ta, tb = (bmin - o) / dd, (bmax - o) / dd
            lo = np.maximum(lo, np.where(flat, np.where(inside, 0.0, 2.0), np.minimum(ta, tb)))
            hi = np.minimum(hi, np.where(flat, np.where(inside, 1.0, -1.0), np.maximum(ta, tb)))
    gap[e, k] = np.where(lo <= hi, 0.0, d)
    return gap


def _polyline_at(points: np.ndarray, cum: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``s`` along a polyline with cumulative lengths ``cum``."""
    return np.stack([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])], axis=-1)


def _dedup(points: Sequence[Point]) -> list[Point]:
    out = [points[0]]
    for p in points[1:]:
        if math.hypot(p[0] - out[-1][0], p[1] - out[-1][1]) > _EPS:
            out.append(p)
    return out


def _length(points: Sequence[Point]) -> float:
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(points))


# --- one planning problem ----------------------------------------------------------------------


def _check_point(name: str, p: Sequence[float]) -> Point:
    if len(p) != 2:
        raise ValueError(f"plan: {name} = {p!r} is invalid: a point (x, y) in m is needed")
    return (check_range("plan", f"{name}[0]", p[0], _FINITE, lo_open=True),
            check_range("plan", f"{name}[1]", p[1], _FINITE, lo_open=True))


@dataclass
class _Scene:
    """Arrays of one call: obstacles, areas, the free box for the robot centre, the timing."""

    start: Point
    obstacles: Sequence[Obstacle]
    limits: Limits
    bounds: Box
    forbidden: Sequence[Box]
    config: PlannerConfig
    timing: _Timing = field(init=False)
    free: Box | None = field(init=False)
    ob: np.ndarray = field(init=False)  # (O, 5): x, y, vx, vy, R
    boxes: np.ndarray = field(init=False)  # (B, 4)

    def __post_init__(self) -> None:
        c = self.config.clearance
        self.timing = _Timing(self.limits)
        # chords per accelerating part of an edge: at most edge_dt each
        self._k = int(min(max(math.ceil(self.timing.v / self.timing.a / self.config.edge_dt), 1),
                          _MAX_SAMPLES))
        # what rings and moved goals keep beyond R: the sag the edge check allows for
        self.pad = self.timing.a * (self.timing.v / self.timing.a / self._k) ** 2 / 8.0 + 1e-6
        self.free = self.bounds.shrunk(c)
        self.ob = np.array([[o.x, o.y, o.vx, o.vy, o.radius + c] for o in self.obstacles],
                           dtype=float).reshape(-1, 5)
        self.boxes = np.array([[b.x_min, b.x_max, b.y_min, b.y_max] for b in self.forbidden],
                              dtype=float).reshape(-1, 4)
        # Relief at the start, so the robot can leave a clearance it is already in: the first
        # edge must head away from such an obstacle (which is then ignored until that edge
        # ends) and may not come closer to such an area than the start is.
        sx, sy = self.start
        self.away = np.array([sx, sy]) - self.ob[:, :2]  # (O, 2): from each obstacle to start
        self.relieved = np.hypot(self.away[:, 0], self.away[:, 1]) < self.ob[:, 4]
        b0 = np.array([b.distance(self.start) for b in self.forbidden], dtype=float)
        self.start_c = np.minimum(c, b0 - _EPS)
        self.start_violated = bool(self.relieved.any() or np.any(b0 < c))

    # -- edge checks ------------------------------------------------------------------------
    def box_spare(self, nodes: np.ndarray) -> np.ndarray:
        """Spare clearance of every straight edge between ``nodes`` to the areas, (N, N)."""
        N = len(nodes)
        if len(self.boxes) == 0:
            return np.full((N, N), math.inf)
        a = np.repeat(nodes, N, axis=0)
        b = np.tile(nodes, (N, 1))
        d = _seg_box_dist(a, b, self.boxes, self.config.clearance).reshape(N, N, -1)
        out = (d - self.config.clearance).min(axis=2)
        out[0] = (d[0] - self.start_c[None, :]).min(axis=1)  # relief at the start (node 0)
        return out

    def edges(self, p0: Point, s0: float, ends: np.ndarray, to_goal: np.ndarray,
              goal: Point, from_start: bool, box_spare: np.ndarray | None = None
              ) -> np.ndarray:
        """Spare clearance (m, < 0: blocked) of straight edges ``p0 -> ends[e]`` entered at arc
        length ``s0``; ``to_goal[e]``: the edge ends the path (exact profile). ``box_spare``:
        the edges' spare to the areas when known (:meth:`box_spare`)."""
        E = len(ends)
        if E == 0:
            return np.zeros(0)
        tm = self.timing
        P0 = np.asarray(p0, dtype=float)
        d = ends - P0
        lens = np.maximum(np.hypot(d[:, 0], d[:, 1]), _EPS)
        L = np.where(to_goal, s0 + lens, _L_CRUISE)
        t0 = tm.t_at(np.full(E, s0), L)
        t1 = tm.t_at(s0 + lens, L)
        times, sag = tm.knots(t0, t1, L, self._k)  # (E, 2k+2), (E,)
        frac = np.clip((tm.s_at(times, L[:, None]) - s0) / lens[:, None], 0.0, 1.0)
        spare = np.full(E, math.inf)
        if len(self.ob):
            ob = self.ob
            near = ~to_goal & (np.hypot(ends[:, 0] - goal[0], ends[:, 1] - goal[1])
                               < tm.d_brake)
            half = np.where(near, 0.5 * tm.delay, 0.0)  # late robot: middle of the window
            tob = (times + half[:, None])[:, :, None]  # (E, 2k+2, 1)
            rx = P0[0] + frac[:, :, None] * d[:, 0, None, None] - (ob[:, 0] + ob[:, 2] * tob)
            ry = P0[1] + frac[:, :, None] * d[:, 1, None, None] - (ob[:, 1] + ob[:, 3] * tob)
            dist = _seg_point_dist(rx[:, :-1], ry[:, :-1], rx[:, 1:], ry[:, 1:], 0.0, 0.0)
            need = (ob[None, :, 4] + half[:, None] * np.hypot(ob[:, 2], ob[:, 3])[None, :]
                    + sag[:, None])
            per = dist.min(axis=1) - need  # (E, O)
            if from_start and self.relieved.any():
                away = (d @ self.away[self.relieved].T) >= 0.0  # (E, relieved)
                per[:, self.relieved] = np.where(away, math.inf, -math.inf)
            spare = per.min(axis=1)
        if box_spare is not None:
            spare = np.minimum(spare, box_spare)
        elif len(self.boxes):
            c = self.start_c if from_start else np.full(len(self.boxes), self.config.clearance)
            db = _seg_box_dist(np.broadcast_to(P0, ends.shape), ends, self.boxes,
                               self.config.clearance) - c[None, :]
            spare = np.minimum(spare, db.min(axis=1))
        return spare

    # -- the whole path, exact profile ----------------------------------------------------------
    def verify(self, points: Sequence[Point], relief: bool, elapsed: float = 0.0) -> float:
        """Smallest spare clearance (m) of ``points`` driven at the exact profile of their length.

        ``relief``: the start's own violations are allowed as in the search (see the module
        docstring). ``elapsed`` > 0: the robot started the polyline that long ago and is where
        the profile says; only the moving obstacles are checked then (from now on), the areas
        and bounds were when the polyline was made.
        """
        pts = np.array(_dedup(points), dtype=float)
        seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        L = float(cum[-1])
        spare = math.inf
        if elapsed <= 0.0:
            f = self.free
            assert f is not None
            for p in pts[1:]:
                spare = min(spare, p[0] - f.x_min, f.x_max - p[0], p[1] - f.y_min,
                            f.y_max - p[1])
            if len(self.boxes) and len(pts) > 1:
                db = _seg_box_dist(pts[:-1], pts[1:], self.boxes) - self.config.clearance
                if relief:  # the first segment only must not come closer than the start is
                    db[0] = db[0] + self.config.clearance - self.start_c
                spare = min(spare, float(db.min()))
        if len(self.ob) == 0:
            return spare
        T = float(self.timing.t_at(np.array(L), np.array(L))) if L > _EPS else 0.0
        t_from = min(max(elapsed, 0.0), T)
        n = int(min(max(math.ceil((T - t_from) / self.config.check_dt), 2), _MAX_CHECK))
        times = np.linspace(t_from, T, n + 1)  # profile time; obstacles move from t_from on
        if L > _EPS:
            where = _polyline_at(pts, cum, self.timing.s_at(times, np.array(L)))
        else:
            where = np.repeat(pts[:1], n + 1, axis=0)
        ob = self.ob
        tob = (times - t_from)[:, None]
        rx = where[:, 0, None] - (ob[:, 0] + ob[:, 2] * tob)
        ry = where[:, 1, None] - (ob[:, 1] + ob[:, 3] * tob)
        dist = _seg_point_dist(rx[:-1], ry[:-1], rx[1:], ry[1:], 0.0, 0.0)
        if relief and elapsed <= 0.0 and self.relieved.any() and L > _EPS:
            first = pts[1] - pts[0]
            if np.any(self.away[self.relieved] @ first < 0.0):
                return -math.inf  # heads into an obstacle it is already too close to
            t1 = float(self.timing.t_at(np.array(seg[0]), np.array(L)))
            dist[np.ix_(times[:-1] < t1, self.relieved)] = math.inf
        sag = self.timing.a * (times[1] - times[0]) ** 2 / 8.0
        return min(spare, float((dist.min(axis=0) - ob[:, 4] - sag).min()))

    # -- goal -------------------------------------------------------------------------------
    def goal_spare(self, g: Point) -> float:
        """Spare clearance of standing at ``g`` when the robot gets there (straight-line time)."""
        spare = math.inf
        if self.free is None or not self.free.contains(g, 1e-9):
            return -math.inf
        for b in self.forbidden:
            spare = min(spare, b.distance(g) - self.config.clearance)
        if len(self.ob):
            d = math.hypot(g[0] - self.start[0], g[1] - self.start[1])
            t = trapezoid_duration(d, self.timing.v, self.timing.a)
            ob = self.ob
            dist = np.hypot(g[0] - ob[:, 0] - ob[:, 2] * t, g[1] - ob[:, 1] - ob[:, 3] * t)
            spare = min(spare, float((dist - ob[:, 4]).min()))
        return spare

    def free_goal(self, goal: Point) -> Point | None:
        """``goal``, or the nearest point to it where the robot may stand; None if none."""
        assert self.free is not None
        g = self.free.clamp(goal)
        if self.goal_spare(g) >= 0.0:
            return g
        cands: list[Point] = []
        d = math.hypot(g[0] - self.start[0], g[1] - self.start[1])
        t = trapezoid_duration(d, self.timing.v, self.timing.a)
        for x, y, vx, vy, R in self.ob:
            cx, cy = x + vx * t, y + vy * t
            r = math.hypot(g[0] - cx, g[1] - cy)
            if r < R:
                out = R + self.pad
                if r > _EPS:
                    cands.append((cx + (g[0] - cx) * out / r, cy + (g[1] - cy) * out / r))
                for k in range(16):
                    a = 2.0 * math.pi * k / 16
                    cands.append((cx + out * math.cos(a), cy + out * math.sin(a)))
        c = self.config.clearance + self.pad
        for x0, x1, y0, y1 in self.boxes:
            cands += [(x0 - c, g[1]), (x1 + c, g[1]), (g[0], y0 - c), (g[0], y1 + c)]
        best: tuple[float, Point] | None = None
        for p in cands:
            q = self.free.clamp(p)
            if self.goal_spare(q) >= 0.0:
                dq = math.hypot(q[0] - goal[0], q[1] - goal[1])
                if best is None or dq < best[0]:
                    best = (dq, q)
        return None if best is None else best[1]

    # -- graph ----------------------------------------------------------------------------------
    def nodes(self, goal: Point) -> tuple[np.ndarray, np.ndarray]:
        """Graph nodes (N, 2): start, goal, rings around the predicted obstacles, corners of the
        inflated areas; and each node's two polygon neighbours (N, 4), NaN for start and goal."""
        assert self.free is not None
        f = self.free
        tm = self.timing
        n = self.config.ring_vertices
        ang = 2.0 * math.pi * (np.arange(n) + 0.5) / n
        ring = np.stack([np.cos(ang), np.sin(ang)], axis=1) / math.cos(math.pi / n)
        sx, sy = self.start
        pad = self.pad
        pts = [np.array([self.start, goal], dtype=float)]
        nbr = [np.full((2, 4), np.nan)]
        keep = [np.ones(2, dtype=bool)]
        ob = self.ob
        for x, y, vx, vy, R in ob:
            t = 0.0
            for _ in range(3):  # the time the robot needs to get to where the obstacle will be
                gap = max(math.hypot(x + vx * t - sx, y + vy * t - sy) - R, 0.0)
                t = float(tm.t_at(np.array(gap), np.array(_L_CRUISE)))
            poly = np.array([x + vx * t, y + vy * t]) + (R + pad) * ring
            nbr.append(np.concatenate([np.roll(poly, 1, axis=0), np.roll(poly, -1, axis=0)],
                                      axis=1))
            poly = np.stack([np.clip(poly[:, 0], f.x_min, f.x_max),
                             np.clip(poly[:, 1], f.y_min, f.y_max)], axis=1)
            dist = np.hypot(poly[:, 0, None] - ob[:, 0] - ob[:, 2] * t,
                            poly[:, 1, None] - ob[:, 1] - ob[:, 3] * t)
            keep.append(np.all(dist >= ob[:, 4] * (1.0 - 1e-9), axis=1))
            pts.append(poly)
        c = self.config.clearance * (1.0 + 1e-6)
        for x0, x1, y0, y1 in self.boxes:
            lo_x, hi_x, lo_y, hi_y = x0 - c, x1 + c, y0 - c, y1 + c
            corners = np.array([(lo_x, lo_y), (lo_x, hi_y), (hi_x, hi_y), (hi_x, lo_y)])
            pts.append(corners)
            nbr.append(np.concatenate([np.roll(corners, 1, axis=0),
                                       np.roll(corners, -1, axis=0)], axis=1))
            keep.append(np.ones(4, dtype=bool))
        arr, nb, ok = np.concatenate(pts), np.concatenate(nbr), np.concatenate(keep)
        rest = arr[2:]  # drop nodes in an area or outside the bounds (never start and goal)
        if len(self.boxes):
            ok[2:] &= _seg_box_dist(rest, rest, self.boxes, self.config.clearance).min(axis=1) \
                >= self.config.clearance * (1.0 - 1e-9)
        ok[2:] &= ((rest[:, 0] >= f.x_min - _EPS) & (rest[:, 0] <= f.x_max + _EPS)
                   & (rest[:, 1] >= f.y_min - _EPS) & (rest[:, 1] <= f.y_max + _EPS))
        return arr[ok], nb[ok]

    @staticmethod
    def tangent(u: np.ndarray, nodes: np.ndarray, nbr: np.ndarray) -> np.ndarray:
        """Which ``nodes`` a shortest path from ``u`` may go to: those the line from ``u``
        touches (both polygon neighbours on one side), and nodes without a polygon."""
        wx, wy = nodes[:, 0] - u[0], nodes[:, 1] - u[1]
        c1 = wx * (nbr[:, 1] - nodes[:, 1]) - wy * (nbr[:, 0] - nodes[:, 0])
        c2 = wx * (nbr[:, 3] - nodes[:, 1]) - wy * (nbr[:, 2] - nodes[:, 0])
        return np.isnan(nbr[:, 0]) | (c1 * c2 >= 0.0)

    def search(self, nodes: np.ndarray, nbr: np.ndarray) -> list[int] | None:
        """A* over the visibility graph of ``nodes`` (0: start, 1: goal), edges checked in time;
        only edges tangent at their end (:meth:`tangent`), as shortest paths are."""
        N = len(nodes)
        goal = (float(nodes[1, 0]), float(nodes[1, 1]))
        h = np.hypot(nodes[:, 0] - goal[0], nodes[:, 1] - goal[1])
        g = np.full(N, math.inf)
        g[0] = 0.0
        parent = np.full(N, -1)
        closed = np.zeros(N, dtype=bool)
        self._boxes_nn = boxes = self.box_spare(nodes)
        heap = [(float(h[0]), 0)]
        while heap:
            _, u = heapq.heappop(heap)
            if closed[u]:
                continue
            closed[u] = True
            if u == 1:
                path = [1]
                while path[-1] != 0:
                    path.append(int(parent[path[-1]]))
                return path[::-1]
            # the start may lie inside a ring (relief): no tangents from there
            useful = self.tangent(nodes[u], nodes, nbr) if u else True
            cand = np.flatnonzero(~closed & (boxes[u] >= 0.0) & useful)
            pu = (float(nodes[u, 0]), float(nodes[u, 1]))
            spare = self.edges(pu, float(g[u]), nodes[cand], cand == 1, goal, u == 0,
                               boxes[u, cand])
            ok = cand[spare >= 0.0]
            if len(ok) == 0:
                continue
            new = g[u] + np.hypot(nodes[ok, 0] - pu[0], nodes[ok, 1] - pu[1])
            better = new < g[ok]
            for v, gv in zip(ok[better].tolist(), new[better].tolist(), strict=True):
                g[v] = gv
                parent[v] = u
                heapq.heappush(heap, (gv + float(h[v]), v))
        return None

    def shortcut(self, nodes: np.ndarray, path: list[int]) -> list[Point]:
        """From each kept point, jump to the farthest later point of ``path`` with a clear edge."""
        goal = (float(nodes[1, 0]), float(nodes[1, 1]))
        out = [path[0]]
        i, s = 0, 0.0
        while i < len(path) - 1:
            later = np.array(path[i + 1:])
            pu = (float(nodes[path[i], 0]), float(nodes[path[i], 1]))
            spare = self.edges(pu, s, nodes[later], later == 1, goal, i == 0,
                               self._boxes_nn[path[i], later])
            ok = np.flatnonzero(spare >= 0.0)
            j = i + 1 + (int(ok[-1]) if len(ok) else 0)  # none clear: keep the searched edge
            s += math.hypot(nodes[path[j], 0] - pu[0], nodes[path[j], 1] - pu[1])
            out.append(path[j])
            i = j
        return [(float(nodes[k, 0]), float(nodes[k, 1])) for k in out]

    def make(self, points: Sequence[Point], goal: Point, clear: bool | None = None) -> Plan:
        pts = _dedup(points)
        if len(pts) == 1:
            pts = [pts[0], pts[0]]
        length = _length(pts)
        spare = self.verify(pts, relief=True)
        ok = spare >= -1e-9 and not self.start_violated and clear is not False
        return Plan(waypoints=tuple((float(x), float(y)) for x, y in pts), length=length,
                    duration=trapezoid_duration(length, self.limits.v_max, self.limits.a_max),
                    clear=bool(ok), goal=(float(goal[0]), float(goal[1])),
                    clearance=float(spare))


def _scene(start: Sequence[float], obstacles: Sequence[Obstacle], limits: Limits, bounds: Box,
           forbidden: Sequence[Box], config: PlannerConfig | None) -> _Scene:
    s = _check_point("start", start)
    for i, o in enumerate(obstacles):
        if not isinstance(o, Obstacle):
            raise ValueError(f"plan: obstacles[{i}] = {o!r} is not an Obstacle")
    for i, b in enumerate(forbidden):
        if not isinstance(b, Box):
            raise ValueError(f"plan: forbidden[{i}] = {b!r} is not a Box")
    if not isinstance(limits, Limits) or not isinstance(bounds, Box):
        raise ValueError("plan: limits must be an omni_control.goals.Limits and bounds a Box")
    cfg = config or PlannerConfig()
    scene = _Scene(s, obstacles, limits, bounds, forbidden, cfg)
    if scene.free is None:
        raise ValueError(f"plan: bounds {bounds} leave no room for a robot keeping "
                         f"{cfg.clearance} m (robot_radius + margin) from them")
    return scene


def plan(start: Sequence[float], goal: Sequence[float], obstacles: Sequence[Obstacle],
         limits: Limits, bounds: Box, *, forbidden: Sequence[Box] = (),
         config: PlannerConfig | None = None) -> Plan:
    """A path from ``start`` to ``goal`` around moving ``obstacles`` (see the module docstring).

    ``bounds``: the box the robot's body stays in (the centre keeps ``robot_radius + margin``
    from its sides); ``forbidden``: boxes the body keeps out of (e.g. :func:`goal_areas`);
    ``limits``: the speed and acceleration the controller will drive the path at. Bad arguments
    raise ValueError saying what is accepted.
    """
    scene = _scene(start, obstacles, limits, bounds, forbidden, config)
    g = _check_point("goal", goal)
    return _plan(scene, g)


def _plan(scene: _Scene, asked: Point) -> Plan:
    start = scene.start
    goal = scene.free_goal(asked)
    if goal is None:
        return scene.make([start, asked], asked, clear=False)
    direct = scene.edges(start, 0.0, np.array([goal]), np.array([True]), goal, True)
    if direct[0] >= 0.0:
        return scene.make([start, goal], goal)
    nodes, nbr = scene.nodes(goal)
    path = scene.search(nodes, nbr)
    if path is None:
        return scene.make([start, goal], goal, clear=False)
    best = scene.shortcut(nodes, path)
    spare = scene.verify(best, relief=True)
    if spare < -1e-9:  # a shortcut changed the timing for the worse: the searched path then
        raw = [(float(nodes[k, 0]), float(nodes[k, 1])) for k in path]
        if scene.verify(raw, relief=True) > spare:
            best = raw
    return scene.make(best, goal)


def verify(waypoints: Sequence[Sequence[float]], obstacles: Sequence[Obstacle], limits: Limits,
           bounds: Box, *, forbidden: Sequence[Box] = (),
           config: PlannerConfig | None = None) -> float:
    """Smallest spare clearance (m; < 0: a violation) of ``waypoints`` driven as a PATH goal.

    The check :func:`plan` ends with: the exact rest-to-rest profile, obstacles along their
    velocity, areas and bounds. An obstacle or area the start is already too close to only may
    not come closer.
    """
    pts = [_check_point(f"waypoints[{i}]", p) for i, p in enumerate(waypoints)]
    if not pts:
        raise ValueError("verify: at least one waypoint is needed")
    scene = _scene(pts[0], obstacles, limits, bounds, forbidden, config)
    return scene.verify(pts, relief=True)


class Planner:
    """Keeps the last plan; :meth:`replan` switches paths only for a reason (hysteresis).

    The fresh plan is taken when there is no kept one ("first"), the goal moved more than
    ``goal_tolerance`` ("new goal"), the robot is farther than ``path_tolerance`` from the kept
    path ("off path"), or the kept path is blocked now ("blocked": some clearance short by more
    than ``keep_slack``, so an obstacle drifting a few cm does not flip it). Otherwise the kept
    plan stays
    ("kept") unless the fresh one is clear and shorter than the kept path's rest by
    ``max(switch_margin, switch_ratio * rest)`` ("shorter"). :attr:`changed` tells the caller
    whether to send a new MotionGoal (a kept plan is returned as it was sent), :attr:`reason` why.

    "Blocked" is checked as the controller drives the kept plan: with ``now`` (s, any clock) the
    robot is where the plan's profile puts it ``now - t_sent`` after it was taken; without, the
    rest of the path from the robot's position is re-timed from rest.
    """

    def __init__(self, limits: Limits, bounds: Box, *, forbidden: Sequence[Box] = (),
                 config: PlannerConfig | None = None) -> None:
        self.limits = limits
        self.bounds = bounds
        self.forbidden = tuple(forbidden)
        self.config = config or PlannerConfig()
        self.plan: Plan | None = None
        self.changed = False
        self.reason = ""
        self._asked: Point | None = None
        self._sent: float | None = None

    def reset(self) -> None:
        """Forget the kept plan (e.g. when the behaviour ends)."""
        self.plan, self._asked, self._sent, self.changed, self.reason = None, None, None, \
            False, ""

    def replan(self, start: Sequence[float], goal: Sequence[float],
               obstacles: Sequence[Obstacle], now: float | None = None) -> Plan:
        """The plan to follow from ``start`` now; sets :attr:`changed` and :attr:`reason`."""
        scene = _scene(start, obstacles, self.limits, self.bounds, self.forbidden, self.config)
        asked = _check_point("goal", goal)
        if now is not None:
            now = check_range("Planner.replan", "now", now, _FINITE, lo_open=True)
        fresh = _plan(scene, asked)
        rest, why = self._rest(scene, asked)
        if rest is None:
            return self._take(fresh, asked, now, why)
        assert self.plan is not None
        if now is not None and self._sent is not None:
            spare = scene.verify(self.plan.waypoints, relief=False, elapsed=now - self._sent)
        else:
            spare = scene.verify(rest, relief=True)
        if spare < -self.config.keep_slack - 1e-9:
            return self._take(fresh, asked, now, "blocked")
        left = _length(rest)
        cfg = self.config
        if fresh.clear and fresh.length < left - max(cfg.switch_margin, cfg.switch_ratio * left):
            return self._take(fresh, asked, now, "shorter")
        self.changed, self.reason = False, "kept"
        return self.plan

    def _take(self, p: Plan, asked: Point, now: float | None, reason: str) -> Plan:
        self.plan, self._asked, self._sent = p, asked, now
        self.changed, self.reason = True, reason
        return p

    def _rest(self, scene: _Scene, asked: Point) -> tuple[list[Point] | None, str]:
        """The kept path from the robot's position on, or None and why there is none."""
        if self.plan is None or self._asked is None:
            return None, "first"
        if math.hypot(asked[0] - self._asked[0], asked[1] - self._asked[1]) \
                > self.config.goal_tolerance:
            return None, "new goal"
        pts = np.array(self.plan.waypoints, dtype=float)
        a, b = pts[:-1], pts[1:]
        d = _seg_point_dist(a[:, 0], a[:, 1], b[:, 0], b[:, 1], scene.start[0], scene.start[1])
        i = int(np.argmin(d))
        if d[i] > self.config.path_tolerance:
            return None, "off path"
        return [scene.start, *self.plan.waypoints[i + 1:]], ""
