"""Role Engine and Behaviour layer (chapter 7.2.2-7.3) on a small kinematic world, no ROS."""

from __future__ import annotations

import math

import pytest

from omni_kinematics.geometry import wrap_angle
from omni_runtime.field import FieldGeometry
from role_engine.behaviours import (
    HEADS_ONE,
    HEADS_THREE,
    Action,
    Block,
    CatchBall,
    DribbleBall,
    KeepGoal,
    Pass,
    Result,
    ShootToGoal,
    View,
    head_towards,
)
from role_engine.engine import (
    ATTACKER,
    CENTER_DEFENCE,
    GOAL_KEEPER,
    SUPPORTER,
    RoleEngine,
    RoleParams,
)

FIELD = FieldGeometry()


def test_nearest_head_turns_at_most_60_deg_with_three_heads_180_with_one() -> None:
    worst3 = worst1 = 0.0
    for k in range(360):
        direction = math.radians(k) - math.pi
        for heading in (0.0, 1.0, -2.5):
            head, need = head_towards(heading, direction, HEADS_THREE)
            assert abs(wrap_angle(need + head * 2 * math.pi / 3 - direction)) < 1e-9
            worst3 = max(worst3, abs(wrap_angle(need - heading)))
            _, need1 = head_towards(heading, direction, HEADS_ONE)
            worst1 = max(worst1, abs(wrap_angle(need1 - heading)))
    assert worst3 <= math.radians(60) + 1e-9 and worst1 > math.radians(170)


class Kinematic:
    """A robot that moves to the commanded point at 1.5 m/s and turns at 3 rad/s; the ball is
    caught when a head is within reach of it, and leaves at 8 m/s * power when kicked aimed."""

    def __init__(self, pose: tuple[float, float, float], ball: tuple[float, float]) -> None:
        self.pose, self.ball = pose, ball
        self.has_ball, self.kicks, self.t = False, 0, 0.0
        self.ball_v = (0.0, 0.0)
        self.kick_dirs: list[float] = []

    def view(self) -> View:
        return View(t=self.t, pose=self.pose, field=FIELD, attack_sign=1.0, ball=self.ball,
                    ball_velocity=self.ball_v, has_ball=self.has_ball, kicks=self.kicks,
                    opponents=((5.7, 0.2),))

    def apply(self, action: Action, dt: float = 0.05) -> None:
        x, y, th = self.pose
        m = action.motion
        if m is not None and m.kind in ("point", "path") and m.waypoints:
            tx, ty = m.waypoints[0]
            d = math.hypot(tx - x, ty - y)
            v = min(d, (m.max_speed or 1.5) * dt)
            if d > 1e-9:
                x, y = x + v * (tx - x) / d, y + v * (ty - y) / d
            want = m.heading if m.heading is not None else th
            th = th + max(-3.0 * dt, min(3.0 * dt, wrap_angle(want - th)))
        self.pose = (x, y, wrap_angle(th))
        if self.has_ball:
            self.ball = (x + 0.36 * math.cos(th), y + 0.36 * math.sin(th))
            if action.kick is not None and abs(wrap_angle(action.kick.direction - th)) < 0.05:
                self.has_ball, self.kicks = False, self.kicks + 1
                self.kick_dirs.append(action.kick.direction)
                self.ball_v = (8.0 * math.cos(th), 8.0 * math.sin(th))
        else:
            bx, by = self.ball
            hx, hy = x + 0.25 * math.cos(th), y + 0.25 * math.sin(th)  # head 0 only here
            if math.hypot(bx - hx, by - hy) < 0.14:
                self.has_ball = True
        self.t += dt


