"""Core tests of the trajectory module (role_engine.trajectory): paths around moving robots.

The robot is simulated the way the controller drives a MotionGoal PATH
(:class:`omni_control.goals.PathGoal`: one rest-to-rest trapezoid along the polyline), the
obstacles along their velocity; nothing of the planner's own checks is reused for that.
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Sequence

import numpy as np
import pytest

from omni_control.goals import Limits, PathGoal, trapezoid, trapezoid_duration
from omni_runtime.field import FieldGeometry
from role_engine.trajectory import (
    Box,
    Obstacle,
    Plan,
    Planner,
    PlannerConfig,
    _Timing,
    goal_areas,
    plan,
    verify,
)

LIMITS = Limits(v_max=1.5, a_max=2.0)
CFG = PlannerConfig()  # robot radius 0.25 m, margin 0.1 m
FIELD = FieldGeometry()
BOUNDS = Box.field(FIELD, 0.5)  # 13 m x 9 m: the lines and half the carpet
CLEAR = CFG.robot_radius + CFG.margin


def _seg_dist(a: Sequence[float], b: Sequence[float], p: Sequence[float]) -> float:
    """Distance from point p to segment a-b."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    den = dx * dx + dy * dy
    u = 0.0 if den == 0.0 else min(max(((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / den, 0.0),
                                   1.0)
    return math.hypot(a[0] + u * dx - p[0], a[1] + u * dy - p[1])


def _separation(p: Plan, obstacles: Sequence[Obstacle], limits: Limits = LIMITS,
                dt: float = 0.005) -> float:
    """Smallest body-to-body gap (m) while the robot drives ``p`` as a PATH goal."""
    goal = PathGoal(waypoints=p.waypoints, limits=limits)
    origin = (p.waypoints[0][0], p.waypoints[0][1], 0.0)
    T = goal.duration(origin)
    worst = math.inf
    for k in range(int(T / dt) + 2):
        t = min(k * dt, T)
        ref = goal.reference(t, origin)
        for o in obstacles:
            gap = math.hypot(ref.x - o.x - o.vx * t, ref.y - o.y - o.vy * t)
            worst = min(worst, gap - CFG.robot_radius - o.radius)
    return worst


def _box_dist(a: Sequence[float], b: Sequence[float], box: Box, n: int = 400) -> float:
    """Distance of segment a-b to a box, by dense sampling (test-side, independent)."""
    return min(box.distance((a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n))
               for k in range(n + 1))


# --- free field, static obstacles ----------------------------------------------------------------


def test_a_free_field_gives_the_straight_line_with_the_controllers_duration() -> None:
    p = plan((-3.0, -1.0), (4.0, 2.0), [], LIMITS, BOUNDS)
    assert p.waypoints == ((-3.0, -1.0), (4.0, 2.0))
    assert p.length == pytest.approx(math.hypot(7.0, 3.0))
    assert p.duration == pytest.approx(trapezoid_duration(p.length, 1.5, 2.0))
    assert p.clear and p.goal == (4.0, 2.0)
    # an obstacle well off the line changes nothing
    q = plan((-3.0, -1.0), (4.0, 2.0), [Obstacle(0.0, 3.0)], LIMITS, BOUNDS)
    assert q.waypoints == p.waypoints and q.clear


def test_a_static_obstacle_on_the_line_is_passed_by_the_margin_on_every_segment() -> None:
    ob = Obstacle(0.0, 0.0, radius=0.25)
    p = plan((-3.0, 0.0), (3.0, 0.0), [ob], LIMITS, BOUNDS)
    assert p.clear and len(p.waypoints) > 2
    for a, b in itertools.pairwise(p.waypoints):
        assert _seg_dist(a, b, (ob.x, ob.y)) >= ob.radius + CLEAR - 1e-9
    assert p.length < 6.0 * 1.05, "the detour is far longer than going round the robot"
    assert p.waypoints[0] == (-3.0, 0.0) and p.waypoints[-1] == (3.0, 0.0)


def test_random_static_scenes_keep_every_segment_clear() -> None:
    rng = random.Random(7)
    solved = 0
    for _ in range(40):
        obs = [Obstacle(rng.uniform(-4, 4), rng.uniform(-3, 3), radius=rng.uniform(0.2, 0.35))
               for _ in range(7)]
        start, goal = (-5.0, rng.uniform(-3, 3)), (5.0, rng.uniform(-3, 3))
        if any(math.hypot(o.x - q[0], o.y - q[1]) < o.radius + CLEAR + 0.05
               for o in obs for q in (start, goal)):
            continue
        p = plan(start, goal, obs, LIMITS, BOUNDS)
        if not p.clear:
            continue
        solved += 1
        for a, b in itertools.pairwise(p.waypoints):
            for o in obs:
                assert _seg_dist(a, b, (o.x, o.y)) >= o.radius + CLEAR - 1e-9
    assert solved >= 25


# --- moving obstacles ------------------------------------------------------------------------


def test_an_obstacle_crossing_the_line_is_avoided_in_time() -> None:
    start, goal = (-3.0, 0.0), (3.0, 0.0)
    straight = plan(start, goal, [], LIMITS, BOUNDS)
    t_mid = 0.5 * straight.duration  # the robot is at x = 0 then
    crosser = Obstacle(0.0, -1.2 * t_mid, vx=0.0, vy=1.2)  # reaches the line at t_mid
    assert _separation(straight, [crosser]) < 0.0, "the scene does not test anything"
    p = plan(start, goal, [crosser], LIMITS, BOUNDS)
    assert p.clear and len(p.waypoints) > 2
    assert _separation(p, [crosser]) >= 0.0
    # the static picture at t = 0 alone would not have seen it: the line is far from (0, -3.3)
    assert _seg_dist(start, goal, (crosser.x, crosser.y)) > 2.0


def test_seven_moving_robots_are_kept_apart_all_along_the_plan() -> None:
    rng = random.Random(11)
    areas = goal_areas(FIELD)
    clear = 0
    for _ in range(30):
        start = (rng.uniform(-4.5, 4.5), rng.uniform(-3.5, 3.5))
        goal = (rng.uniform(-4.5, 4.5), rng.uniform(-3.5, 3.5))
        obs: list[Obstacle] = []
        while len(obs) < 7:
            o = Obstacle(rng.uniform(-5.5, 5.5), rng.uniform(-3.8, 3.8),
                         rng.gauss(0.0, 0.8), rng.gauss(0.0, 0.8))
            if math.hypot(o.x - start[0], o.y - start[1]) > 1.0:
                obs.append(o)
        p = plan(start, goal, obs, LIMITS, BOUNDS, forbidden=areas)
        if not p.clear:
            continue
        clear += 1
        assert _separation(p, obs) >= 0.0, (start, goal, obs, p)
        assert p.clearance >= -1e-9
    assert clear >= 24


def test_the_planners_profile_is_the_controllers() -> None:
    tm = _Timing(LIMITS)
    for L in (0.3, 1.0, 5.0, 12.0):
        T = trapezoid_duration(L, 1.5, 2.0)
        ts = np.linspace(0.0, T, 57)
        s = tm.s_at(ts, np.array(L))
        assert s == pytest.approx([trapezoid(L, 1.5, 2.0, t)[0] for t in ts], abs=1e-9)
        assert tm.t_at(s, np.array(L)) == pytest.approx(ts, abs=1e-6)


# --- goals, bounds, areas ----------------------------------------------------------------------


def test_a_goal_inside_an_obstacle_moves_to_the_nearest_free_point() -> None:
    ob = Obstacle(2.0, 0.0, radius=0.25)
    asked = (1.9, 0.0)  # 0.1 m from its centre: inside the clearance 0.6 m
    p = plan((-2.0, 0.0), asked, [ob], LIMITS, BOUNDS)
    assert p.clear
    assert p.goal == p.waypoints[-1]
    assert math.hypot(p.goal[0] - ob.x, p.goal[1] - ob.y) >= ob.radius + CLEAR - 1e-9
    # nearest: straight out from the centre through the asked point (within the planner's pad)
    assert p.goal == pytest.approx((2.0 - (ob.radius + CLEAR), 0.0), abs=0.02)


def test_a_goal_with_no_free_point_near_gives_clear_false() -> None:
    tiny = Box(-1.0, 1.0, -1.0, 1.0)  # the robot centre may use [-0.65, 0.65]^2
    ob = Obstacle(0.0, 0.0, radius=1.0)  # covers all of it
    p = plan((0.5, 0.5), (0.0, 0.0), [ob], LIMITS, tiny)
    assert not p.clear


def test_bounds_are_respected_and_a_goal_outside_is_clamped() -> None:
    # an obstacle on the touch line: the way round is on the field side only
    obs = [Obstacle(0.0, -4.3, radius=0.3)]
    p = plan((-3.0, -4.1), (3.0, -4.1), obs, LIMITS, BOUNDS)
    inner = BOUNDS.shrunk(CLEAR)
    assert inner is not None and p.clear
    for q in p.waypoints[1:]:
        assert inner.contains(q, 1e-9)
    assert _separation(p, obs) >= 0.0
    out = plan((0.0, 0.0), (9.0, 7.0), [], LIMITS, BOUNDS)
    assert out.goal == pytest.approx((inner.x_max, inner.y_max))
    assert out.waypoints[-1] == out.goal


def test_goal_areas_when_forbidden_are_gone_round_by_the_margin() -> None:
    yellow, blue = goal_areas(FIELD)
    assert yellow.x_max == pytest.approx(-5.0) and blue.x_min == pytest.approx(5.0)
    start, goal = (-5.3, -3.2), (-5.3, 3.2)  # either side of the yellow penalty area
    p = plan(start, goal, [], LIMITS, BOUNDS, forbidden=(yellow, blue))
    assert p.clear and len(p.waypoints) > 2
    for a, b in itertools.pairwise(p.waypoints):
        assert _box_dist(a, b, yellow) >= CLEAR - 1e-6
    free = plan(start, goal, [], LIMITS, BOUNDS)
    assert free.waypoints == (start, goal)  # not forbidden: straight through


# --- replanning ------------------------------------------------------------------------------


def _side(p: Plan) -> float:
    """Mean y of the inner waypoints: which side of an obstacle at y ~ 0 the path takes."""
    inner = p.waypoints[1:-1]
    return sum(q[1] for q in inner) / len(inner)


def test_replanning_keeps_the_path_under_small_changes_and_switches_when_blocked() -> None:
    start, goal = (-3.0, 0.0), (3.0, 0.0)
    planner = Planner(LIMITS, BOUNDS)
    first = planner.replan(start, goal, [Obstacle(0.0, 0.02)])
    assert planner.changed and planner.reason == "first" and first.clear
    assert _side(first) < 0.0  # obstacle a little above: below is shorter
    # the obstacle drifts a little below the line: alone, a fresh plan flips to the other side
    drifted = [Obstacle(0.0, -0.02)]
    assert _side(plan(start, goal, drifted, LIMITS, BOUNDS)) > 0.0
    kept = planner.replan(start, goal, drifted)
    assert not planner.changed and planner.reason == "kept" and kept is first
    # the robot moved on along the kept path: still kept
    again = planner.replan((-2.0, -0.2), goal, drifted)
    assert not planner.changed and again is first
    # now something sits on the kept path: switch
    low = min(first.waypoints[1:-1], key=lambda q: q[1])
    blocker = [Obstacle(low[0], low[1]), *drifted]
    new = planner.replan((-2.0, -0.2), goal, blocker)
    assert planner.changed and planner.reason == "blocked"
    assert new.clear and _separation(new, blocker) >= 0.0
    # a new goal is a new plan
    planner.replan((-2.0, -0.2), (3.0, 2.0), blocker)
    assert planner.changed and planner.reason == "new goal"


def test_replanning_switches_to_a_much_shorter_path_and_checks_the_kept_one_in_time() -> None:
    start, goal = (-3.0, 0.0), (3.0, 0.0)
    wall = [Obstacle(0.0, y, radius=0.3) for y in (-0.6, 0.0, 0.6)]
    planner = Planner(LIMITS, BOUNDS)
    around = planner.replan(start, goal, wall, now=10.0)
    assert around.clear and around.length > 6.0 + 0.5
    planner.replan(start, goal, wall[:1], now=10.1)  # most of the wall gone
    assert planner.changed and planner.reason == "shorter"
    short = planner.plan
    assert short is not None and short.length < around.length - 0.3
    # a robot crossing the kept path ahead, timed against where the plan puts us at now = 11.0:
    # the kept plan is blocked
    p_goal = PathGoal(waypoints=short.waypoints, limits=LIMITS)
    ref = p_goal.reference(1.0 + 1.5, (*short.waypoints[0], 0.0))  # 1.5 s from "now"
    crosser = Obstacle(ref.x, ref.y - 1.5, vx=0.0, vy=1.0)
    planner.replan((ref.x - 1.5, ref.y), goal, [*wall[:1], crosser], now=11.0)
    assert planner.changed and planner.reason in ("blocked", "off path")


# --- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize("make", [
    lambda: plan((math.nan, 0.0), (1.0, 0.0), [], LIMITS, BOUNDS),
    lambda: plan((0.0, 0.0), (1.0, math.inf), [], LIMITS, BOUNDS),
    lambda: plan((0.0, 0.0), (1.0,), [], LIMITS, BOUNDS),
    lambda: plan((0.0, 0.0), (1.0, 0.0), [(1.0, 2.0)], LIMITS, BOUNDS),  # type: ignore[list-item]
    lambda: plan((0.0, 0.0), (1.0, 0.0), [], LIMITS, Box(-0.3, 0.3, -0.3, 0.3)),
    lambda: Obstacle(0.0, 0.0, radius=0.0),
    lambda: Obstacle(0.0, 0.0, vx=math.nan),
    lambda: Box(1.0, 0.0, 0.0, 1.0),
    lambda: PlannerConfig(ring_vertices=3),
    lambda: PlannerConfig(margin=-0.1),
    lambda: verify([], [], LIMITS, BOUNDS),
])
def test_bad_arguments_are_refused_with_what_is_accepted(make: object) -> None:
    with pytest.raises(ValueError, match=r"invalid|needed|not an|no room|allowed"):
        make()  # type: ignore[operator]


def test_a_plan_is_a_path_goal_the_controller_accepts() -> None:
    p = plan((-3.0, 0.0), (3.0, 0.0), [Obstacle(0.0, 0.0)], LIMITS, BOUNDS)
    g = PathGoal(waypoints=p.waypoints, limits=LIMITS)
    assert g.duration((-3.0, 0.0, 0.0)) == pytest.approx(p.duration)
    same = plan((1.0, 1.0), (1.0, 1.0), [], LIMITS, BOUNDS)
    assert len(same.waypoints) == 2 and same.length == 0.0 and same.duration == 0.0
    PathGoal(waypoints=same.waypoints, limits=LIMITS)
