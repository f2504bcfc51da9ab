"""Core tests of omni-vision (omni_vision.segmentation, omni_vision.detect): colour classes,
the polar grid, goal posts, flags, ball and robots on images rendered by sim_bridge.camera,
checked against the geometry of FieldGeometry and the poses."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from omni_kinematics.geometry import wrap_angle
from omni_runtime.field import FieldGeometry
from omni_vision.detect import (
    Detections,
    FlagDistanceMap,
    VisionConfig,
    VisionDetector,
    build_flag_distance_map,
)
from omni_vision.mirror import MirrorModel
from omni_vision.segmentation import (
    ColourClass,
    ColourTable,
    ColourThresholds,
    HsvBox,
    PixelOrder,
    PolarSampler,
    blobs_in_box,
    circular_runs,
)
from sim_bridge.camera import OmniCameraRenderer, Palette, RobotDisc

DEG = math.pi / 180.0
F = FieldGeometry()
M = MirrorModel()
PAL = Palette()
DETECTOR = VisionDetector(M)
CLEAN = OmniCameraRenderer(F, M)
NOISY = OmniCameraRenderer(F, M, noise_std=4.0, seed=11)
VV, UU = np.mgrid[0:M.height, 0:M.width]
BEAR_PX = M.pixel_to_bearing_array(UU, VV)

Pose = tuple[float, float, float]


# ---- geometry truth ----------------------------------------------------------------------------
def relative(pose: Pose, x: float, y: float) -> tuple[float, float]:
    """Bearing (base_link, wrapped) and ground distance of field point (x, y) from ``pose``."""
    dx, dy = x - pose[0], y - pose[1]
    return wrap_angle(math.atan2(dy, dx) - pose[2]), math.hypot(dx, dy)


def true_posts(pose: Pose, goal: str) -> tuple[float, float]:
    """(left, right) post-centre bearings: left is the larger one."""
    a, b = (relative(pose, x, y)[0] for x, y in F.goal_posts(goal))
    return (a, b) if wrap_angle(a - b) > 0.0 else (b, a)


def goal_interval(pose: Pose, goal: str) -> tuple[float, float]:
    """(middle, half width) of the goal's bearing interval, post tangents included."""
    left, right = true_posts(pose, goal)
    half = 0.5 * wrap_angle(left - right) + 1.0 * DEG
    return wrap_angle(right + 0.5 * wrap_angle(left - right)), half


def err(a: float, b: float) -> float:
    return abs(wrap_angle(a - b))


def clear_scene(pose: Pose, seed: int, robots: int = 3
                ) -> tuple[list[RobotDisc], tuple[float, ...]]:
    """A ball 1-5 m away and ``robots`` robots 1.2-4 m away, none in front of a goal, a flag,
    the ball or each other (at least 4 deg between their bearing intervals)."""
    rng = np.random.default_rng(seed)
    taken = [goal_interval(pose, g) for g in ("yellow", "blue")]
    for fl in F.flags():
        b, d = relative(pose, fl.x, fl.y)
        taken.append((b, math.asin(F.flag_radius / d) + 1.0 * DEG))

    def place(dmin: float, dmax: float, radius: float) -> tuple[float, float]:
        for _ in range(1000):
            b, d = rng.uniform(-math.pi, math.pi), rng.uniform(dmin, dmax)
            x = pose[0] + d * math.cos(b + pose[2])
            y = pose[1] + d * math.sin(b + pose[2])
            half = math.asin(radius / d)
            if abs(x) < F.half_length + 0.6 and abs(y) < F.half_width + 0.6 and all(
                    err(b, c) > h + half + 4.0 * DEG for c, h in taken):
                taken.append((b, half))
                return x, y
        raise AssertionError(f"no clear place around {pose}")

    bx, by = place(1.0, 5.0, F.ball_radius)
    discs = []
    for i in range(robots):
        x, y = place(1.2, 4.0, 0.25)
        discs.append(RobotDisc(x, y, team="cyan" if i % 2 == 0 else "magenta"))
    return discs, (bx, by, F.ball_radius)