def test_attacker_catches_dribbles_to_the_shooting_distance_and_shoots() -> None:
    world = Kinematic((-2.0, -1.0, 0.0), (1.0, 1.0))
    engine = RoleEngine()
    engine.assign(ATTACKER, RoleParams(shooting_distance=2.5))
    seen: list[str] = []
    for _ in range(1200):
        view = world.view()
        # this tiny world has one head, so the engine must use head 0
        view = View(**{**view.__dict__, "heads": HEADS_ONE})
        action = engine.tick(view)
        if not seen or seen[-1] != engine.behaviour_name:
            seen.append(engine.behaviour_name)
        world.apply(action)
        if world.kicks:
            break
    assert seen[:3] == ["CatchBall", "DribbleBall", "ShootToGoal"], seen
    assert world.kicks == 1
    gx = FIELD.half_length
    dist = math.hypot(gx - world.pose[0], world.pose[1])
    assert dist <= 2.5 + 0.1
    # the shot goes inside the goal, away from the keeper standing at y = +0.2
    d = world.kick_dirs[0]
    x, y, _ = world.pose
    y_at_goal = y + math.tan(d) * (gx - x)
    assert -FIELD.goal_width / 2 < y_at_goal < 0.0


def test_a_new_role_ends_the_old_one_first() -> None:
    engine = RoleEngine()
    view = View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, ball=(2.0, 0.0))
    engine.assign(ATTACKER, RoleParams())
    engine.tick(view)
    assert engine.behaviour_name == "CatchBall"
    engine.assign(GOAL_KEEPER, RoleParams())
    assert engine.tick(view).motion.kind == "stop"  # type: ignore[union-attr]
    engine.tick(view)
    assert engine.behaviour_name == "KeepGoal"
    # same role again: the running behaviour continues (no restart)
    running = engine.behaviour
    engine.assign(GOAL_KEEPER, RoleParams())
    engine.tick(view)
    assert engine.behaviour is running


def test_keeper_stays_in_the_goal_mouth_and_meets_a_shot_on_its_line() -> None:
    keep = KeepGoal()
    gx = -FIELD.half_length
    for ball in ((-3.0, 3.0), (0.0, -3.5), (-5.0, 0.5)):
        view = View(t=0.0, pose=(gx + 0.5, 0.0, 0.0), field=FIELD, attack_sign=1.0, ball=ball)
        result, action = keep.tick(view)
        (x, y), = action.motion.waypoints  # type: ignore[union-attr]
        assert result is Result.RUNNING and abs(x - (gx + 0.45)) < 1e-9
        assert abs(y) <= FIELD.goal_width / 2 and (y == 0.0 or math.copysign(1, y) ==
                                                   math.copysign(1, ball[1]))
    # a shot from (-2, 2) towards the goal's lower half: the keeper goes to where it crosses
    view = View(t=0.0, pose=(gx + 0.5, 0.0, 0.0), field=FIELD, attack_sign=1.0, ball=(-2.0, 2.0),
                ball_velocity=(-4.0, -2.5))
    _, action = keep.tick(view)
    (x, y), = action.motion.waypoints  # type: ignore[union-attr]
    t = (x - -2.0) / -4.0
    assert abs(y - (2.0 - 2.5 * t)) < 1e-9 or abs(y) == FIELD.goal_width / 2


def test_block_stands_on_the_ball_goal_line() -> None:
    _, action = Block(2.5).tick(View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0,
                                     ball=(0.0, 2.0)))
    (x, y), = action.motion.waypoints  # type: ignore[union-attr]
    gx = -FIELD.half_length
    assert abs(math.hypot(x - gx, y) - 2.5) < 1e-9
    assert abs(math.atan2(y, x - gx) - math.atan2(2.0, 0.0 - gx)) < 1e-9


def test_pass_power_grows_with_the_receivers_distance_and_aims_at_it() -> None:
    powers = []
    for d in (2.0, 5.0, 9.0):
        p = Pass("r3")
        view = View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, has_ball=True,
                    teammates={"r3": (d * 0.6, d * 0.8)})
        _, action = p.tick(view)
        assert action.kick is not None and action.kick.mode == "pass"
        assert abs(action.kick.direction - math.atan2(0.8, 0.6)) < 1e-9
        powers.append(action.kick.power)
    assert powers == sorted(powers) and 0.0 < powers[0] < powers[-1] <= 1.0
    result, _ = Pass("r9").tick(View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0,
                                     has_ball=True))
    assert result is Result.FAILURE


