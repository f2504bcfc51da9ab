"""Core tests of the mirror model (omni_vision.mirror, eq. 31-32) and the omni-camera renderer
(sim_bridge.camera): geometry against hand-derived values, rendered images against the geometry."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_kinematics.geometry import wrap_angle
from omni_runtime.field import FieldGeometry
from omni_vision.mirror import EQ32_A_MM, EQ32_B_MM, EQ32_C_MM, MirrorModel
from sim_bridge.camera import (
    MARKER_GAP,
    MARKER_HEIGHT,
    OmniCameraRenderer,
    Palette,
    RobotDisc,
)

DEG = math.pi / 180.0
M = MirrorModel()
F = FieldGeometry()
PAL = Palette()
R = OmniCameraRenderer(F, M)
VV, UU = np.mgrid[0:M.height, 0:M.width]
bear_px = M.pixel_to_bearing_array(UU, VV)
rad_px = M.pixel_radius_array(UU, VV)

bearings = st.floats(-math.pi, math.pi, exclude_max=True, allow_nan=False)


# ---- helpers ---------------------------------------------------------------------------------
def mask_of(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    """Pixels within ``tol`` grey levels of ``rgb`` in every channel."""
    return np.all(np.abs(img.astype(np.int16) - np.array(rgb)) <= tol, axis=2)


def rel(b: np.ndarray, ref: float) -> np.ndarray:
    """Bearings relative to ``ref``, in (-pi, pi]."""
    return np.angle(np.exp(1j * (b - ref)))


def relative(pose: tuple[float, float, float], x: float, y: float) -> tuple[float, float]:
    """Bearing (base_link) and ground distance of field point (x, y) from ``pose``."""
    dx, dy = x - pose[0], y - pose[1]
    return wrap_angle(math.atan2(dy, dx) - pose[2]), math.hypot(dx, dy)


def largest_component(mask: np.ndarray) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    assert n > 1, "no pixels of the colour"
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == best


def predicted_goal_extent(pose: tuple[float, float, float],
                          goal: str) -> tuple[float, float, float]:
    """(reference bearing, right edge, left edge): edges relative to the reference, from the
    tangents to the two posts (the goal's outermost coloured parts)."""
    ref, _ = relative(pose, *F.goal_centre(goal))
    edges = []
    for x, y in F.goal_posts(goal):
        b, d = relative(pose, x, y)
        half = math.asin(F.post_radius / d)
        edges += [wrap_angle(b - ref) - half, wrap_angle(b - ref) + half]
    return ref, min(edges), max(edges)


def flag_windows(pose: tuple[float, float, float], ref: float) -> list[tuple[float, float]]:
    """Bearing intervals (relative to ``ref``) of the corner flags, widened by 1 deg."""
    out = []
    for flag in F.flags():
        b, d = relative(pose, flag.x, flag.y)
        half = math.asin(F.flag_radius / d) + DEG
        out.append((wrap_angle(b - ref) - half, wrap_angle(b - ref) + half))
    return out


def measured_goal_extent(img: np.ndarray, goal: str, ref: float, right: float, left: float,
                         pose: tuple[float, float, float]) -> tuple[float, float]:
    """Bearing extent (relative to ``ref``) of the goal-coloured pixels within 4 deg of the
    predicted extent, leaving out the corner flags (same colours). A goal drawn more than 1 deg
    off still fails the 1 deg check: its extent is clipped at 4 deg or is empty."""
    b = rel(bear_px, ref)
    sel = mask_of(img, getattr(PAL, goal)) & (b > right - 4 * DEG) & (b < left + 4 * DEG)
    for lo, hi in flag_windows(pose, ref):
        sel &= (b < lo) | (b > hi)
    assert sel.sum() > 10, "no goal pixels near the predicted bearings"
    return float(b[sel].min()), float(b[sel].max())


def flag_beside_goal(pose: tuple[float, float, float], goal: str) -> bool:
    """True when a corner flag is within 3 deg of the goal's extent (its colours would merge)."""
    ref, right, left = predicted_goal_extent(pose, goal)
    return any(hi > right - 3 * DEG and lo < left + 3 * DEG for lo, hi in flag_windows(pose, ref))


# ---- mirror model: eq. 32 ----------------------------------------------------------------------
def test_eq32_hyperbola_constants() -> None:
    assert math.isclose(EQ32_A_MM, math.sqrt(1135.7 * 6.25))
    assert math.isclose(EQ32_B_MM, math.sqrt(233.3 * 6.25))
    assert abs(EQ32_C_MM - 92.50) < 0.01
    assert M.camera_below_focus == pytest.approx(0.185, abs=1e-4)


@pytest.mark.parametrize("deg", [-89.0, -75.0, -30.0, 0.0, 10.0, 40.0])
def test_mirror_point_lies_on_eq32_along_the_ray(deg: float) -> None:
    e = deg * DEG
    x, z = MirrorModel.mirror_point(e)
    xm, ym = x * 1000.0, z * 1000.0 + EQ32_C_MM  # mirror coordinates, mm, origin at the centre
    assert xm ** 2 / 233.3 - ym ** 2 / 1135.7 == pytest.approx(-6.25, rel=1e-9)  # eq. 32
    assert math.atan2(z, x) == pytest.approx(e, abs=1e-12)
    # reflection law: the normal bisects the rays to F1 and to F2
    nx, ny = -2.0 * xm / EQ32_B_MM ** 2, 2.0 * ym / EQ32_A_MM ** 2
    n = np.array([nx, ny]) / math.hypot(nx, ny)
    to_f1 = np.array([-xm, EQ32_C_MM - ym])
    to_f2 = np.array([-xm, -EQ32_C_MM - ym])
    d1, d2 = to_f1 / np.linalg.norm(to_f1), to_f2 / np.linalg.norm(to_f2)
    assert abs(float(d1 @ n)) == pytest.approx(abs(float(d2 @ n)), abs=1e-9)


def test_mirror_rim_and_camera_angle_of_the_defaults() -> None:
    rim, _ = MirrorModel.mirror_point(M.max_elevation)
    assert rim == pytest.approx(0.0211, abs=2e-4)  # a 42 mm mirror
    assert MirrorModel.camera_angle(M.max_elevation) == pytest.approx(6.37 * DEG, abs=0.02 * DEG)
    with pytest.raises(ValueError, match="asymptote"):
        MirrorModel.mirror_point(math.atan(EQ32_A_MM / EQ32_B_MM))


def test_linear_map_against_the_exact_mirror() -> None:
    """The chapter's linear map vs the exact eq. 32 projection: equal at the ends, within 15 px
    in between (documented departure)."""
    assert M.exact_radius(M.max_elevation) == pytest.approx(M.rho_max)
    assert M.exact_radius(-math.pi / 2) == pytest.approx(0.0, abs=1e-9)
    es = np.linspace(M.min_elevation, M.max_elevation, 50)
    exact = np.array([M.exact_radius(float(e)) for e in es])
    linear = M.elevation_to_radius_array(es)
    assert np.all(np.diff(exact) > 0)
    gap = linear - exact
    assert 10.0 < gap.max() < 15.0
    assert gap.min() > -1e-9


# ---- mirror model: the linear map and conventions ---------------------------------------------
def test_default_parameters() -> None:
    assert (M.width, M.height) == (240, 240)
    assert (M.u0, M.v0) == (119.5, 119.5)
    assert M.rho_max == pytest.approx(117.5)
    assert M.elevation_to_radius(-math.pi / 2) == pytest.approx(0.0, abs=1e-9)  # the vertex
    assert M.rho_min == pytest.approx(117.5 * 15.0 / 100.0)
    assert M.k * DEG == pytest.approx(1.175)
    assert M.elevation_to_radius(M.min_elevation) == pytest.approx(M.rho_min)
    assert M.elevation_to_radius(M.max_elevation) == pytest.approx(M.rho_max)
    # the chapter's 3.5 m disc: the ground within 1.75 m
    assert M.ground_distance_to_radius(1.75) == pytest.approx(81.8, abs=0.1)


def test_bearing_and_pixel_conventions() -> None:
    u, v = M.project(0.0, 2.0, 0.0)  # straight ahead: right of the centre
    assert u > M.u0 and v == pytest.approx(M.v0)
    u, v = M.project(math.pi / 2, 2.0, 0.0)  # the robot's left: up
    assert v < M.v0 and u == pytest.approx(M.u0)
    assert M.pixel_to_bearing(M.u0 - 10.0, M.v0) == -math.pi  # [-pi, pi)
    assert M.pixel_to_bearing_array(np.array([M.u0 - 10.0]), np.array([M.v0]))[0] == -math.pi
    assert M.pixel_to_bearing(M.u0, M.v0 + 5.0) == pytest.approx(-math.pi / 2)
    assert M.elevation(2.0, M.focus_height) == 0.0
    assert M.elevation(1.0, 0.0) == pytest.approx(-math.atan(0.65))
    # elevation grows with the radius
    assert M.project(0.0, 5.0, 0.0)[0] > M.project(0.0, 1.0, 0.0)[0]


@given(bearings, st.floats(0.2, 15.0), st.floats(0.0, 1.2))
def test_project_and_back(bearing: float, distance: float, height: float) -> None:
    u, v = M.project(bearing, distance, height)
    assert M.pixel_to_bearing(u, v) == pytest.approx(bearing, abs=1e-9) or \
        abs(abs(M.pixel_to_bearing(u, v) - bearing) - 2 * math.pi) < 1e-9
    assert M.pixel_to_elevation(u, v) == pytest.approx(M.elevation(distance, height), abs=1e-9)
    assert M.radius_to_elevation(M.elevation_to_radius(0.3)) == pytest.approx(0.3)
    ug, vg = M.project(bearing, distance, 0.0)
    assert M.pixel_to_ground_distance(ug, vg) == pytest.approx(distance, rel=1e-9)


def test_ground_distance_at_the_horizon_and_centre() -> None:
    r0 = M.elevation_to_radius(0.0)
    assert M.pixel_to_ground_distance(M.u0 + r0, M.v0) == math.inf
    assert M.pixel_to_ground_distance(M.u0 + r0 + 5.0, M.v0) == math.inf
    assert M.pixel_to_ground_distance(M.u0, M.v0) == pytest.approx(0.0, abs=1e-9)
    d = M.pixel_to_ground_distance_array(np.array([M.u0, M.u0 + r0, M.u0 + 60.0]),
                                         np.array([M.v0] * 3))
    assert d[0] == pytest.approx(0.0, abs=1e-9) and d[1] == np.inf
    assert d[2] == pytest.approx(M.pixel_to_ground_distance(M.u0 + 60.0, M.v0))


def test_visible() -> None:
    assert not M.visible(0.1, 0.0)  # under the robot: below min_elevation
    assert M.visible(0.3, 0.0)
    assert M.visible(13.0, F.goal_height)  # a goal top across the field
    assert M.visible(15.2, F.flag_height)  # the farthest flag top
    assert not M.visible(2.0, 3.0)  # above max_elevation
    assert not M.visible(-1.0, 0.0)
    assert not M.visible(math.nan, 0.0)
    got = M.visible_array(np.array([0.1, 0.3, 13.0, 2.0, -1.0, np.nan]),
                          np.array([0.0, 0.0, 1.0, 3.0, 0.0, 0.0]))
    assert got.tolist() == [False, True, True, False, False, False]
    assert M.in_mirror(M.u0 + 50.0, M.v0) and not M.in_mirror(M.u0, M.v0)
    assert not M.in_mirror(0.0, 0.0)


def test_array_versions_match_scalars() -> None:
    rng = np.random.default_rng(3)
    b = rng.uniform(-math.pi, math.pi, 200)
    d = rng.uniform(0.2, 14.0, 200)
    h = rng.uniform(0.0, 1.1, 200)
    u, v = M.project_array(b, d, h)
    for i in range(0, 200, 7):
        us, vs = M.project(b[i], d[i], h[i])
        assert (u[i], v[i]) == (pytest.approx(us), pytest.approx(vs))
        assert M.pixel_to_bearing_array(u, v)[i] == pytest.approx(M.pixel_to_bearing(us, vs))
        assert M.pixel_to_elevation_array(u, v)[i] == pytest.approx(M.pixel_to_elevation(us, vs))
        assert M.pixel_to_ground_distance_array(u, v)[i] == pytest.approx(
            M.pixel_to_ground_distance(us, vs))
        assert bool(M.visible_array(d, h)[i]) == M.visible(d[i], h[i])
        assert bool(M.in_mirror_array(u, v)[i]) == M.in_mirror(us, vs)
    assert np.all(bear_px >= -math.pi) and np.all(bear_px < math.pi)


def test_derived_parameters_follow_the_image() -> None:
    m = MirrorModel(width=320, height=200)
    assert (m.u0, m.v0, m.rho_max) == (159.5, 99.5, 97.5)
    assert m.elevation_to_radius(-math.pi / 2) == pytest.approx(0.0, abs=1e-9)
    m = MirrorModel(r_min=10.0, r_max=100.0)
    assert m.elevation_to_radius(m.min_elevation) == pytest.approx(10.0)


@pytest.mark.parametrize("kwargs, name", [
    ({"width": 0}, "width"),
    ({"width": 240.0}, "width"),
    ({"height": True}, "height"),
    ({"focus_height": math.nan}, "focus_height"),
    ({"focus_height": -0.1}, "focus_height"),
    ({"min_elevation": -2.0}, "min_elevation"),
    ({"min_elevation": math.inf}, "min_elevation"),
    ({"max_elevation": 1.2}, "max_elevation"),
    ({"min_elevation": 0.2, "max_elevation": 0.1}, "min_elevation"),
    ({"cx": 500.0}, "cx"),
    ({"cy": math.nan}, "cy"),
    ({"r_max": -1.0}, "r_max"),
    ({"r_max": math.inf}, "r_max"),
    ({"r_min": 200.0}, "r_min"),
])
def test_mirror_validation_names_the_field(kwargs: dict[str, float], name: str) -> None:
    with pytest.raises(ValueError, match=f"MirrorModel.{name}"):
        MirrorModel(**kwargs)  # type: ignore[arg-type]


# ---- renderer: the scene where geometry predicts it -------------------------------------------
POSES = [
    (0.0, 0.0, 0.0),  # centre
    (4.6, 3.0, 0.7),  # near the blue end's left corner
    (-4.4, -3.2, -2.2),  # near the yellow end's right corner, turned
    (-1.5, 1.2, 2.6),  # rotated heading
    (2.0, -0.8, -1.3),
]


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("goal", ["yellow", "blue"])
def test_goals_appear_at_the_post_bearings(pose: tuple[float, float, float], goal: str) -> None:
    assert not flag_beside_goal(pose, goal)
    img = R.render(pose)
    ref, right, left = predicted_goal_extent(pose, goal)
    lo, hi = measured_goal_extent(img, goal, ref, right, left, pose)
    assert abs(lo - right) < 1.0 * DEG, (lo / DEG, right / DEG)
    assert abs(hi - left) < 1.0 * DEG, (hi / DEG, left / DEG)


@settings(max_examples=30, deadline=None)
@given(st.floats(-5.5, 5.5), st.floats(-3.8, 3.8), bearings)
def test_goal_bearings_anywhere_on_the_field(x: float, y: float, theta: float) -> None:
    pose = (x, y, theta)
    img = R.render(pose)
    for goal in ("yellow", "blue"):
        if flag_beside_goal(pose, goal):
            continue  # a flag of the same colour touches the goal in the image
        ref, right, left = predicted_goal_extent(pose, goal)
        lo, hi = measured_goal_extent(img, goal, ref, right, left, pose)
        assert abs(lo - right) < 1.0 * DEG and abs(hi - left) < 1.0 * DEG, (goal, lo, right,
                                                                               hi, left)


def test_blue_goal_right_of_centre_when_facing_it() -> None:
    img = R.render((0.0, 0.0, 0.0))
    blue = mask_of(img, PAL.blue)
    yellow = mask_of(img, PAL.yellow)
    goal = largest_component(blue)
    assert UU[goal].min() > M.u0 + 80
    assert UU[largest_component(yellow)].max() < M.u0 - 80


def test_a_robot_hides_the_part_of_the_goal_behind_it() -> None:
    pose = (0.0, 0.0, 0.0)
    robot = RobotDisc(-3.0, 0.0, team="magenta")
    clear = R.render(pose)
    hidden = R.render(pose, [robot])
    near = np.abs(rel(bear_px, math.pi)) < 3.0 * DEG
    # rows of the goal below the robot's top, and above it
    below = near & (rad_px > M.elevation_to_radius(M.elevation(6.0, 0.0)) + 2) \
        & (rad_px < M.elevation_to_radius(M.elevation(2.75, robot.height)) - 2)
    above = near & (rad_px > M.elevation_to_radius(M.elevation(2.75, robot.height)) + 2) \
        & (rad_px < M.elevation_to_radius(M.elevation(6.0, F.goal_height)) - 2)
    assert below.sum() > 15 and above.sum() > 10
    assert mask_of(clear, PAL.yellow)[below].all()
    assert not mask_of(hidden, PAL.yellow)[below].any()
    assert mask_of(hidden, PAL.yellow)[above].all()  # the goal's top is seen over the robot
    dark = mask_of(hidden, PAL.robot, tol=10)[below]
    band = mask_of(hidden, PAL.magenta, tol=10)[below]
    assert (dark | band).all() and band.any()
    # the posts are still seen on both sides of the robot
    yellow = mask_of(hidden, PAL.yellow) & (np.abs(rel(bear_px, math.pi)) < 15 * DEG)
    b = rel(bear_px[yellow], math.pi)
    _, right, left = predicted_goal_extent(pose, "yellow")
    assert abs(b.min() - right) < DEG and abs(b.max() - left) < DEG


def test_robot_disc_with_its_team_band() -> None:
    pose = (1.0, 2.0, -0.5)
    robot = RobotDisc(2.5, 0.5, team="cyan")
    img = R.render(pose, [robot])
    b, d = relative(pose, robot.x, robot.y)
    front = d - robot.radius
    z_band = robot.height - MARKER_GAP - MARKER_HEIGHT / 2
    u, v = M.project(b, front, z_band)
    assert mask_of(img, PAL.cyan, tol=5)[round(v), round(u)]
    u, v = M.project(b, front, robot.height / 2)
    assert mask_of(img, PAL.robot, tol=5)[round(v), round(u)]
    # its angular width: tangents to the disc
    body = largest_component(mask_of(img, PAL.robot, tol=5) | mask_of(img, PAL.cyan, tol=5))
    rb = rel(bear_px[body], b)
    half = math.asin(robot.radius / d)
    assert rb.min() == pytest.approx(-half, abs=DEG) and rb.max() == pytest.approx(half, abs=DEG)


@pytest.mark.parametrize("seam", [math.pi, math.pi - 0.05, -math.pi + 0.05])
def test_objects_across_the_bearing_seam_are_drawn_whole(seam: float) -> None:
    """Each object is drawn over a window of bearing rows; one behind the robot straddles the
    row wrap at -pi = pi: it must cover as many pixels as when seen off the seam."""
    pose = (0.5, -0.5, 0.3)
    ball = (pose[0] + 1.2 * math.cos(pose[2] + seam), pose[1] + 1.2 * math.sin(pose[2] + seam),
            0.11)
    robot = RobotDisc(pose[0] + 1.8 * math.cos(pose[2] + seam + 0.3),
                      pose[1] + 1.8 * math.sin(pose[2] + seam + 0.3), team="magenta")
    counts = []
    for turn in (0.0, 1.0):  # the camera turned by 1 rad: the objects off the seam
        img = R.render((pose[0], pose[1], pose[2] + turn), [robot], ball)
        counts.append([int(mask_of(img, colour, tol=5).sum())
                       for colour in (PAL.ball, PAL.magenta, PAL.robot)])
    for seen, turned in zip(*counts, strict=True):
        assert seen > 20
        assert seen == pytest.approx(turned, rel=0.1)


def test_the_rendering_robot_itself_is_skipped_and_its_body_masked() -> None:
    pose = (-2.0, 1.0, 0.4)
    assert np.array_equal(R.render(pose), R.render(pose, [RobotDisc(-2.0, 1.0)]))
    img = R.render(pose)
    centre = rad_px < M.rho_min - 1
    corners = rad_px > M.rho_max + 1
    assert mask_of(img, PAL.mask, tol=0)[centre].all()
    assert mask_of(img, PAL.mask, tol=0)[corners].all()


@pytest.mark.parametrize("pose, ball", [
    ((1.0, -0.5, 0.8), (2.5, 0.7, 0.11)),
    ((0.0, 0.0, 0.0), (0.6, 0.1, 0.11)),  # close to the robot
    ((-3.0, 2.0, -2.0), (1.5, 1.0, 0.11)),  # 4.6 m away
    ((2.0, 2.0, 3.0), (3.0, -0.5, 0.4)),  # in the air
])
def test_ball_at_its_bearing_and_radius(pose: tuple[float, float, float],
                                        ball: tuple[float, float, float]) -> None:
    img = R.render(pose, ball=ball)
    orange = mask_of(img, PAL.ball, tol=30)
    assert orange.sum() >= 3
    b, d = relative(pose, ball[0], ball[1])
    mb = math.atan2(np.sin(bear_px[orange]).mean(), np.cos(bear_px[orange]).mean())
    assert abs(wrap_angle(mb - b)) < 2.0 * DEG
    r_pred = M.elevation_to_radius(M.elevation(d, ball[2]))
    assert abs(float(rad_px[orange].mean()) - r_pred) < 2.0


def test_ball_hidden_behind_a_robot() -> None:
    pose = (0.0, 0.0, 0.0)
    ball = (3.0, 0.0, 0.11)
    img = R.render(pose, [RobotDisc(1.5, 0.0)], ball)
    assert not mask_of(img, PAL.ball, tol=30).any()
    img = R.render(pose, [RobotDisc(4.0, 0.0)], ball)  # behind the ball: no effect
    assert mask_of(img, PAL.ball, tol=30).sum() > 5


@pytest.mark.parametrize("pose, flag_name", [
    ((4.4, 2.6, -0.3), "FRONT_LEFT"),
    ((4.6, -2.8, 1.9), "FRONT_RIGHT"),
    ((-4.4, -2.6, 1.0), "BACK_RIGHT"),
    ((-4.8, 2.9, -2.5), "BACK_LEFT"),
])
def test_flags_near_corners_show_their_bands_in_order(pose: tuple[float, float, float],
                                                     flag_name: str) -> None:
    flag = next(f for f in F.flags() if f.name == flag_name)
    img = R.render(pose)
    b, d = relative(pose, flag.x, flag.y)
    front = d - F.flag_radius
    band = F.flag_height / 3.0
    for i, colour in enumerate(flag.bands):
        u, v = M.project(b, front, (i + 0.5) * band)
        assert mask_of(img, getattr(PAL, colour), tol=5)[round(v), round(u)], (i, colour)
    # walking out along the flag's bearing: the three bands, bottom to top, nothing between
    rs = np.arange(M.elevation_to_radius(M.elevation(front, 0.0)) + 1.5,
                   M.elevation_to_radius(M.elevation(front, F.flag_height)) - 1.5, 0.5)
    seq: list[str] = []
    for r in rs:
        px = img[round(M.v0 - r * math.sin(b)), round(M.u0 + r * math.cos(b))]
        name = "yellow" if mask_of(px[None, None], PAL.yellow, 5)[0, 0] else \
            "blue" if mask_of(px[None, None], PAL.blue, 5)[0, 0] else "other"
        if not seq or seq[-1] != name:
            seq.append(name)
    assert seq == list(flag.bands)


def _distance_to_lines(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Distance of field points to the nearest white line's centre (the line set of FieldGeometry:
    touch and goal lines, centre line and circle, penalty areas)."""
    hl, hw = F.half_length, F.half_width
    ax, ay = np.abs(x), np.abs(y)

    def seg(px: np.ndarray, py: np.ndarray, x0: float, y0: float, x1: float,
            y1: float) -> np.ndarray:
        ex, ey = x1 - x0, y1 - y0
        t = np.clip(((px - x0) * ex + (py - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        return np.hypot(px - x0 - t * ex, py - y0 - t * ey)

    pxd, pw = hl - F.penalty_area_depth, F.penalty_area_width / 2
    d = np.minimum.reduce([
        seg(ax, ay, 0.0, hw, hl, hw), seg(ax, ay, hl, 0.0, hl, hw), seg(ax, ay, 0.0, 0.0, 0.0, hw),
        np.abs(np.hypot(x, y) - F.centre_circle_radius),
        seg(ax, ay, pxd, 0.0, pxd, pw), seg(ax, ay, pxd, pw, hl, pw),
    ])
    return d


@pytest.mark.parametrize("pose", [(-1.5, 0.4, 0.3), (4.3, -2.0, -1.2), (0.5, 3.7, 1.0)])
def test_carpet_and_lines_where_predicted(pose: tuple[float, float, float]) -> None:
    img = R.render(pose)
    d = M.pixel_to_ground_distance_array(UU, VV)
    ok = M.in_mirror_array(UU, VV) & (d < 1.8)  # nearer than any post or flag
    d = np.where(ok, d, 0.0)
    b = bear_px + pose[2]
    x, y = pose[0] + d * np.cos(b), pose[1] + d * np.sin(b)
    dist = _distance_to_lines(x, y)
    # one pixel's ground footprint, radially, plus the texel size
    slack = 0.75 * (d ** 2 + M.focus_height ** 2) / M.focus_height / M.k + 0.02
    w = F.line_width / 2
    on_carpet = (np.abs(x) < F.half_length + F.margin - slack) \
        & (np.abs(y) < F.half_width + F.margin - slack)
    line = ok & (dist < w - slack) & on_carpet
    carpet = ok & (dist > w + slack) & on_carpet
    beyond = ok & ((np.abs(x) > F.half_length + F.margin + slack)
                   | (np.abs(y) > F.half_width + F.margin + slack))
    assert line.sum() > 30 and carpet.sum() > 1000, (line.sum(), carpet.sum())
    assert mask_of(img, PAL.line, tol=0)[line].all()
    assert mask_of(img, PAL.carpet, tol=0)[carpet].all()
    assert mask_of(img, PAL.outside, tol=0)[beyond].all()
    if pose[1] > 3.0:
        assert beyond.sum() > 100


def test_background_above_the_horizon() -> None:
    img = R.render((0.0, 0.0, 0.0))
    sky = (rad_px > M.elevation_to_radius(0.0) + 1) & (rad_px < M.rho_max - 1)
    free = sky & (np.abs(rel(bear_px, math.pi / 2)) < 20 * DEG)  # no object towards +y
    assert free.sum() > 100
    assert mask_of(img, PAL.background, tol=0)[free].all()


# ---- renderer: noise, determinism, options, validation ----------------------------------------
def test_noise_free_rendering_is_deterministic() -> None:
    args = ((1.0, -2.0, 0.3), [RobotDisc(2.0, -1.0, team="magenta")], (0.0, -1.0, 0.11))
    a = R.render(*args)
    b = OmniCameraRenderer(F, M).render(*args)
    assert a.dtype == np.uint8 and a.shape == (240, 240, 3)
    assert np.array_equal(a, b) and np.array_equal(a, R.render(*args))


def test_noise_changes_pixels_keeps_the_mean_and_is_seeded() -> None:
    pose = (1.0, -2.0, 0.3)
    clean = R.render(pose).astype(np.float64)
    noisy_r = OmniCameraRenderer(F, M, noise_std=4.0, seed=7)
    n1, n2 = noisy_r.render(pose), noisy_r.render(pose)
    diff = n1.astype(np.float64) - clean
    assert np.mean(diff != 0) > 0.8
    assert abs(diff.mean()) < 0.1
    assert diff.std() == pytest.approx(4.0, rel=0.05)
    assert not np.array_equal(n1, n2)  # a new draw per image
    again = OmniCameraRenderer(F, M, noise_std=4.0, seed=7)
    assert np.array_equal(again.render(pose), n1) and np.array_equal(again.render(pose), n2)
    other = OmniCameraRenderer(F, M, noise_std=4.0, seed=8)
    assert not np.array_equal(other.render(pose), n1)


def test_linear_interpolation_and_other_sizes() -> None:
    mirror = MirrorModel(width=320, height=320)
    r = OmniCameraRenderer(F, mirror, interpolation="linear", bearing_samples=1080)
    img = r.render((0.0, 0.0, 0.4))
    assert img.shape == (320, 320, 3)
    vv, uu = np.mgrid[0:320, 0:320]
    bear = mirror.pixel_to_bearing_array(uu, vv)
    ref, right, left = predicted_goal_extent((0.0, 0.0, 0.4), "blue")
    comp = mask_of(img, PAL.blue, tol=60) & (np.abs(rel(bear, ref)) < 20 * DEG)
    b = rel(bear[comp], ref)
    assert abs(b.min() - right) < DEG and abs(b.max() - left) < DEG


def test_custom_palette() -> None:
    pal = Palette(carpet=(10, 100, 10), ball=(250, 0, 250))
    img = OmniCameraRenderer(F, M, colours=pal).render((0.0, 0.0, 0.0), ball=(1.0, 0.0, 0.11))
    assert mask_of(img, (250, 0, 250), tol=0).sum() > 5
    assert mask_of(img, (10, 100, 10), tol=0).sum() > 10000


@pytest.mark.parametrize("kwargs, match", [
    ({"line": (300, 0, 0)}, "Palette.line"),
    ({"ball": (1, 2)}, "Palette.ball"),
    ({"robot": (1.0, 2, 3)}, "Palette.robot"),
])
def test_palette_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Palette(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("kwargs, match", [
    ({"team": "red"}, "RobotDisc.team"),
    ({"radius": 0.0}, "RobotDisc.radius"),
    ({"height": 0.1}, "RobotDisc.height"),
    ({"x": math.nan}, "RobotDisc.x"),
])
def test_robot_disc_validation(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"x": 0.0, "y": 0.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        RobotDisc(**args)  # type: ignore[arg-type]


def test_renderer_validation() -> None:
    with pytest.raises(ValueError, match="noise_std"):
        OmniCameraRenderer(F, M, noise_std=-1.0)
    with pytest.raises(ValueError, match="bearing_samples"):
        OmniCameraRenderer(F, M, bearing_samples=10)
    with pytest.raises(ValueError, match="interpolation"):
        OmniCameraRenderer(F, M, interpolation="cubic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="pose"):
        R.render((0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="pose"):
        R.render((0.0, 0.0))
    with pytest.raises(ValueError, match="ball"):
        R.render((0.0, 0.0, 0.0), ball=(1.0, 2.0))
    with pytest.raises(ValueError, match="RobotDisc"):
        R.render((0.0, 0.0, 0.0), [(1.0, 2.0)])  # type: ignore[list-item]