# ---- colour classes and the polar grid --------------------------------------------------------
def test_the_palette_falls_into_its_classes() -> None:
    table = ColourTable()
    expected = {"carpet": {ColourClass.CARPET}, "line": {ColourClass.LINE},
                "yellow": {ColourClass.YELLOW}, "blue": {ColourClass.BLUE},
                "ball": {ColourClass.BALL}, "cyan": {ColourClass.CYAN},
                "magenta": {ColourClass.MAGENTA}, "robot": {ColourClass.DARK},
                "goal_outside": set(), "outside": set(), "background": set()}
    for name, classes in expected.items():
        assert table.classify_colour(getattr(PAL, name)) == classes, name


def test_classes_survive_the_pixel_noise() -> None:
    """Noise of 4 grey levels (12 sd of margin to the boxes' edges) leaves the classes alone."""
    rng = np.random.default_rng(0)
    table = ColourTable()
    for name in ("carpet", "yellow", "blue", "ball", "cyan", "magenta", "robot"):
        rgb = np.array(getattr(PAL, name))
        px = np.clip(rgb + rng.normal(0.0, 4.0, (1, 2000, 3)).round(), 0, 255).astype(np.uint8)
        bits = table.classify(px)
        want = next(iter(table.classify_colour(getattr(PAL, name))))
        assert (bits == want.bit).mean() > 0.999, name


def test_thresholds_from_parameters_and_refusals() -> None:
    t = ColourThresholds()
    assert ColourThresholds.from_mapping(t.to_mapping()) == t
    t2 = ColourThresholds.from_mapping({"ball.hue": [350.0, 40.0]})
    assert t2.ball.hue == (350.0, 40.0) and t2.yellow == t.yellow
    wrap = ColourTable(t2)
    assert ColourClass.BALL in wrap.classify_colour((250, 30, 40))  # red: inside the wrapped box
    with pytest.raises(ValueError, match=r"unknown keys \['ball.colour'\]"):
        ColourThresholds.from_mapping({"ball.colour": [0.0, 1.0]})
    with pytest.raises(ValueError, match=r"HsvBox\.saturation"):
        HsvBox(saturation=(0.8, 0.2))
    with pytest.raises(ValueError, match=r"HsvBox\.hue"):
        HsvBox(hue=(0.0, 400.0))
    with pytest.raises(ValueError, match=r"ColourThresholds\.yellow"):
        ColourThresholds.from_mapping({"yellow.value": [0.5]})


def test_polar_rows_are_bearings_and_columns_radii() -> None:
    s = PolarSampler(M)
    img = np.zeros((M.height, M.width, 3), np.uint8)
    for bearing, r in ((0.3, 60.0), (-2.0, 100.0), (3.0, 40.0)):
        u, v = M.u0 + r * math.cos(bearing), M.v0 - r * math.sin(bearing)
        img[round(v), round(u)] = (255, 255, 255)
        polar = s.unwarp(img)
        rows, cols = np.nonzero(polar[..., 0])
        assert rows.size > 0
        assert min(err(float(s.bearings[j]), bearing) for j in rows) < 0.6 * DEG
        assert min(abs(float(s.radii[k]) - r) for k in cols) < 1.0
        img[:] = 0
    assert s.radii[0] > M.rho_min and s.radii[-1] < M.rho_max  # never the mask
    with pytest.raises(ValueError, match="bearing_samples"):
        PolarSampler(M, bearing_samples=10)


def test_circular_runs_and_blobs_join_across_the_seam() -> None:
    assert circular_runs(np.array([1, 1, 0, 0, 1, 0, 1, 1], bool)) == [(4, 1), (6, 4)]
    assert circular_runs(np.ones(5, bool)) == [(0, 5)]
    assert circular_runs(np.zeros(5, bool)) == []
    mask = np.zeros((20, 10), np.uint8)
    mask[0:3, 4:6] = 1
    mask[17:20, 5:7] = 1  # touches row 0's region across the seam
    mask[8:10, 1:3] = 1
    found, _ = blobs_in_box(mask)
    assert len(found) == 2
    seam = found[0]
    assert (seam.row0, seam.nrows, seam.col0, seam.col1, seam.area) == (17, 6, 4, 6, 12)
    assert seam.rows(20).tolist() == [17, 18, 19, 0, 1, 2]
    assert blobs_in_box(np.zeros((5, 5), np.uint8))[0] == []