def test_supporter_receives_a_fast_ball() -> None:
    engine = RoleEngine()
    engine.assign(SUPPORTER, RoleParams())
    view = View(t=0.0, pose=(2.0, 1.0, 0.0), field=FIELD, attack_sign=1.0, ball=(-1.0, 1.0),
                ball_velocity=(3.0, 0.0))
    action = engine.tick(view)
    assert engine.behaviour_name == "Receive"
    (x, y), = action.motion.waypoints  # type: ignore[union-attr]
    assert abs(y - 1.0) < 1e-9 and abs(x - 2.0) < 1e-9  # already on the ball's line


def test_go_to_position_takes_the_planners_path_around_a_robot_in_the_way() -> None:
    from omni_control.goals import Limits
    from role_engine.behaviours import GoToPosition
    from role_engine.trajectory import Box, Planner

    planner = Planner(Limits(v_max=1.5, a_max=2.0), Box.field(FIELD, 0.5))
    go = GoToPosition((3.0, 0.0), planner=planner)
    view = View(t=0.0, pose=(-3.0, 0.0, 0.0), field=FIELD, attack_sign=1.0,
                opponents=((0.0, 0.0),))
    result, action = go.tick(view)
    assert result is Result.RUNNING and action.motion is not None
    points = action.motion.waypoints
    assert action.motion.kind == "path" and len(points) >= 2 and points[-1] == (3.0, 0.0)
    # every segment keeps a robot's diameter from the obstacle at the origin
    start = (-3.0, 0.0)
    for a, b in zip((start, *points), points, strict=False):
        ax, ay, bx, by = *a, *b
        t = max(0.0, min(1.0, -(ax * (bx - ax) + ay * (by - ay)) /
                         ((bx - ax) ** 2 + (by - ay) ** 2)))
        assert math.hypot(ax + t * (bx - ax), ay + t * (by - ay)) >= 0.5


def test_facing_the_ball_turns_the_nearest_head_to_it_with_three_heads_the_front_with_one() -> None:
    """Chapter 6: with three heads a robot facing the ball turns at most 60 deg, with one its
    front must turn to it (up to 180 deg)."""
    ball = (-2.0, 0.1)  # behind the robot
    for heads, most in ((HEADS_THREE, math.radians(60)), (HEADS_ONE, math.pi)):
        view = View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, ball=ball,
                    heads=heads)
        _, action = Block(2.5).tick(view)
        heading = action.motion.heading  # type: ignore[union-attr]
        assert heading is not None and abs(wrap_angle(heading)) <= most + 1e-9
        to_ball = math.atan2(ball[1], ball[0])
        facing = [wrap_angle(heading + 2 * math.pi * k / 3 - to_ball) for k in range(heads)]
        assert min(abs(a) for a in facing) < 1e-9  # some head looks at the ball
    one = View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, ball=ball,
               heads=HEADS_ONE)
    assert abs(Block(2.5).tick(one)[1].motion.heading) > math.radians(170)  # type: ignore


