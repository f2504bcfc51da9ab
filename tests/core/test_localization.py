"""Localization core (chapter 5, eq. 33-43): arcs, sensitivity, flags, hysteresis, fusion, noise."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_kinematics.geometry import wrap_angle
from omni_localization.arcs import (
    Arc,
    ArcSolution,
    Landmarks,
    ObservationAngles,
    arc_fix,
    heading_from_bearings,
    inscribed_circles,
    intersections,
    locate,
    observation_angles,
    second_intersection,
)
from omni_localization.flags import (
    flag_fix,
    flag_of_quadrant,
    flag_position,
    flag_possible,
    nearest_flag_distance,
    quadrant,
)
from omni_localization.fusion import (
    EkfFusion,
    MotionNoise,
    WeightedFusion,
    apply_increment,
    make_fusion,
    odometry_increment,
)
from omni_localization.hysteresis import Hysteresis
from omni_localization.localizer import LocalizerConfig, VisionLocalizer, vision_error
from omni_localization.noise import AngularNoise, AwgnNoise
from omni_localization.sensitivity import (
    angle_jacobian,
    error_per_radian,
    fix_covariance,
    relative_sensitivity,
    sensitivity_map,
)
from omni_localization.sightings import (
    Fix,
    FlagSighting,
    GoalSighting,
    NoFix,
    Sightings,
    bearing_to,
    check_goal,
    sightings_at,
)
from omni_runtime.field import FieldGeometry

F = FieldGeometry()
COV = np.diag([1e-4, 1e-4, 1e-4])


def _fix(x: float, y: float, th: float, cov: np.ndarray = COV) -> Fix:
    return Fix(x, y, th, cov)


# -- arcs (5.1.2) ------------------------------------------------------------------------------
def test_noise_free_arcs_return_the_pose_at_50_random_points() -> None:
    rng = np.random.default_rng(50)
    for use_sign in (True, False):  # the signed pick and the chapter's search of eq. 34
        for _ in range(50):
            pose = (float(rng.uniform(-6.0, 6.0)), float(rng.uniform(-4.0, 4.0)),
                    float(rng.uniform(-math.pi, math.pi)))
            sol = arc_fix(sightings_at(pose, F), F, use_sign=use_sign)
            assert isinstance(sol, ArcSolution), (pose, sol)
            assert math.dist((sol.x, sol.y), pose[:2]) < 1e-3, (pose, sol)
            assert abs(wrap_angle(sol.theta - pose[2])) < 1e-6, (pose, sol)


def test_observation_angles_are_the_chapters() -> None:
    pose = (2.0, 1.0, 0.4)
    s = sightings_at(pose, F)
    a = observation_angles(s)
    assert isinstance(a, ObservationAngles) and a.near == "blue"
    L, R = (6.0, 1.05), (6.0, -1.05)  # blue posts seen from the field: left is +y
    C = (-6.0, 0.0)
    assert a.alpha == pytest.approx(wrap_angle(bearing_to(pose, L) - bearing_to(pose, R)))
    assert a.beta == pytest.approx(wrap_angle(bearing_to(pose, C) - bearing_to(pose, L)))
    assert a.gamma == pytest.approx(wrap_angle(bearing_to(pose, R) - bearing_to(pose, C)))
    assert 0.0 < a.alpha < math.pi
    # three angles from three bearings close the circle: the arcs meet in one point
    assert wrap_angle(a.alpha + a.beta + a.gamma) == pytest.approx(0.0, abs=1e-12)
    assert observation_angles(sightings_at((-3.0, -2.0, 0.0), F)).near == "yellow"  # type: ignore[union-attr]


def test_inscribed_circles_c1_c2_and_the_pick_by_sign() -> None:
    A, B, w = (1.0, 2.0), (-1.0, 0.5), 0.7
    c1, c2 = inscribed_circles(A, B, w)
    assert c1 is not None and c2 is not None
    chord = math.dist(A, B)
    for c in (c1, c2):  # both through A and B, radius |AB| / (2 sin w)
        assert c.r == pytest.approx(chord / (2.0 * math.sin(w)))
        assert math.dist((c.cx, c.cy), A) == pytest.approx(c.r)
        assert math.dist((c.cx, c.cy), B) == pytest.approx(c.r)
    # mirror images across AB: centres on either side
    cross = [(B[0] - A[0]) * (c.cy - A[1]) - (B[1] - A[1]) * (c.cx - A[0]) for c in (c1, c2)]
    assert cross[0] * cross[1] < 0.0
    # the signed arc picks C1 for +w, C2 for -w, and its points see A w CCW of B
    arc = Arc(A, B, w)
    assert arc.circle == c1 and Arc(A, B, -w).circle == c2
    for t in np.linspace(0.1, 2 * math.pi - 0.1, 40):
        p = (c1.cx + c1.r * math.cos(t), c1.cy + c1.r * math.sin(t))
        seen = arc.angle_at(p)
        assert min(abs(wrap_angle(seen - w)), abs(wrap_angle(seen - w + math.pi))) < 1e-9
        assert arc.contains(p) == (abs(wrap_angle(seen - w)) < 1e-6)
    # near 0 or pi the circle becomes the line AB: no circle, but the arc still works
    assert inscribed_circles(A, B, 1e-15) == (None, None)


def test_intersections_eq33_both_points_lie_on_both_circles() -> None:
    L, C, R = (6.0, 1.05), (-6.0, 0.0), (6.0, -1.05)
    pose = (1.0, 2.0, 0.3)
    a1 = Arc(L, R, wrap_angle(bearing_to(pose, L) - bearing_to(pose, R)))
    a2 = Arc(C, L, wrap_angle(bearing_to(pose, C) - bearing_to(pose, L)))
    a3 = Arc(R, C, wrap_angle(bearing_to(pose, R) - bearing_to(pose, C)))
    pts = intersections(a1, a2)
    assert len(pts) == 2 and pts[0] == L  # the shared landmark and the robot
    assert math.dist(pts[1], pose[:2]) < 1e-9
    p = second_intersection(R, a1, a3)
    assert p is not None and math.dist(p, pose[:2]) < 1e-9
    # two arcs without a common landmark: the radical-line route, two points on both circles
    b1 = Arc((0.0, 0.0), (2.0, 0.0), 1.0)
    b2 = Arc((1.0, 3.0), (1.0, -1.0), 0.8)
    pts = intersections(b1, b2)
    assert len(pts) == 2
    for q in pts:
        for arc in (b1, b2):
            c = arc.circle
            assert c is not None and math.dist((c.cx, c.cy), q) == pytest.approx(c.r, abs=1e-9)


def test_eq34_consistent_set_and_the_average_of_neighbouring_intersections() -> None:
    pose = (1.5, -2.0, 0.0)
    a = observation_angles(sightings_at(pose, F))
    assert isinstance(a, ObservationAngles)
    L, R, C = (6.0, 1.05), (6.0, -1.05), (-6.0, 0.0)
    marks = Landmarks(L, R, C)
    # alpha measured apart from the other two (0.2 deg off): the three arcs no longer meet
    bad = ObservationAngles(a.near, a.alpha + math.radians(0.2), a.beta, a.gamma)
    a1, a2, a3 = Arc(L, R, bad.alpha), Arc(C, L, bad.beta), Arc(R, C, bad.gamma)
    p12, p13, p23 = (second_intersection(L, a1, a2), second_intersection(R, a1, a3),
                     second_intersection(C, a2, a3))
    assert p12 is not None and p13 is not None and p23 is not None
    assert math.dist(p12, p13) > 1e-3
    for use_sign in (True, False):
        sol = locate(bad, marks, use_sign=use_sign, neighbourhood=1.0)
        assert isinstance(sol, ArcSolution) and len(sol.points) == 3
        mean = ((p12[0] + p13[0] + p23[0]) / 3, (p12[1] + p13[1] + p23[1]) / 3)
        assert (sol.x, sol.y) == pytest.approx(mean, abs=1e-9)
        assert sol.spread == pytest.approx(max(math.dist(q, mean) for q in (p12, p13, p23)))
    # a far intersection is no neighbour: only the consistent pair is averaged
    sol = locate(bad, marks, neighbourhood=1e-6)
    assert isinstance(sol, ArcSolution)
    if math.dist(p23, ((p12[0] + p13[0]) / 2, (p12[1] + p13[1]) / 2)) > math.dist(p12, p13):
        assert len(sol.points) == 2
    # pairs farther apart than max_spread: no fix
    assert isinstance(locate(bad, marks, max_spread=1e-6), NoFix)


def test_angle_at_pi_the_arc_is_a_line_and_still_fixes() -> None:
    # on the segment from the far centre to the near left post beta = pi exactly
    L, C = (6.0, 1.05), (-6.0, 0.0)
    p = (0.5 * (L[0] + C[0]), 0.5 * (L[1] + C[1]))
    a = observation_angles(sightings_at((*p, 0.2), F))
    assert isinstance(a, ObservationAngles)
    assert abs(abs(a.beta) - math.pi) < 1e-9
    sol = arc_fix(sightings_at((*p, 0.2), F), F)
    assert isinstance(sol, ArcSolution) and math.dist((sol.x, sol.y), p) < 1e-6


def test_degenerate_and_garbage_give_no_fix_never_an_exception() -> None:
    good = sightings_at((1.0, 1.0, 0.0), F)
    nan = Sightings((dataclasses.replace(good.goals[0], left=math.nan), good.goals[1]))
    assert isinstance(arc_fix(nan, F), NoFix) and arc_fix(nan, F).garbage  # type: ignore[union-attr]
    swapped = Sightings((dataclasses.replace(good.goals[0], left=good.goals[0].right,
                                             right=good.goals[0].left), good.goals[1]))
    out = arc_fix(swapped, F)
    assert isinstance(out, NoFix) and out.garbage and "left" in out.reason
    one = Sightings(good.goals[:1])
    assert isinstance(arc_fix(one, F), NoFix) and not arc_fix(one, F).garbage  # type: ignore[union-attr]
    occluded = Sightings((dataclasses.replace(good.goals[0], occluded=True), good.goals[1]))
    assert isinstance(arc_fix(occluded, F), NoFix)
    # on the danger circle (through both near posts and the far centre) the arcs coincide
    cx = 1.1025 / 24.0
    r = math.hypot(6.0 - cx, 1.05)
    on = (cx + r * math.cos(0.5), r * math.sin(0.5))
    sol = arc_fix(sightings_at((*on, 0.0), F), F)
    assert isinstance(sol, NoFix) or math.isfinite(sol.x)
    # straight arcs that never meet: no point
    assert locate(ObservationAngles("blue", 0.0, 0.0, 0.0),
                  Landmarks((6.0, 1.05), (6.0, -1.05), (-6.0, 0.0))).__class__ is NoFix
    assert isinstance(locate(ObservationAngles("blue", math.nan, 1.0, 1.0),
                             Landmarks((6.0, 1.05), (6.0, -1.05), (-6.0, 0.0))), NoFix)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=6,
                max_size=6),
       st.booleans())
def test_any_bearings_give_a_fix_or_no_fix(b: list[float], use_sign: bool) -> None:
    s = Sightings((GoalSighting("yellow", b[0], b[1], b[2]),
                   GoalSighting("blue", b[3], b[4], b[5])))
    out = arc_fix(s, F, use_sign=use_sign)
    assert isinstance(out, (ArcSolution, NoFix))
    if isinstance(out, ArcSolution):
        assert math.isfinite(out.x) and math.isfinite(out.y) and math.isfinite(out.theta)


_any = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=200, deadline=None)
@given(st.lists(_any, min_size=6, max_size=6), st.lists(_any, min_size=4, max_size=4),
       st.sampled_from([None, "FRONT_LEFT", "BACK_RIGHT"]),
       st.tuples(st.floats(-7.0, 7.0), st.floats(-5.0, 5.0), st.floats(-3.14, 3.14)),
       st.booleans())
def test_the_localizer_never_raises_on_garbage(b: list[float], fl: list[float],
                                               name: str | None,
                                               memory: tuple[float, float, float],
                                               occluded: bool) -> None:
    s = Sightings((GoalSighting("yellow", b[0], b[1], b[2], occluded=occluded),
                   GoalSighting("blue", b[3], b[4], b[5])),
                  (FlagSighting(name, fl[0], fl[1]), FlagSighting(None, fl[2], fl[3])))
    loc = VisionLocalizer(F)
    kept, refused = loc.screen(s, memory)
    assert all(isinstance(r, str) for r in refused)
    out = loc.fix(kept, memory)
    assert isinstance(out, (Fix, NoFix))
    if isinstance(out, Fix):
        assert np.all(np.isfinite(out.covariance)) and F.inside(out.x, out.y, F.margin)


def test_near_zero_alpha_at_the_goal_line_does_not_raise() -> None:
    for y in (1.2, 2.0, 3.9):
        for dx in (0.0, 1e-9, 1e-6, 1e-3):
            out = arc_fix(sightings_at((6.0 - dx, y, 0.3), F), F)
            assert isinstance(out, (ArcSolution, NoFix))


def test_behind_the_goal_line_with_memory() -> None:
    pose = (6.5, 2.0, 1.0)  # in the margin beside the blue goal: left and right swap
    sol = arc_fix(sightings_at(pose, F), F, behind=True)
    assert isinstance(sol, ArcSolution) and math.dist((sol.x, sol.y), pose[:2]) < 1e-6
    assert isinstance(arc_fix(sightings_at(pose, F), F), NoFix)


def test_heading_from_bearings_weights_and_wrap() -> None:
    p = (0.5, -0.5)
    th = math.pi - 1e-3  # next to the wrap
    marks = [((6.0, 1.0), 0.0), ((-6.0, 0.0), 0.0), ((3.0, -4.0), 0.0)]
    marks = [(q, bearing_to((*p, th), q)) for q, _ in marks]
    assert abs(wrap_angle(heading_from_bearings(p, marks) - th)) < 1e-12
    assert math.isnan(heading_from_bearings(p, []))


# -- sensitivity (5.2) ------------------------------------------------------------------------
def test_sensitivity_eq37_and_the_error_per_radian() -> None:
    res = angle_jacobian(2.0, 1.0, F)
    assert res is not None
    J, a = res
    # the Jacobian is the derivative: a small change of alpha alone moves the fix by J[:, 0] h
    h = 1e-4
    marks = Landmarks((6.0, 1.05), (6.0, -1.05), (-6.0, 0.0))
    s0 = locate(a, marks)
    s1 = locate(ObservationAngles(a.near, a.alpha + h, a.beta, a.gamma), marks)
    assert isinstance(s0, ArcSolution) and isinstance(s1, ArcSolution)
    assert (s1.x - s0.x) / h == pytest.approx(J[0, 0], rel=1e-2)
    assert (s1.y - s0.y) / h == pytest.approx(J[1, 0], rel=1e-2)
    S = relative_sensitivity(2.0, 1.0, J, a)
    assert S[0, 1] == pytest.approx(a.beta / 2.0 * J[0, 1])
    assert S[1, 2] == pytest.approx(a.gamma / 1.0 * J[1, 2])
    assert np.all(np.isnan(relative_sensitivity(0.0, 1.0, J, a)[0]))
    assert error_per_radian(J) == pytest.approx(float(np.linalg.norm(J)))


def test_sensitivity_map_is_worst_near_the_corners() -> None:
    corner = np.linspace(4.6, 5.9, 5), np.linspace(2.6, 3.9, 5)  # within ~1.5 m of (6, 4)
    mid = np.linspace(-3.0, 3.0, 5), np.linspace(-2.0, 2.0, 5)
    m_corner = sensitivity_map(F, *corner)
    m_mid = sensitivity_map(F, *mid)
    assert np.nanmedian(m_corner.error) > 3.0 * np.nanmedian(m_mid.error)
    # the field is symmetric: the mirrored corner is as sensitive
    m_back = sensitivity_map(F, -corner[0], -corner[1])
    assert np.allclose(m_back.error, m_corner.error, rtol=1e-3)
    assert m_mid.S.shape == (5, 5, 2, 3) and m_mid.max_relative().shape == (5, 5)


def test_fix_covariance_matches_monte_carlo() -> None:
    pose = (3.0, 1.5, 0.2)
    sigma = math.radians(0.3)
    cov = fix_covariance(sightings_at(pose, F), F, sigma)
    assert cov is not None
    noise = AngularNoise(sigma, sigma)
    rng = np.random.default_rng(3)
    errs = []
    for _ in range(600):
        sol = arc_fix(noise.apply(sightings_at(pose, F), rng), F)
        assert isinstance(sol, ArcSolution)
        errs.append((sol.x - pose[0], sol.y - pose[1], wrap_angle(sol.theta - pose[2])))
    mc = np.cov(np.array(errs).T)
    for i in range(3):
        assert mc[i, i] == pytest.approx(cov[i, i], rel=0.25)


# -- error maps with the angular noise: the corner weakness and the flags ----------------------
def _corner_points() -> list[tuple[float, float]]:
    pts = []
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            for dx, dy in ((0.3, 0.3), (0.7, 0.4), (0.4, 1.0), (1.1, 0.6), (0.9, 1.1), (0.2, 1.4)):
                pts.append((sx * (6.0 - dx), sy * (4.0 - dy)))
    return pts


def _mid_points() -> list[tuple[float, float]]:
    return [(x, y) for x in (-2.5, -1.0, 0.5, 2.0) for y in (-1.5, 0.0, 1.5)]


def test_noise_error_map_corner_weakness_and_the_flags_remove_it() -> None:
    noise = AngularNoise()  # 0.5 deg on every bearing and elevation
    rng = np.random.default_rng(7)
    corner, mid = _corner_points(), _mid_points()
    arcs = LocalizerConfig(use_flags=False)
    flags = LocalizerConfig(use_flags=True)
    arc_c = vision_error(F, corner, noise, arcs, draws=12, rng=rng)
    arc_m = vision_error(F, mid, noise, arcs, draws=12, rng=rng)
    flag_c = vision_error(F, corner, noise, flags, draws=12, rng=rng)
    flag_m = vision_error(F, mid, noise, flags, draws=12, rng=rng)

    def rms(e: np.ndarray) -> float:
        return float(np.sqrt(np.nanmean(e ** 2)))

    assert rms(arc_c.rms) > 3.0 * rms(arc_m.rms), "no corner weakness in the arcs"
    assert rms(flag_c.rms) < 0.5 * rms(arc_c.rms), "the flags did not remove the weakness"
    assert np.all(flag_c.flag_share > 0.99) and np.all(flag_c.no_fix == 0.0)
    assert rms(arc_m.rms) < 0.3 and rms(flag_m.rms) < 0.3, "mid-field errors are not small"
    assert np.all(flag_m.flag_share == 0.0), "flags used in mid-field"


# -- flags (5.3) ------------------------------------------------------------------------------
def test_eq38_flag_position() -> None:
    flag = (6.25, 4.25)
    # robot 1 m below the flag, facing +x: the flag is seen at bearing +90 deg
    p = flag_position(flag, math.pi / 2, 1.0, 0.0)
    assert p == pytest.approx((6.25, 3.25))
    th = 2.0
    pose = (5.0, 3.0, th)
    b = bearing_to(pose, flag)
    assert flag_position(flag, b, math.dist(pose[:2], flag), th) == pytest.approx(pose[:2])


def test_quadrant_from_goals_and_memory() -> None:
    for x, y in ((5.0, 3.0), (-5.0, 3.0), (5.0, -3.0), (-5.5, -3.5)):
        s = sightings_at((x, y, 1.0), F)
        wrong_memory = (-x, -y, 1.0 + 0.05)  # the goals decide, the heading from memory
        assert quadrant(s, wrong_memory, F) == (int(np.sign(x)), int(np.sign(y)))
    # without the goals the memory decides
    assert quadrant(Sightings(), (-4.0, 2.0, 0.0), F) == (-1, 1)
    assert flag_of_quadrant((1, -1), F).name == "FRONT_RIGHT"
    assert nearest_flag_distance(6.25, 4.25, F) == 0.0


def test_flag_fix_noise_free_and_unnamed_flag() -> None:
    pose = (5.2, -3.3, -2.5)
    s = sightings_at(pose, F)
    out = flag_fix(s, (5.0, -3.0, -2.4), F, sigma_bearing=1e-3)
    assert isinstance(out, Fix) and out.method == "flag" and out.detail == "FRONT_RIGHT"
    assert math.dist(out.pose[:2], pose[:2]) < 1e-9
    assert abs(wrap_angle(out.theta - pose[2])) < 1e-9  # heading refined from the goals
    unnamed = Sightings(s.goals, tuple(dataclasses.replace(f, name=None) for f in s.flags))
    out = flag_fix(unnamed, (5.0, -3.0, -2.4), F, sigma_bearing=1e-3)
    assert isinstance(out, Fix) and math.dist(out.pose[:2], pose[:2]) < 1e-9
    # only the bands' end known: a flag of the other end is not taken for the quadrant's
    ends = Sightings(s.goals, tuple(dataclasses.replace(
        f, name=None, end="BACK" if f.name and f.name.startswith("FRONT") else "FRONT")
        for f in s.flags))
    assert isinstance(flag_fix(ends, (5.0, -3.0, -2.4), F, sigma_bearing=1e-3), NoFix)
    right_end = Sightings(s.goals, tuple(dataclasses.replace(
        f, name=None, end=(f.name or "").split("_")[0]) for f in s.flags))
    out = flag_fix(right_end, (5.0, -3.0, -2.4), F, sigma_bearing=1e-3)
    assert isinstance(out, Fix) and math.dist(out.pose[:2], pose[:2]) < 1e-9
    # no distance: no fix; a distance that puts the robot off the carpet: garbage
    nod = Sightings(s.goals, tuple(dataclasses.replace(f, distance=None) for f in s.flags))
    assert isinstance(flag_fix(nod, pose, F, sigma_bearing=1e-3), NoFix)
    far = Sightings(s.goals, tuple(dataclasses.replace(f, distance=30.0) for f in s.flags))
    bad = flag_fix(far, pose, F, sigma_bearing=1e-3)
    assert isinstance(bad, NoFix) and bad.garbage


def test_a_flag_where_none_can_be_is_screened_out() -> None:
    pose = (4.5, 3.0, 0.5)
    s = sightings_at(pose, F)
    real = next(f for f in s.flags if f.name == "FRONT_LEFT")
    assert flag_possible(real, pose[2], F)
    ghost = FlagSighting(None, 0.3, 25.0)
    assert not flag_possible(ghost, pose[2], F)
    loc = VisionLocalizer(F)
    kept, refused = loc.screen(Sightings(s.goals, (real, ghost)), pose)
    assert kept.flags == (real,) and len(refused) == 1 and "no corner flag" in refused[0]
    bad_goal = dataclasses.replace(s.goals[0], centre=wrap_angle(s.goals[0].left + 1.0))
    assert check_goal(bad_goal) is not None
    kept, refused = loc.screen(Sightings((bad_goal, s.goals[1])), pose)
    assert len(kept.goals) == 1 and "centre" in refused[0]


# -- hysteresis (Fig. 13) ---------------------------------------------------------------------
def test_hysteresis_switches_once_each_way_and_ignores_jitter_in_the_strip() -> None:
    h = Hysteresis(inner=2.0, outer=2.5)
    path = np.concatenate([np.linspace(4.0, 1.0, 61), np.linspace(1.0, 4.0, 61)])
    states = [h.update(float(d)) for d in path]
    assert h.switches == 2
    first_on = states.index(True)
    assert path[first_on] < 2.0 and path[first_on - 1] >= 2.0
    last_on = len(states) - 1 - states[::-1].index(True)
    assert path[last_on + 1] > 2.5 and path[last_on] <= 2.5
    # jitter inside the strip never flips, from either state
    rng = np.random.default_rng(1)
    for start in (1.0, 3.0):
        h = Hysteresis(inner=2.0, outer=2.5)
        h.update(start)
        before, n = h.active, h.switches
        for d in rng.uniform(2.01, 2.49, 200):
            assert h.update(float(d)) == before
        assert h.switches == n
    assert Hysteresis(2.0, 2.5).update(math.nan) is False
    with pytest.raises(ValueError, match="inner"):
        Hysteresis(2.5, 2.0)


def test_the_localizer_ring_changes_method_once_in_and_once_out() -> None:
    loc = VisionLocalizer(F, LocalizerConfig(flag_inner=3.0, flag_outer=3.5))
    methods = []
    flag = (6.25, 4.25)
    for d in [*np.linspace(5.0, 1.0, 41), *np.linspace(1.0, 5.0, 41)]:
        pose = (flag[0] - d / math.sqrt(2), flag[1] - d / math.sqrt(2), 0.3)
        out = loc.fix(sightings_at(pose, F), pose)
        assert isinstance(out, Fix)
        methods.append(out.method)
    changes = sum(a != b for a, b in itertools.pairwise(methods))
    assert changes == 2 and methods[0] == methods[-1] == "arcs" and "flag" in methods


# -- fusion (5.5) -----------------------------------------------------------------------------
def test_eq41_weights_exactly_and_odometry_restarts_from_the_fused_pose() -> None:
    f = WeightedFusion((1.0, 2.0, 0.5))
    assert f.update(_fix(3.0, -2.0, 0.7))
    assert f.pose == pytest.approx((0.9 * 1.0 + 0.1 * 3.0, 0.9 * 2.0 + 0.1 * -2.0,
                                    0.9 * 0.5 + 0.1 * 0.7))
    fused = f.pose
    f.predict((1.0, 0.0, 0.0), 0.01)  # step 4: the next odometry starts at the fused pose
    assert f.pose == pytest.approx((fused[0] + math.cos(fused[2]), fused[1] + math.sin(fused[2]),
                                    fused[2]))
    # heading across +-pi: the shorter way round
    g = WeightedFusion((0.0, 0.0, 3.1))
    g.update(_fix(0.0, 0.0, -3.1))
    assert g.pose[2] == pytest.approx(wrap_angle(3.1 + 0.1 * wrap_angle(-3.1 - 3.1)))
    assert abs(g.pose[2]) > 3.1


def test_odometry_increments_turn_with_the_field_heading() -> None:
    before, after = (1.0, 2.0, 0.3), (1.5, 2.2, 0.5)
    inc = odometry_increment(before, after)
    assert apply_increment(before, inc) == pytest.approx(after)
    # the same motion from a field pose whose heading differs by 90 deg
    moved = apply_increment((0.0, 0.0, 0.3 + math.pi / 2), inc)
    d = (after[0] - before[0], after[1] - before[1])
    assert moved[:2] == pytest.approx((-d[1], d[0]))
    assert moved[2] == pytest.approx(0.5 + math.pi / 2)


def test_ekf_converges_from_a_wrong_start() -> None:
    rng = np.random.default_rng(2)
    truth = (2.0, -1.0, 1.0)
    f = EkfFusion((0.5, 0.5, 0.5), initial_sigma_xy=2.0, initial_sigma_theta=1.0)
    for _ in range(60):
        f.predict((0.0, 0.0, 0.0), 1 / 30)
        z = (truth[0] + rng.normal(0, 0.05), truth[1] + rng.normal(0, 0.05),
             truth[2] + rng.normal(0, 0.02))
        f.update(_fix(*z))
    assert math.dist(f.pose[:2], truth[:2]) < 0.05
    assert abs(wrap_angle(f.pose[2] - truth[2])) < 0.03
    assert f.rejected == 0
    assert f.covariance[0, 0] < 0.01


def test_ekf_rejects_and_counts_an_outlier() -> None:
    f = EkfFusion((1.0, 1.0, 0.0), initial_sigma_xy=0.05, initial_sigma_theta=0.02)
    for _ in range(10):
        f.predict((0.0, 0.0, 0.0), 1 / 30)
        assert f.update(_fix(1.0, 1.0, 0.0))
    before = f.pose
    assert not f.update(_fix(4.0, -2.0, 0.0))
    assert f.rejected == 1 and f.last_distance > f.gate
    assert f.pose == before
    # a lost filter restarts from the fixes after reset_after refusals in a row
    g = EkfFusion((1.0, 1.0, 0.0), initial_sigma_xy=0.01, initial_sigma_theta=0.01,
                  reset_after=5)
    for _ in range(5):
        g.update(_fix(4.0, -2.0, 0.0))
    assert g.resets == 1 and g.pose == pytest.approx((4.0, -2.0, 0.0))


def test_ekf_heading_stays_continuous_across_pi() -> None:
    rng = np.random.default_rng(4)
    f = EkfFusion((0.0, 0.0, 2.8), initial_sigma_theta=0.05)
    truth = 2.8
    last = f.pose[2]
    for k in range(150):  # turn at 3 rad/s for 1.5 s, through +pi into -pi
        truth = wrap_angle(truth + 0.03)
        f.predict((0.0, 0.0, 0.03 + rng.normal(0, 0.002)), 0.01)
        # a fix's heading may come in any turn: 2 pi apart on alternate fixes
        f.update(_fix(0.0, 0.0, truth + rng.normal(0, 0.01) + (2 * math.pi if k % 2 else 0.0)))
        th = f.pose[2]
        assert -math.pi <= th < math.pi
        assert abs(wrap_angle(th - last)) < 0.1, "a jump in the heading"
        assert abs(wrap_angle(th - truth)) < 0.05
        last = th
    assert f.rejected == 0


class _FilterpyPoseEkf:
    """The EKF as it was written on filterpy's ``ExtendedKalmanFilter`` (the reference that
    :class:`EkfFusion`, which writes the same steps out, must match to rounding)."""

    def __init__(self, pose: tuple[float, float, float], sigma_xy: float, sigma_theta: float,
                 gate: float, reset_after: int) -> None:
        from filterpy.kalman import ExtendedKalmanFilter

        class Ekf(ExtendedKalmanFilter):
            x: np.ndarray

            def predict_x(self, u: np.ndarray | int = 0) -> None:
                if isinstance(u, np.ndarray):
                    x = apply_increment((float(self.x[0, 0]), float(self.x[1, 0]),
                                         float(self.x[2, 0])), (float(u[0]), float(u[1]),
                                                                float(u[2])))
                    self.x = np.array([[x[0]], [x[1]], [x[2]]])

        self.ekf = Ekf(dim_x=3, dim_z=3)
        self.ekf.x = np.array([[pose[0]], [pose[1]], [wrap_angle(pose[2])]])
        self.ekf.P = np.diag([sigma_xy ** 2, sigma_xy ** 2, sigma_theta ** 2])
        self.gate, self.reset_after, self.in_a_row = gate, reset_after, 0
        self.motion, self.noise = MotionNoise(), AwgnNoise()

    @staticmethod
    def residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        y = a - b
        y[2, 0] = wrap_angle(float(y[2, 0]))
        return y

    def predict(self, inc: tuple[float, float, float], dt: float) -> None:
        th = float(self.ekf.x[2, 0])
        c, s = math.cos(th), math.sin(th)
        F = np.eye(3)
        F[0, 2] = -s * inc[0] - c * inc[1]
        F[1, 2] = c * inc[0] - s * inc[1]
        self.ekf.F, self.ekf.Q = F, self.motion.covariance(inc, dt)
        self.ekf.predict(u=np.array(inc, dtype=float))

    def update(self, fix: Fix) -> bool:
        z = np.array([[fix.x], [fix.y], [fix.theta]])
        R = self.noise.covariance() + fix.covariance
        y = self.residual(z, self.ekf.x)
        d2 = float((y.T @ np.linalg.solve(self.ekf.P + R, y))[0, 0])
        if not math.sqrt(max(0.0, d2)) <= self.gate:
            self.in_a_row += 1
            if self.reset_after > 0 and self.in_a_row >= self.reset_after:
                self.ekf.x, self.ekf.P, self.in_a_row = z.copy(), R.copy(), 0
            return False
        self.in_a_row = 0
        self.ekf.update(z, HJacobian=lambda _x: np.eye(3), Hx=lambda x: x, R=R,
                        residual=self.residual)
        self.ekf.x[2, 0] = wrap_angle(float(self.ekf.x[2, 0]))
        self.ekf.P = 0.5 * (self.ekf.P + self.ekf.P.T)
        return True


def test_ekf_matches_filterpys_extended_kalman_filter() -> None:
    """EkfFusion writes filterpy's steps out with the same numpy calls (numpy's inverse where
    filterpy takes scipy's): the same poses and covariances to rounding (1e-12 relative; a
    wrong step is off by far more), the same fixes accepted, gated and restarting the
    filter."""
    rng = np.random.default_rng(11)
    gated = 0
    for run in range(6):
        pose = (float(rng.uniform(-4, 4)), float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)))
        sigma_xy, sigma_th = [(0.01, 0.01), (0.1, 0.05), (1.0, 0.5)][run % 3]
        reset_after = (0, 3, 30)[run % 3]
        ours = EkfFusion(pose, initial_sigma_xy=sigma_xy, initial_sigma_theta=sigma_th,
                         gate=4.0, reset_after=reset_after)
        ref = _FilterpyPoseEkf(pose, sigma_xy, sigma_th, 4.0, reset_after)
        for k in range(150):
            inc = (float(rng.normal(0, 0.01)), float(rng.normal(0, 0.01)),
                   float(rng.normal(0, 0.03)))
            dt = (0.01, 0.0, 0.02)[k % 3]
            ours.predict(inc, dt)
            ref.predict(inc, dt)
            if k % 3 == 0:
                x, y, th = ours.pose
                off = 2.0 if rng.random() < 0.15 else 0.05  # some beyond the gate
                cov = np.diag(rng.uniform(1e-5, 1e-2, 3))
                cov[0, 1] = cov[1, 0] = float(rng.uniform(-1e-6, 1e-6))
                fix = _fix(x + rng.normal(0, off), y + rng.normal(0, 0.05),
                           wrap_angle(th + rng.normal(0, 0.05)), cov)
                accepted = ours.update(fix)
                assert accepted == ref.update(fix)
                gated += not accepted
            e = ref.ekf.x
            np.testing.assert_allclose(ours.pose, (float(e[0, 0]), float(e[1, 0]),
                                                   float(e[2, 0])), rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(ours.covariance, np.asarray(ref.ekf.P, dtype=float),
                                       rtol=1e-12, atol=1e-18)
    assert gated > 5  # the gate and the restarts were taken too


def test_make_fusion_refuses_an_unknown_method() -> None:
    assert isinstance(make_fusion("eq41", (0.0, 0.0, 0.0)), WeightedFusion)
    assert isinstance(make_fusion("ekf", (0.0, 0.0, 0.0)), EkfFusion)
    with pytest.raises(ValueError, match="eq41, ekf"):
        make_fusion("particles", (0.0, 0.0, 0.0))


# -- noise model (eq. 42-43) ------------------------------------------------------------------
def test_awgn_eq42_43() -> None:
    n = AwgnNoise(0.1, 0.2)
    assert n.density(0.0, 0.0) == pytest.approx(1.0 / (2 * math.pi * 0.1 * 0.2))
    xs = np.linspace(-1.0, 1.0, 401)
    dx = xs[1] - xs[0]
    total = sum(n.density(float(x), float(y)) for x in xs for y in xs) * dx * dx
    assert total == pytest.approx(1.0, abs=1e-3)
    assert n.likelihood(1.1, 2.0, 1.0, 2.0) == pytest.approx(n.density(0.1, 0.0))
    rng = np.random.default_rng(0)
    samples = np.array([n.sample(rng, 1.0, 2.0) for _ in range(4000)])
    assert samples.std(axis=0) == pytest.approx([0.1, 0.2], rel=0.05)
    assert n.covariance()[1, 1] == pytest.approx(0.04)
    with pytest.raises(ValueError, match="sigma_x"):
        AwgnNoise(0.0, 0.1)


def test_angular_noise_relabels_posts_and_models_distance() -> None:
    noise = AngularNoise(math.radians(5.0), math.radians(0.5))
    rng = np.random.default_rng(0)
    s = sightings_at((5.99, 3.0, 0.0), F)  # the blue posts nearly in line: labels swap often
    for _ in range(50):
        for g in noise.apply(s, rng).goals:
            assert 0.0 < wrap_angle(g.left - g.right) < math.pi
    d = 2.0
    assert noise.distance_sigma(d) == pytest.approx((0.65 ** 2 + d * d) / 0.65 * math.radians(0.5))


def test_corner_flags_follow_the_geometry_asked_about() -> None:
    from omni_localization.flags import corner_flags

    small, big = FieldGeometry(), FieldGeometry(length=14.0, width=9.0)
    assert corner_flags(small) == small.flags()
    assert corner_flags(big) == big.flags() != small.flags()
    assert corner_flags(small) == small.flags()
    assert nearest_flag_distance(0.0, 0.0, big) > nearest_flag_distance(0.0, 0.0, small)