def test_blobs_label_in_the_bounding_box_as_on_the_whole_grid() -> None:
    """blobs_in_box labels only the mask's bounding box (widened to even rows and columns, for
    BBDT's 2 x 2 blocks): its labels must be those of labelling the whole grid, numbers
    included, and none outside the box."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        r, c = int(rng.integers(3, 50)), int(rng.integers(3, 40))
        mask = (rng.random((r, c)) < 0.03).astype(np.uint8)
        y0, x0 = int(rng.integers(0, r)), int(rng.integers(0, c))
        mask[y0:y0 + int(rng.integers(1, 9)), x0:x0 + int(rng.integers(1, 9))] = 1
        _, box = blobs_in_box(mask)
        _, whole = cv2.connectedComponentsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_BBDT)
        assert all(box.at(i, j) == whole[i, j] for i in range(r) for j in range(c))
        assert (box.window(whole) == box.labels).all()
        assert int((whole != 0).sum()) == int((box.labels != 0).sum())  # none outside it



def _runs_by_walking(flags: np.ndarray) -> list[tuple[int, int]]:
    """circular_runs by its definition: walk the ring from the first False, element by
    element (the runs in the order the walk meets them)."""
    n = flags.size
    if n == 0 or not flags.any():
        return []
    if flags.all():
        return [(0, n)]
    first_false = int(np.flatnonzero(~flags)[0])
    runs: list[tuple[int, int]] = []
    for step in range(1, n + 1):
        i = (first_false + step) % n
        if flags[i] and not flags[i - 1]:
            runs.append((i, 1))
        elif flags[i]:
            runs[-1] = (runs[-1][0], runs[-1][1] + 1)
    return runs


def test_circular_runs_match_a_walk_round_the_ring() -> None:
    """The runs read from the changes of the linear array (the run at the start moved to the
    end, joined with one reaching the end) are those of a walk from the first False."""
    rng = np.random.default_rng(5)
    for n in [*range(13)] * 40 + [720] * 40:
        for p in (0.1, 0.5, 0.9):
            flags = rng.random(n) < p
            assert circular_runs(flags) == _runs_by_walking(flags), flags.astype(int)


def test_blobs_in_box_of_an_empty_mask() -> None:
    empty, box = blobs_in_box(np.zeros((6, 6), np.uint8))
    assert empty == [] and box.at(2, 2) == 0

# ---- goals and ball at 20 poses: the MUST SHOW -------------------------------------------------
POSES: list[Pose] = [
    (0.0, 0.0, 0.0),  # the yellow goal straddles the bearing seam at pi
    (0.0, 0.0, 1.6),
    (2.5, 1.0, -0.6),
    (-2.0, -1.5, 2.4),
    (4.8, 3.3, 0.7),  # near the blue end's left corner
    (4.9, -3.2, -2.0),  # near the blue end's right corner
    (-4.7, 3.1, 2.9),  # near the yellow end's left corner
    (-4.8, -3.3, -1.1),  # near the yellow end's right corner
    (3.5, 0.2, 3.1),
    (-3.5, -0.3, -3.0),
    (1.0, 3.5, 1.2),  # on the touch line
    (-1.0, -3.6, -2.7),
    (5.0, 0.5, 1.8),  # 1 m from the blue goal
    (-5.0, -0.6, -0.4),  # 1 m from the yellow goal
    (0.5, -2.0, 0.3),
    (-0.5, 2.0, -1.9),
    (3.0, -2.5, 2.2),
    (-3.0, 2.5, -0.9),
    (2.0, 3.8, -3.1),
    (-2.2, -3.8, 0.05),
]


@pytest.mark.parametrize("noisy", [False, True], ids=["clean", "noise4"])
def test_posts_within_1deg_and_ball_within_2deg_at_20_poses(noisy: bool) -> None:
    renderer = NOISY if noisy else CLEAN
    worst_post, worst_ball = 0.0, 0.0
    for i, pose in enumerate(POSES):
        robots, ball = clear_scene(pose, seed=i)
        det = DETECTOR.detect(renderer.render(pose, robots, ball))
        for goal in ("yellow", "blue"):
            g = det.goal(goal)
            assert g is not None, (pose, goal)
            assert not g.occluded, (pose, goal, g.reasons)
            left, right = true_posts(pose, goal)
            e = max(err(g.left_bearing, left), err(g.right_bearing, right))
            assert e < 1.0 * DEG, (pose, goal, e / DEG)
            assert err(g.centre_bearing, relative(pose, *F.goal_centre(goal))[0]) < 2.0 * DEG
            worst_post = max(worst_post, e)
        assert len(det.balls) == 1, (pose, det.balls)
        b, _ = relative(pose, ball[0], ball[1])
        worst_ball = max(worst_ball, err(det.balls[0].bearing, b))
        assert err(det.balls[0].bearing, b) < 2.0 * DEG, (pose, det.balls[0].bearing, b)
        for rb in robots:
            rbear, _ = relative(pose, rb.x, rb.y)
            kind = f"robot_{rb.team}"
            assert any(o.kind == kind and err(o.bearing, rbear) < 2.0 * DEG
                       for o in det.objects), (pose, rb, det.objects)
    # the figures this test stands for (pytest -s shows them)
    print(f"worst post {worst_post / DEG:.2f} deg, worst ball {worst_ball / DEG:.2f} deg")


def test_bearings_follow_the_heading() -> None:
    """Turning the robot turns every bearing by the same angle, the other way."""
    base = DETECTOR.detect(CLEAN.render((1.0, -1.0, 0.0)))
    for th in (0.5, 2.0, -2.8):
        det = DETECTOR.detect(CLEAN.render((1.0, -1.0, th)))
        for g0 in base.goals:
            g = det.goal(g0.goal)
            assert g is not None
            assert err(g.left_bearing, g0.left_bearing - th) < 0.6 * DEG
            assert err(g.right_bearing, g0.right_bearing - th) < 0.6 * DEG


def test_rgb_and_bgr_images_give_the_same_detections() -> None:
    robots, ball = clear_scene(POSES[4], seed=4)
    img = NOISY.render(POSES[4], robots, ball)
    assert DETECTOR.detect(img) == DETECTOR.detect(np.ascontiguousarray(img[..., ::-1]), "bgr")


# ---- occlusion --------------------------------------------------------------------------------
def test_a_robot_in_front_of_a_post_marks_the_goal_occluded() -> None:
    pose = (0.0, 0.0, 0.0)
    clear = DETECTOR.detect(CLEAN.render(pose)).goal("blue")
    assert clear is not None and not clear.occluded and clear.confidence > 0.9
    # a robot on the line of sight to the left (+y) post, and one just beside the right post
    for robot in (RobotDisc(4.0, 0.7, team="magenta"), RobotDisc(4.0, -0.9, team="cyan"),
                  RobotDisc(3.0, -0.72, team="cyan")):
        det = DETECTOR.detect(CLEAN.render(pose, [robot]))
        g = det.goal("blue")
        assert g is not None and g.occluded, (robot, g)
        assert "robot" in g.reasons and g.confidence < 0.5 * clear.confidence
        other = det.goal("yellow")
        assert other is not None and not other.occluded


def test_a_robot_inside_the_goal_interval_clear_of_the_posts_leaves_the_goal_trusted() -> None:
    """Robots are lower than the mirror's focus: one in front of the goal's middle hides only
    its lower part, and both post edges stay where geometry puts them."""
    pose = (0.0, 0.0, 0.0)
    det = DETECTOR.detect(CLEAN.render(pose, [RobotDisc(3.5, 0.0, team="magenta")]))
    g = det.goal("blue")
    assert g is not None and not g.occluded, g
    left, right = true_posts(pose, "blue")
    assert err(g.left_bearing, left) < 1.0 * DEG and err(g.right_bearing, right) < 1.0 * DEG


def test_a_tall_occluder_cutting_the_goal_is_grown_over_and_marked() -> None:
    """Chapter 7.1: something taller than the goal cuts it in two; the region grows over the
    gap (both posts still where they are) and the goal is not trusted."""
    pose = (-1.0, 0.5, 0.4)
    tall = RobotDisc(2.5, 0.2, radius=0.3, height=1.9, team="cyan")
    det = DETECTOR.detect(NOISY.render(pose, [tall]))
    g = det.goal("blue")
    assert g is not None and g.occluded and "gap" in g.reasons, g
    left, right = true_posts(pose, "blue")
    assert err(g.left_bearing, left) < 1.0 * DEG and err(g.right_bearing, right) < 1.0 * DEG


def test_a_goal_with_a_broken_top_profile_is_occluded() -> None:
    """An occluder of an unknown colour (grey) hiding the middle of the crossbar."""
    pose = (0.0, 0.0, 0.0)
    img = CLEAN.render(pose)
    rad = M.pixel_radius_array(UU, VV)
    top = M.elevation_to_radius(M.elevation(6.0, F.goal_height))
    hide = (np.abs(BEAR_PX) < 3.0 * DEG) & (rad > top - 6.0) & (rad < top + 2.0)
    img[hide] = (128, 128, 128)
    g = DETECTOR.detect(img).goal("blue")
    assert g is not None and g.occluded and "top" in g.reasons, g


# ---- flags --------------------------------------------------------------------------------------
def calibration_images(renderer: OmniCameraRenderer, seed: int = 0,
                       with_bearing: bool = True) -> list[tuple[np.ndarray, float, float]]:
    """Images at known distances (0.6 .. 5 m) from the FRONT_LEFT flag, looking from the field,
    any heading: what a team would take on its own field."""
    rng = np.random.default_rng(seed)
    flag = F.flags()[0]
    out = []
    for d in np.arange(0.6, 5.01, 0.2):
        for _ in range(2):
            phi = rng.uniform(195.0, 255.0) * DEG
            pose = (flag.x + d * math.cos(phi), flag.y + d * math.sin(phi),
                    rng.uniform(-math.pi, math.pi))
            b, _ = relative(pose, flag.x, flag.y)
            out.append((renderer.render(pose), float(d), b))
    return out


@pytest.fixture(scope="module")
def flag_map() -> FlagDistanceMap:
    return build_flag_distance_map(DETECTOR, calibration_images(NOISY))


def corner_poses() -> list[tuple[Pose, str]]:
    """Two poses near each corner, 1.2-3.5 m from its flag, turned."""
    out = []
    for k, fl in enumerate(F.flags()):
        towards = math.atan2(-math.copysign(1.0, fl.y), -math.copysign(1.0, fl.x))
        for j, (d, off) in enumerate(((1.3, -0.3), (3.2, 0.35))):
            phi = towards + off
            out.append(((fl.x + d * math.cos(phi), fl.y + d * math.sin(phi),
                         wrap_angle(0.9 * k + 2.1 * j)), fl.name))
    return out


def test_flag_distance_map_from_calibration_images(flag_map: FlagDistanceMap) -> None:
    lo, hi = flag_map.radius_range
    assert lo < M.ground_distance_to_radius(1.0) < M.ground_distance_to_radius(4.0) < hi
    d = [flag_map(float(r)) or 0.0 for r in np.linspace(lo, hi, 20)]
    assert all(v > 0.0 for v in d)
    assert all(b > a for a, b in itertools.pairwise(d))
    assert flag_map(lo - 5.0) is None and flag_map(hi + 5.0) is None
    # without the bearings (the nearest flag is taken) the map is the same within 3 %
    plain = build_flag_distance_map(DETECTOR, [(im, dist) for im, dist, _ in
                                               calibration_images(NOISY, seed=1)])
    for r in np.linspace(lo + 2.0, hi - 2.0, 10):
        a, b = flag_map(float(r)), plain(float(r))
        assert a is not None and b is not None and abs(a / b - 1.0) < 0.03


@pytest.mark.parametrize("pose, name", corner_poses())
def test_flags_near_corners_identified_with_distance_within_10pc(
        flag_map: FlagDistanceMap, pose: Pose, name: str) -> None:
    detector = VisionDetector(M, flag_map=flag_map)
    det = detector.detect(NOISY.render(pose))
    flag = next(f for f in F.flags() if f.name == name)
    b, d = relative(pose, flag.x, flag.y)
    seen = [f for f in det.flags if err(f.bearing, b) < 1.0 * DEG]
    assert len(seen) == 1, (det.flags, b)
    f = seen[0]
    assert f.name == name, f
    assert f.end == ("blue" if name.startswith("FRONT") else "yellow")
    assert f.bands == flag.bands
    assert f.distance is not None and abs(f.distance / d - 1.0) < 0.10, (f.distance, d)
    assert f.confidence > 0.9


def test_a_flag_without_its_goal_is_unknown_but_keeps_its_end() -> None:
    """With the goal of its end and the other flag of that end out of sight, the corner
    cannot be told: name None (UNKNOWN), end still read from the bands."""
    pose = (4.8, 3.3, 0.7)
    img = CLEAN.render(pose)
    mid, half = goal_interval(pose, "blue")
    other, _ = relative(pose, *next((f.x, f.y) for f in F.flags() if f.name == "FRONT_RIGHT"))
    hide = (np.abs(np.angle(np.exp(1j * (BEAR_PX - mid)))) < half + 3.0 * DEG) \
        | (np.abs(np.angle(np.exp(1j * (BEAR_PX - other)))) < 3.0 * DEG)
    img[hide & (M.pixel_radius_array(UU, VV) < M.rho_max)] = PAL.carpet
    det = DETECTOR.detect(img)
    assert det.goal("blue") is None
    fl = next(f for f in F.flags() if f.name == "FRONT_LEFT")
    b, _ = relative(pose, fl.x, fl.y)
    [f] = [f for f in det.flags if err(f.bearing, b) < 1.0 * DEG]
    assert f.name is None and f.end == "blue" and f.confidence <= 0.5


def test_flag_distance_map_refusals() -> None:
    with pytest.raises(ValueError, match="positive and decreasing"):
        FlagDistanceMap((0.5, 0.3), (50.0, 90.0))  # 1/d growing with the radius
    with pytest.raises(ValueError, match="radius_range"):
        FlagDistanceMap((0.5, -0.3), (90.0, 50.0))
    with pytest.raises(ValueError, match="two or more distances"):
        build_flag_distance_map(DETECTOR, [(CLEAN.render((5.0, 3.5, 0.0)), 1.5)])
    with pytest.raises(ValueError, match="not > 0"):
        build_flag_distance_map(DETECTOR, [(CLEAN.render((5.0, 3.5, 0.0)), -1.0)])


# ---- ball and robots --------------------------------------------------------------------------
@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (-2.0, 1.5, 2.2), (3.0, -2.0, -1.0)])
def test_ball_distance_within_10pc_inside_3m(pose: Pose) -> None:
    for k, d in enumerate((0.5, 0.8, 1.2, 1.7, 2.2, 2.6, 3.0)):
        b = wrap_angle(1.3 * k + 0.2)  # spread round the robot, one straight behind (pi)
        if k == 3:
            b = -math.pi
        x = pose[0] + d * math.cos(b + pose[2])
        y = pose[1] + d * math.sin(b + pose[2])
        det = DETECTOR.detect(NOISY.render(pose, ball=(x, y, F.ball_radius)))
        assert len(det.balls) == 1, (pose, d)
        ball = det.balls[0]
        assert err(ball.bearing, b) < 2.0 * DEG
        assert ball.distance is not None and abs(ball.distance / d - 1.0) < 0.10, (d, ball)
        assert ball.size > 0.0 and ball.confidence > 0.5


def test_no_ball_no_ball_detection() -> None:
    for i, pose in enumerate(POSES[:10]):
        robots, _ = clear_scene(pose, seed=100 + i, robots=4)
        det = DETECTOR.detect(NOISY.render(pose, robots))
        assert det.balls == (), (pose, det.balls)


def test_robots_by_team_with_the_distance_of_their_front() -> None:
    pose = (0.0, 0.0, 0.3)
    robots = [RobotDisc(2.0, 1.0, team="cyan"), RobotDisc(-1.5, -1.0, team="magenta"),
              RobotDisc(0.5, 2.5, team="cyan")]
    det = DETECTOR.detect(NOISY.render(pose, robots))
    for r in robots:
        b, d = relative(pose, r.x, r.y)
        [o] = [o for o in det.objects if o.kind != "ball" and err(o.bearing, b) < 2.0 * DEG]
        assert o.kind == f"robot_{r.team}"
        assert o.distance is not None and abs(o.distance - (d - r.radius)) < 0.1 * d
    # a dark body without a marker is an obstacle
    img = NOISY.render(pose, robots)
    marker = np.all(np.abs(img.astype(int) - PAL.cyan) < 30, axis=2)
    img[marker] = PAL.robot
    kinds = sorted(o.kind for o in DETECTOR.detect(img).objects)
    assert kinds == ["obstacle", "obstacle", "robot_magenta"]


# ---- garbage ----------------------------------------------------------------------------------
def _check_finite(det: Detections) -> None:
    for g in det.goals:
        for b in (g.left_bearing, g.right_bearing, g.centre_bearing):
            assert math.isfinite(b) and -math.pi <= b < math.pi
        assert g.distance is None or (math.isfinite(g.distance) and g.distance > 0.0)
        assert 0.0 <= g.confidence <= 1.0
    for f in det.flags:
        assert math.isfinite(f.bearing) and -math.pi <= f.bearing < math.pi
        assert f.distance is None or (math.isfinite(f.distance) and f.distance > 0.0)
        assert 0.0 <= f.confidence <= 1.0 and math.isfinite(f.size)
    for o in det.objects:
        assert math.isfinite(o.bearing) and -math.pi <= o.bearing < math.pi
        assert o.distance is None or (math.isfinite(o.distance) and o.distance > 0.0)
        assert 0.0 <= o.confidence <= 1.0 and math.isfinite(o.size)


def test_garbage_images_do_not_crash_and_give_finite_outputs() -> None:
    rng = np.random.default_rng(7)
    colours = [getattr(PAL, n) for n in ("yellow", "blue", "ball", "cyan", "magenta", "robot",
                                         "carpet", "line")]
    images = [rng.integers(0, 256, (M.height, M.width, 3), dtype=np.uint8) for _ in range(3)]
    images += [np.full((M.height, M.width, 3), c, np.uint8) for c in colours]
    images.append(np.zeros((M.height, M.width, 3), np.uint8))
    for _ in range(6):  # patches of the palette's colours
        img = np.full((M.height, M.width, 3), PAL.carpet, np.uint8)
        for _ in range(60):
            u, v = rng.integers(0, M.width, 2)
            w, h = rng.integers(1, 30, 2)
            img[v:v + h, u:u + w] = colours[int(rng.integers(len(colours)))]
        images.append(img)
    stripes = np.zeros((M.height, M.width, 3), np.uint8)  # alternating yellow/blue sectors
    sector = (np.floor((BEAR_PX + math.pi) / (2 * DEG)).astype(int)) % 2 == 0
    stripes[sector] = PAL.yellow
    stripes[~sector] = PAL.blue
    images.append(stripes)
    rings = np.zeros((M.height, M.width, 3), np.uint8)  # flag-like rings all round
    band = (M.pixel_radius_array(UU, VV).astype(int) // 3) % 2 == 0
    rings[band] = PAL.yellow
    rings[~band] = PAL.blue
    images.append(rings)
    orders: tuple[PixelOrder, ...] = ("rgb", "bgr")
    for img in images:
        for order in orders:
            _check_finite(DETECTOR.detect(img, order))


def test_detector_refuses_what_it_cannot_read() -> None:
    with pytest.raises(ValueError, match="240 x 240"):
        DETECTOR.detect(np.zeros((100, 100, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        DETECTOR.detect(np.zeros((240, 240, 3), np.float32))
    with pytest.raises(ValueError, match=r"VisionConfig\.max_goal_gap"):
        VisionConfig(max_goal_gap=-1.0)
    with pytest.raises(ValueError, match=r"VisionConfig\.bearing_samples"):
        replace(VisionConfig(), bearing_samples=5)


def test_no_flag_distance_where_a_pixel_spans_metres() -> None:
    """Without a calibrated map the mirror model gives a flag distance only where it resolves
    one: near the horizon one pixel of radius is metres of ground."""
    near = DETECTOR.flag_distance(M.ground_distance_to_radius(2.0))
    assert near is not None and abs(near - (2.0 + F.flag_radius)) < 0.1
    assert DETECTOR.flag_distance(M.ground_distance_to_radius(15.0)) is None