def test_a_defender_plays_a_loose_ball_it_is_nearest_to_and_leaves_it_otherwise() -> None:
    engine = RoleEngine()
    engine.assign(CENTER_DEFENCE, RoleParams())
    near = View(t=0.0, pose=(-3.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, ball=(-2.2, 0.3),
                teammates={"r2": (0.0, 0.0)})
    engine.tick(near)
    assert engine.behaviour_name == "CatchBall"
    mate_nearer = View(**{**near.__dict__, "teammates": {"r2": (-2.1, 0.6)}})
    engine.tick(mate_nearer)
    assert engine.behaviour_name == "Block"
    far = View(**{**near.__dict__, "ball": (1.0, 0.0)})
    engine.tick(far)
    assert engine.behaviour_name == "Block"
    holding = View(**{**far.__dict__, "has_ball": True})
    engine.tick(holding)
    assert engine.behaviour_name == "DribbleBall"  # carries it up the field, then shoots


def test_catch_ball_charges_a_ball_an_opponent_holds_and_leads_a_rolling_one() -> None:
    base = View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, ball=(2.0, 0.0))
    _, action = CatchBall().tick(base)
    (x, _), = action.motion.waypoints  # type: ignore[union-attr]
    assert x < 2.0 - 0.25  # a free ball at rest: stop short, head first
    held = View(**{**base.__dict__, "opponents": ((2.35, 0.0),)})
    _, action = CatchBall().tick(held)
    assert action.motion.waypoints == ((2.0, 0.0),)  # type: ignore[union-attr]
    behind = View(**{**held.__dict__, "pose": (4.0, 0.2, 0.0)})  # the holder is in the way
    _, action = CatchBall().tick(behind)
    assert action.motion.kind == "path"  # type: ignore[union-attr]
    beside, end = action.motion.waypoints  # type: ignore[union-attr]
    assert end == (2.0, 0.0) and beside[1] >= 0.5  # round the holder, on the robot's side
    rolling = View(**{**base.__dict__, "ball_velocity": (0.0, 1.0)})
    _, action = CatchBall().tick(rolling)
    (_, y), = action.motion.waypoints  # type: ignore[union-attr]
    assert 0.3 < y <= 0.5  # met 0.5 s ahead


def test_the_head_holding_the_ball_leads_the_dribble_and_aims_the_shot() -> None:
    third = 2.0 * math.pi / 3.0
    held = View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, has_ball=True,
                ball_head=1)
    _, dribble = DribbleBall(distance=3.0).tick(held)
    assert dribble.motion is not None and dribble.motion.heading is not None
    assert abs(wrap_angle(dribble.motion.heading + third)) < 1e-9  # head 1 points at +x
    _, shot = ShootToGoal().tick(held)
    assert shot.kick is not None and shot.motion is not None and shot.motion.heading is not None
    assert abs(wrap_angle(shot.motion.heading + third - shot.kick.direction)) < 1e-9
    # unknown holder, or a head the robot may not use: the nearest head (here the front)
    for view in (View(**{**held.__dict__, "ball_head": None}),
                 View(**{**held.__dict__, "ball_head": 2, "heads": HEADS_ONE})):
        _, shot = ShootToGoal().tick(view)
        assert shot.kick is not None and shot.motion is not None
        assert shot.motion.heading is not None
        assert abs(wrap_angle(shot.motion.heading - shot.kick.direction)) < 1e-9


def test_the_shot_keeps_its_goal_side_until_the_keeper_is_clearly_on_it() -> None:
    shoot = ShootToGoal()
    # the front head points at the goal's centre, so the aim is the open side's outer part,
    # its middle (the kicker fires within its tolerance of the heading asked)
    base = View(t=0.0, pose=(2.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, has_ball=True)
    half = FIELD.goal_width / 2.0 - 0.25
    inner = (half * shoot.keeper_share + half) / 2.0

    def aim_y(keeper_y: float) -> float:
        d = shoot.direction(View(**{**base.__dict__, "opponents": ((5.8, keeper_y),)}))
        return (FIELD.half_length - 2.0) * math.tan(d)

    assert abs(aim_y(0.05) + inner) < 1e-9  # keeper a little left: the right side
    assert abs(aim_y(-0.05) + inner) < 1e-9  # a jitter over the centre does not flip it
    assert abs(aim_y(-0.10) + inner) < 1e-9
    assert abs(aim_y(-0.20) - inner) < 1e-9  # clearly over: the other side
    assert abs(aim_y(0.10) - inner) < 1e-9


def test_the_shot_aims_where_the_holding_head_points_when_that_is_into_the_goal() -> None:
    gx, half = FIELD.half_length, FIELD.goal_width / 2.0 - 0.25
    third = 2.0 * math.pi / 3.0
    for heading, head in ((0.1, 0), (0.1 - third, 1), (-0.12 - 2 * third, 2)):
        # the holding head points 0.1 (or -0.12) rad left of the goal's centre, 4 m out
        view = View(t=0.0, pose=(2.0, 0.0, heading), field=FIELD, attack_sign=1.0,
                    has_ball=True, ball_head=head)
        points = wrap_angle(heading + head * third)
        y_hit = (gx - 2.0) * math.tan(points)
        d = ShootToGoal().direction(view)
        if abs(y_hit) <= half:  # into the mouth: no turn at all
            assert abs(wrap_angle(d - points)) < 1e-12
        _, action = ShootToGoal().tick(view)
        assert action.kick is not None and abs(wrap_angle(action.kick.direction - d)) < 1e-12
    outer = (half * ShootToGoal.keeper_share + half) / 2.0  # the middle of a half's outer part
    # no keeper seen: not the middle of the mouth, where one stands all the same, but an outer
    # part of a half
    view = View(t=0.0, pose=(2.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, has_ball=True,
                ball_head=0)
    d = ShootToGoal().direction(view)
    assert abs(abs((gx - 2.0) * math.tan(d)) - outer) < 1e-9
    # pointing wide: the nearer outer part, not the far one or the centre
    for heading, end in ((0.6, outer), (-0.6, -outer)):
        view = View(t=0.0, pose=(2.0, 0.0, heading), field=FIELD, attack_sign=1.0,
                    has_ball=True, ball_head=0)
        d = ShootToGoal().direction(view)
        assert abs((gx - 2.0) * math.tan(d) - end) < 1e-9
    # a keeper on the left: a head pointing left of it turns to the right side's outer part
    view = View(t=0.0, pose=(2.0, 0.0, 0.1), field=FIELD, attack_sign=1.0, has_ball=True,
                ball_head=0, opponents=((5.8, 0.3),))
    d = ShootToGoal().direction(view)
    assert abs((gx - 2.0) * math.tan(d) + outer) < 1e-9


def test_the_kick_direction_counts_the_robots_own_motion() -> None:
    """A robot that drives or turns as it kicks gives the ball its head's velocity: the head
    direction asked is turned so that the ball goes where it is wanted."""
    from role_engine.behaviours import ball_direction, head_direction

    still = View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, has_ball=True)
    assert head_direction(still, 0.3, 1.0) == pytest.approx(0.3, abs=1e-12)
    for velocity in ((0.0, 1.0, 0.0), (1.3, -0.4, 0.0), (0.0, 0.0, 2.5), (0.8, 0.5, -2.0)):
        moving = View(**{**still.__dict__, "velocity": velocity})
        for power in (1.0, 0.3):
            for want in (0.0, 0.4, -2.0):
                phi = head_direction(moving, want, power)
                err = abs(wrap_angle(ball_direction(moving, phi, power) - want))
                naive = abs(wrap_angle(ball_direction(moving, want, power) - want))
                assert naive < 1e-9 or err < naive / 3, (velocity, power, want)
                if power == 1.0:  # a weak pass across a fast robot's motion is corrected by
                    assert err < 0.02, (velocity, want)  # 30 deg at most (head_direction)
    # sliding left at 1 m/s, the head turns right of the goal to send the ball at it
    left = View(**{**still.__dict__, "velocity": (0.0, 1.0, 0.0)})
    assert head_direction(left, 0.0, 1.0) == pytest.approx(-math.asin(1.0 / 8.0))
    # a shot from a robot sliding left: the ball goes into the part aimed at, not left of it
    gx = FIELD.half_length
    shot = View(t=0.0, pose=(2.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, has_ball=True,
                ball_head=0, velocity=(0.0, 1.5, 0.0), opponents=((5.8, 0.3),))
    shoot = ShootToGoal()
    d = ball_direction(shot, shoot.direction(shot), shoot.power)
    half = FIELD.goal_width / 2.0 - 0.25
    assert -half < (gx - 2.0) * math.tan(d) < -half * shoot.keeper_share


def test_a_ball_won_beside_the_goal_is_carried_to_its_front_before_the_shot() -> None:
    """Within the shooting distance but at the goal line (a few degrees of the mouth open) the
    attacker dribbles on, round to the goal's front, and shoots from where the mouth is open."""
    from role_engine.behaviours import MIN_OPENING, opening

    beside = View(t=0.0, pose=(5.6, 3.0, -math.pi / 2), field=FIELD, attack_sign=1.0,
                  has_ball=True, ball_head=0)
    assert opening(beside) < MIN_OPENING
    engine = RoleEngine()
    engine.assign(ATTACKER, RoleParams(shooting_distance=4.0))
    action = engine.tick(beside)
    assert engine.behaviour_name == "DribbleBall" and action.kick is None
    assert action.motion is not None
    (tx, ty), = action.motion.waypoints
    assert tx < 5.6 and ty < 3.0  # towards the front of the goal, not along the goal line
    front = View(**{**beside.__dict__, "pose": (3.0, 0.3, 0.0)})
    assert opening(front) >= MIN_OPENING
    result, _ = DribbleBall(distance=4.0).tick(front)
    assert result is Result.SUCCESS
    engine.tick(front)
    assert engine.behaviour_name == "ShootToGoal"


def test_a_pressed_attacker_shoots_from_farther_out_and_does_not_break_off_the_shot() -> None:
    """With an opponent at the ball a touch would take it: the attacker shoots from 6 m, where
    it would otherwise dribble on to its shooting distance; the shot goes on as the pressure
    passes."""
    held = View(t=0.0, pose=(0.0, 0.0, 0.0), field=FIELD, attack_sign=1.0, ball=(0.36, 0.0),
                has_ball=True, ball_head=0)
    engine = RoleEngine()
    engine.assign(ATTACKER, RoleParams(shooting_distance=4.0))
    engine.tick(held)
    assert engine.behaviour_name == "DribbleBall"
    pressed = View(**{**held.__dict__, "t": 0.1, "opponents": ((1.0, 0.4),)})
    action = engine.tick(pressed)
    assert engine.behaviour_name == "ShootToGoal" and action.kick is not None
    engine.tick(View(**{**held.__dict__, "t": 0.2}))  # the opponent gone: still the shot
    assert engine.behaviour_name == "ShootToGoal"
    # too far out to score: pressed or not, it dribbles
    far = View(**{**pressed.__dict__, "pose": (-3.0, 0.0, 0.0), "ball": (-2.64, 0.0),
                  "opponents": ((-2.0, 0.4),)})
    engine = RoleEngine()
    engine.assign(ATTACKER, RoleParams(shooting_distance=4.0))
    engine.tick(far)
    assert engine.behaviour_name == "DribbleBall"


def test_a_ball_a_team_mate_holds_is_not_charged() -> None:
    """The attacker runs ahead of a ball its team-mate holds instead of catching it, and a
    defender next to it leaves it (a touch would take it from the team-mate)."""
    view = View(t=0.0, pose=(-1.0, 0.5, 0.0), field=FIELD, attack_sign=1.0, ball=(0.0, 0.0),
                teammates={"r3": (-0.36, 0.0)}, mate_with_ball="r3")
    engine = RoleEngine()
    engine.assign(ATTACKER, RoleParams())
    action = engine.tick(view)
    assert engine.behaviour_name == "GoToPosition"
    assert action.motion is not None
    tx, _ = action.motion.waypoints[-1]
    assert tx >= 1.5  # ahead of the ball, up the field
    free = View(**{**view.__dict__, "mate_with_ball": None})
    engine.tick(free)
    assert engine.behaviour_name == "CatchBall"
    for role in (CENTER_DEFENCE, SUPPORTER):
        engine = RoleEngine()
        engine.assign(role, RoleParams())
        engine.tick(View(**{**view.__dict__, "pose": (-0.8, 0.0, 0.0)}))
        assert engine.behaviour_name not in ("CatchBall", "DribbleBall"), role
        engine = RoleEngine()
        engine.assign(role, RoleParams())
        engine.tick(View(**{**free.__dict__, "pose": (-0.8, 0.0, 0.0),
                            "teammates": {"r3": (-3.0, 0.0)}}))
        assert engine.behaviour_name == "CatchBall", role  # nearest to a free ball: plays it
