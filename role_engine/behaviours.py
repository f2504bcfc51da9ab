"""The Behaviour layer (chapter 7.2.3): the building blocks a role runs one after another.

A behaviour reads the robot's :class:`View` of the world each tick and answers a :class:`Result`
(RUNNING, SUCCESS, FAILURE, the chapter's "success or fail" codes) and an :class:`Action`: a body
goal for the control module (:class:`Motion`, which the node turns into ``omni_msgs/MotionGoal``)
and, when the ball is to leave, a :class:`Kick` for the kicker. Paths come from the trajectory
module (:mod:`role_engine.trajectory`) where a planner is given. All pure: no ROS.

Behaviours, with the chapter's names: :class:`Rotate`, :class:`GoToPosition`,
:class:`CatchBall`, :class:`DribbleBall`, :class:`ShootToGoal`, :class:`Pass`, :class:`Receive`,
:class:`Block`, :class:`Intercept`, :class:`KeepGoal`.

The three heads (chapter 6): the ball may be caught, held and kicked at any of the heads at 0,
120 and 240 deg, so the robot turns only to put the *nearest* head on the wanted direction
(:func:`head_towards`); with one head it must turn its front.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from enum import Enum
from typing import Any

from omni_kicker.heads import KICK_SPEED_MAX, choose_head, head_angles, pass_power
from omni_kinematics.geometry import wrap_angle
from omni_runtime.field import FieldGeometry
from role_engine.trajectory import Obstacle

__all__ = [
    "BALL_AT_ROBOT",
    "HEADS_ONE",
    "HEADS_THREE",
    "MIN_OPENING",
    "Action",
    "Behaviour",
    "Block",
    "CatchBall",
    "DribbleBall",
    "GoToPosition",
    "Intercept",
    "KeepGoal",
    "Kick",
    "Motion",
    "Pass",
    "Receive",
    "Result",
    "Rotate",
    "ShootToGoal",
    "View",
    "aim_span",
    "ball_direction",
    "head_direction",
    "head_towards",
    "holding_heading",
    "opening",
]

Point = tuple[float, float]
Pose = tuple[float, float, float]
HEADS_THREE = 3
HEADS_ONE = 1
ROBOT_RADIUS = 0.25  # m (sim_bridge: MSL footprint)
BALL_AT_ROBOT = 0.45  # m: a ball this near a robot's centre is at its bumper (held or pushed)
AIM_MARGIN = 0.25  # m: a shot aims this far inside a goal post (ball radius and a margin)
MIN_OPENING = math.radians(12.0)
"""A shot is taken only where the aimable part of the goal mouth is at least this wide as seen
from the robot (:func:`opening`): from near the goal line beside the goal it is a few degrees,
and a shot there hits the post or goes wide. 12 deg is the mouth seen square-on from 6.8 m."""
TURN_WITH_BALL = 2.5
"""rad/s: the turn-rate limit while a kick is aimed. The simulated ball handler loses the ball
above 3 rad/s (sim_bridge.kicker.KickerParams.omega_dribble_max); 1.5, as before, took 0.7 s
for the largest turn three heads need (60 deg), long enough for the opponent's chaser to arrive
(most held balls in a 120 s match were lost to its touch within 0.5 s, recorded match, seed 4)."""


class Result(Enum):
    """What a behaviour reports to its role (chapter 7.2.2: success or fail)."""

    RUNNING = 0
    SUCCESS = 1
    FAILURE = 2


@dataclass(frozen=True)
class Motion:
    """A body goal: ``kind`` point/path/stop, field-frame waypoints, heading, limits (0 = node
    default)."""

    kind: str
    waypoints: tuple[Point, ...] = ()
    heading: float | None = None  # FIXED heading; None: hold
    max_speed: float = 0.0
    max_omega: float = 0.0
    tolerance: float = 0.0


@dataclass(frozen=True)
class Kick:
    """Send the ball in the field-frame ``direction`` (rad) with ``power`` in [0, 1]."""

    direction: float
    power: float
    mode: str = "kick"  # or "pass"


@dataclass(frozen=True)
class Action:
    motion: Motion | None = None
    kick: Kick | None = None


@dataclass(frozen=True)
class View:
    """What the robot knows this tick, field frame, SI units (from the team world model)."""

    t: float
    pose: Pose
    field: FieldGeometry
    attack_sign: float  # +1: the opponent goal is at +x
    ball: Point | None = None
    ball_velocity: Point = (0.0, 0.0)
    has_ball: bool = False
    ball_head: int | None = None  # the head holding the ball (KickerState.ball_head), if known
    mate_with_ball: str | None = None  # the team-mate holding the ball (its report), if any
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # own vx, vy (field), omega
    teammates: dict[str, Point] = dataclass_field(default_factory=dict)
    opponents: tuple[Point, ...] = ()
    motion_reached: bool = False  # the control module reports REACHED for the current goal
    kicks: int = 0  # kicks fired by this robot so far (KickerState.kicks)
    heads: int = HEADS_THREE  # kicker heads the robot may use (omni_kicker.heads)

    @property
    def opponent_goal(self) -> Point:
        return (self.attack_sign * self.field.half_length, 0.0)

    @property
    def own_goal(self) -> Point:
        return (-self.attack_sign * self.field.half_length, 0.0)


def _dist(a: Point, b: Sequence[float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _angle(a: Sequence[float], b: Sequence[float]) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


def _head_velocity(view: View, head_direction: float) -> Point:
    """The field velocity of the ball at a head pointing along ``head_direction``: the robot's
    own, plus its turn (omega times the ball's distance from the centre, across the head)."""
    vx, vy, w = view.velocity
    r = ROBOT_RADIUS + view.field.ball_radius
    return vx - w * r * math.sin(head_direction), vy + w * r * math.cos(head_direction)


def ball_direction(view: View, head_direction: float, power: float) -> float:
    """The field direction the ball takes when the head pointing along ``head_direction`` kicks
    now: the kick's speed (``power`` * :data:`~omni_kicker.heads.KICK_SPEED_MAX`, relative to
    the head) plus the head's own velocity (:func:`_head_velocity`)."""
    ex, ey = _head_velocity(view, head_direction)
    speed = KICK_SPEED_MAX * max(power, 0.05)
    return math.atan2(speed * math.sin(head_direction) + ey,
                      speed * math.cos(head_direction) + ex)


def head_direction(view: View, direction: float, power: float) -> float:
    """The head direction to kick along so that the ball goes along the field ``direction``
    (the inverse of :func:`ball_direction`): the kick's speed ``s`` across ``direction`` must
    cancel the head's velocity across it, ``s sin(phi - d) = -v_perp``. A robot kicking while
    it still drives and turns (as it does: the shot fires as soon as the head is on it) sent
    the ball up to 0.1 rad off, 0.5 m at 5 m (a recorded match's 8 kicks). The correction is
    kept within 30 deg."""
    ex, ey = _head_velocity(view, direction)
    across = -ex * math.sin(direction) + ey * math.cos(direction)
    speed = KICK_SPEED_MAX * max(power, 0.05)
    return wrap_angle(direction - math.asin(max(-0.5, min(0.5, across / speed))))


def aim_span(view: View) -> tuple[Point, Point]:
    """The two ends of the opponent goal mouth a shot may aim between (:data:`AIM_MARGIN`
    inside the posts), on the goal line."""
    gx, _ = view.opponent_goal
    half = max(0.0, view.field.goal_width / 2.0 - AIM_MARGIN)
    return (gx, -half), (gx, half)


def opening(view: View) -> float:
    """The angle the aimable goal mouth (:func:`aim_span`) spans seen from the robot, rad."""
    a, b = aim_span(view)
    return abs(wrap_angle(_angle(view.pose, b) - _angle(view.pose, a)))


def head_towards(heading: float, direction: float, heads: int = HEADS_THREE
                 ) -> tuple[int, float]:
    """The head nearest to the field ``direction`` and the robot heading that puts it there
    (:func:`omni_kicker.heads.choose_head`): with three heads the turn is at most 60 deg, with
    one up to 180 deg (chapter 6)."""
    choice = choose_head(heading, direction, heads)
    return choice.head, choice.heading


def holding_heading(view: View, direction: float) -> float:
    """The heading that puts the head holding the ball onto the field ``direction``: the kicker
    kicks with the head that has the ball (omni_kicker.heads.KickSequence), and a ball is carried
    only by a head that leads. Without a known holding head (or one the robot may not use): the
    head nearest to ``direction`` (:func:`head_towards`)."""
    th = view.pose[2]
    head = view.ball_head
    if head is None or not 0 <= head < len(head_angles(view.heads)):
        return head_towards(th, direction, view.heads)[1]
    return choose_head(th, direction, view.heads, usable=(head,)).heading


def facing(view: View, point: Point | None) -> float | None:
    """The heading that turns the head nearest to ``point`` onto it (chapter 6: with three heads
    any head may face the ball, so the robot turns at most 60 deg, with one head its front must),
    or ``None`` (hold the heading) without a point or when standing on it."""
    if point is None or _dist(point, view.pose) < 1e-6:
        return None
    return head_towards(view.pose[2], _angle(view.pose, point), view.heads)[1]


class Behaviour:
    """Base: ``tick(view) -> (Result, Action)``; ``name`` is the chapter's (without ``beh``)."""

    name = "Behaviour"
    timeout = 30.0  # s of sim time before FAILURE

    def __init__(self) -> None:
        self.started: float | None = None

    def tick(self, view: View) -> tuple[Result, Action]:
        if self.started is None:
            self.started = view.t
        if view.t - self.started > self.timeout:
            return Result.FAILURE, Action(Motion("stop"))
        return self.step(view)

    def step(self, view: View) -> tuple[Result, Action]:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        return {"name": self.name}


class Rotate(Behaviour):
    """Turn in place to a field heading (behRotate)."""

    name = "Rotate"
    timeout = 5.0

    def __init__(self, heading: float, tolerance: float = 0.05) -> None:
        super().__init__()
        self.heading, self.tolerance = heading, tolerance

    def step(self, view: View) -> tuple[Result, Action]:
        if abs(wrap_angle(self.heading - view.pose[2])) < self.tolerance:
            return Result.SUCCESS, Action(Motion("stop"))
        return Result.RUNNING, Action(Motion("point", ((view.pose[0], view.pose[1]),),
                                             heading=self.heading))


class GoToPosition(Behaviour):
    """Go to a field point, facing the ball (as it moves) with the nearest head (:func:`facing`),
    or at a fixed heading, or holding the heading; the path comes from the planner."""

    name = "GoToPosition"

    def __init__(self, target: Point, heading: float | None = None, face_ball: bool = False,
                 tolerance: float = 0.1, max_speed: float = 0.0, planner: Any = None,
                 hold: bool = False) -> None:
        super().__init__()
        self.target, self.heading, self.face_ball = target, heading, face_ball
        self.tolerance, self.max_speed, self.planner, self.hold = (tolerance, max_speed, planner,
                                                                    hold)

    def step(self, view: View) -> tuple[Result, Action]:
        x, y, _ = view.pose
        near = _dist(self.target, (x, y)) < self.tolerance
        points: tuple[Point, ...] = (self.target,)
        if self.planner is not None and not near:
            others = [Obstacle(ox, oy) for ox, oy in (*view.opponents,
                                                      *view.teammates.values())]
            plan = self.planner.replan((x, y), self.target, others)
            points = tuple(plan.waypoints[1:]) or (self.target,)
        heading = facing(view, view.ball) if self.face_ball else self.heading
        motion = Motion("path" if len(points) > 1 else "point", points, heading=heading,
                        max_speed=self.max_speed, tolerance=self.tolerance)
        if near and not self.hold:
            return Result.SUCCESS, Action(motion)
        return Result.RUNNING, Action(motion)


class CatchBall(Behaviour):
    """Get the ball into the nearest head (behCatchBall): run to where the ball will be, head
    first, then drive the head onto it slowly. A ball an opponent holds is charged at full speed:
    touching it takes it (the tackle rule of the simulator and of the MSL referees)."""

    name = "CatchBall"
    timeout = 20.0
    lead_max = 0.5  # s: how far ahead a moving ball is met (the ball velocity is filtered)

    def step(self, view: View) -> tuple[Result, Action]:
        if view.has_ball:
            return Result.SUCCESS, Action(Motion("stop"))
        if view.ball is None:
            return Result.FAILURE, Action(Motion("stop"))
        ball = view.ball
        x, y, th = view.pose
        d = _dist(ball, (x, y))
        lead = min(self.lead_max, d / 1.5)
        f = view.field
        bx = max(-f.half_length, min(f.half_length, view.ball[0] + view.ball_velocity[0] * lead))
        by = max(-f.half_width, min(f.half_width, view.ball[1] + view.ball_velocity[1] * lead))
        direction = _angle((x, y), (bx, by))
        _, heading = head_towards(th, direction, view.heads)
        reach = ROBOT_RADIUS + f.ball_radius
        holder = min(view.opponents, key=lambda o: _dist(o, ball), default=None)
        if holder is not None and _dist(holder, ball) < BALL_AT_ROBOT:
            return Result.RUNNING, Action(self._tackle(view, holder, (bx, by), heading))
        if d > reach + 0.4:  # far: run to a point short of the ball, turning the head to it
            tx, ty = bx - (reach + 0.05) * math.cos(direction), by - (reach + 0.05) * math.sin(
                direction)
            return Result.RUNNING, Action(Motion("point", ((tx, ty),), heading=heading,
                                                 tolerance=0.05))
        # close: drive the head onto the ball, slowly
        tx, ty = bx - (reach - 0.02) * math.cos(direction), by - (reach - 0.02) * math.sin(
            direction)
        return Result.RUNNING, Action(Motion("point", ((tx, ty),), heading=heading,
                                             max_speed=0.6, tolerance=0.02))


    @staticmethod
    def _tackle(view: View, holder: Point, ball: Point, heading: float) -> Motion:
        """Charge the ball an opponent holds from its open side: the ball sits at the holder's
        head, so from behind the holder the path first goes round it, beside the ball."""
        x, y, _ = view.pose
        bx, by = ball
        ux, uy = bx - holder[0], by - holder[1]
        n = math.hypot(ux, uy) or 1.0
        ux, uy = ux / n, uy / n  # from the holder through the ball
        if (x - bx) * ux + (y - by) * uy >= 0.0:  # already on the ball's open side
            return Motion("point", ((bx, by),), heading=heading, tolerance=0.02)
        side = 1.0 if (x - bx) * -uy + (y - by) * ux >= 0.0 else -1.0
        beside = (bx + side * -uy * 0.6 + ux * 0.3, by + side * ux * 0.6 + uy * 0.3)
        return Motion("path", (beside, (bx, by)), heading=heading, tolerance=0.02)


class DribbleBall(Behaviour):
    """Carry the held ball towards a target until within ``distance`` of it (behDribbleBall).

    Without a target it is the opponent goal, and the dribble ends only where a shot is open
    (:data:`MIN_OPENING`): within ``distance`` of the goal but beside it (a ball won near the
    goal line), it carries the ball round to the front of the goal, to a point on the goal's
    axis ``distance`` / 2 out."""

    name = "DribbleBall"

    def __init__(self, target: Point | None = None, distance: float = 3.0,
                 max_speed: float = 1.4) -> None:
        super().__init__()
        self.target, self.distance, self.max_speed = target, distance, max_speed

    def step(self, view: View) -> tuple[Result, Action]:
        if not view.has_ball:
            return Result.FAILURE, Action(Motion("stop"))
        goal = self.target or view.opponent_goal
        x, y, _ = view.pose
        d = _dist(goal, (x, y))
        stop = self.distance
        if d <= self.distance:
            if self.target is not None or opening(view) >= MIN_OPENING:
                return Result.SUCCESS, Action(Motion("stop"))
            goal = (goal[0] - view.attack_sign * self.distance / 2.0, 0.0)  # the goal's front
            d, stop = max(_dist(goal, (x, y)), 1e-6), 0.0
        ux, uy = (goal[0] - x) / d, (goal[1] - y) / d
        step = min(1.5, d - stop + 0.2)
        # the holding head leads, so the ball is pushed, not left behind
        heading = holding_heading(view, math.atan2(uy, ux))
        return Result.RUNNING, Action(Motion("point", ((x + ux * step, y + uy * step),),
                                             heading=heading, max_speed=self.max_speed,
                                             max_omega=1.5))


class _KickBehaviour(Behaviour):
    """Turn the holding head onto the direction, then kick (the kicker node fires when aimed)."""

    timeout = 6.0
    power = 1.0
    mode = "kick"

    def __init__(self) -> None:
        super().__init__()
        self._kicks_at_start: int | None = None

    def direction(self, view: View) -> float:
        raise NotImplementedError

    def step(self, view: View) -> tuple[Result, Action]:
        if self._kicks_at_start is None:
            self._kicks_at_start = view.kicks
        if view.kicks > self._kicks_at_start:
            return Result.SUCCESS, Action(Motion("stop"))
        if not view.has_ball:
            return Result.FAILURE, Action(Motion("stop"))
        direction = self.direction(view)
        heading = holding_heading(view, direction)
        x, y, _ = view.pose
        return Result.RUNNING, Action(Motion("point", ((x, y),), heading=heading,
                                             max_omega=TURN_WITH_BALL),
                                      Kick(direction, self.power, self.mode))


class ShootToGoal(_KickBehaviour):
    """Kick into the opponent goal with the least turn: the aim is the point of the goal mouth
    nearest to where the holding head points now, in the part the keeper leaves open
    (:meth:`_spans`), so a head that already points there fires at once and any other turns
    only as far as the middle of the nearest such part. (It aimed at the open side's corner
    before: every shot turned the whole way there, and the opponent's chaser took most balls
    during the turn.)"""

    name = "ShootToGoal"
    side_switch = 0.15  # m: the keeper must be this far past the centre to switch the aim side
    keeper_share = 0.4  # the aim keeps to the outer 1 - this of a half of the mouth

    def __init__(self) -> None:
        super().__init__()
        self._side = 0.0  # +1 / -1: the goal side aimed at; 0: either (no keeper seen)

    def _spans(self, view: View) -> list[tuple[float, float]]:
        """The goal-line ``y`` ranges aimed at: with a keeper, the outer part of the half it
        leaves open; with none seen, the outer parts of both halves (a keeper is there all the
        same most of the time, and far robots are the ones vision misses: the kick-off shots
        of eight seeded matches went for the middle, and the keeper saved them). The side keeps
        until the keeper is clearly on it (``side_switch``): a keeper standing on the centre
        line would flip the aim, and the kicker's request with it, each tick, and the holding
        head would never settle on either side."""
        (gx, _), (_, half) = aim_span(view)
        keeper = min(view.opponents, key=lambda o: _dist(o, (gx, 0.0)), default=None)
        if keeper is None or _dist(keeper, (gx, 0.0)) >= 1.5:
            self._side = 0.0
        elif self._side == 0.0:
            self._side = -1.0 if keeper[1] > 0 else 1.0
        elif keeper[1] * self._side > self.side_switch:  # the keeper moved over to our side
            self._side = -self._side
        inner = self.keeper_share * half
        if self._side == 0.0:
            return [(-half, -inner), (inner, half)]
        return [(inner, half)] if self._side > 0 else [(-half, -inner)]

    def direction(self, view: View) -> float:
        """The head direction to kick along: the head's own if the ball would go from it into a
        part aimed at (:meth:`_spans`, the robot's motion counted: :func:`ball_direction`), else
        the one that sends it to the middle of the nearest such part (:func:`head_direction`;
        the middle, not the edge: the kicker fires within ``aim_tolerance``, 0.05 rad, 0.25 m at
        5 m, of the heading asked)."""
        (gx, _), _ = aim_span(view)
        x, y, th = view.pose
        head = view.ball_head
        if head is None or not 0 <= head < len(head_angles(view.heads)):
            head = choose_head(th, _angle((x, y), (gx, 0.0)), view.heads).head
        points = wrap_angle(th + head_angles(view.heads)[head])  # where the head points now
        goes = ball_direction(view, points, self.power)
        best: float | None = None
        for lo, hi in self._spans(view):
            to_lo, to_hi = _angle((x, y), (gx, lo)), _angle((x, y), (gx, hi))
            span = wrap_angle(to_hi - to_lo)  # from the lo end to the hi end, signed
            along = wrap_angle(goes - to_lo)
            if abs(span) > 1e-9 and 0.0 <= along / span <= 1.0:
                return points  # the ball would go in there now: no turn
            middle = _angle((x, y), (gx, (lo + hi) / 2.0))
            if best is None or abs(wrap_angle(middle - goes)) < abs(wrap_angle(best - goes)):
                best = middle
        assert best is not None
        return head_direction(view, best, self.power)


class Pass(_KickBehaviour):
    """Kick to a teammate with the power for its distance (behPass)."""

    name = "Pass"
    mode = "pass"

    def __init__(self, receiver: str) -> None:
        super().__init__()
        self.receiver = receiver

    def direction(self, view: View) -> float:
        mate = view.teammates.get(self.receiver)
        if mate is None:
            return view.pose[2]
        d = _dist(mate, view.pose)
        try:  # arrive at 1.5 m/s after the carpet's rolling deceleration
            self.power = pass_power(d, 1.5)
        except ValueError:
            self.power = 1.0  # farther than a pass reaches: the hardest kick there is
        return head_direction(view, _angle(view.pose, mate), self.power)

    def step(self, view: View) -> tuple[Result, Action]:
        if self.receiver not in view.teammates:
            return Result.FAILURE, Action(Motion("stop"))
        return super().step(view)


class Receive(Behaviour):
    """Stand on the incoming ball's line with the nearest head towards it (behReceive)."""

    name = "Receive"
    timeout = 10.0

    def step(self, view: View) -> tuple[Result, Action]:
        if view.has_ball:
            return Result.SUCCESS, Action(Motion("stop"))
        if view.ball is None:
            return Result.RUNNING, Action(Motion("stop"))
        x, y, th = view.pose
        bx, by = view.ball
        vx, vy = view.ball_velocity
        speed = math.hypot(vx, vy)
        target = (x, y)
        if speed > 0.3:  # the point of the ball's line nearest to us
            ux, uy = vx / speed, vy / speed
            s = max(0.0, (x - bx) * ux + (y - by) * uy)
            target = (bx + s * ux, by + s * uy)
        _, heading = head_towards(th, _angle(target, (bx, by)), view.heads)
        return Result.RUNNING, Action(Motion("point", (target,), heading=heading,
                                             tolerance=0.03))


class Intercept(Behaviour):
    """Run to where the moving ball can be met first (behIntercept); SUCCESS when at it."""

    name = "Intercept"
    timeout = 8.0

    def __init__(self, speed: float = 1.5) -> None:
        super().__init__()
        self.speed = speed

    def step(self, view: View) -> tuple[Result, Action]:
        if view.ball is None:
            return Result.FAILURE, Action(Motion("stop"))
        x, y, th = view.pose
        bx, by = view.ball
        vx, vy = view.ball_velocity
        meet = (bx, by)
        for k in range(1, 31):  # earliest time the robot can be at the ball's future place
            t = 0.1 * k
            p = (bx + vx * t, by + vy * t)
            if _dist(p, (x, y)) <= self.speed * t:
                meet = p
                break
        if _dist(view.ball, (x, y)) < ROBOT_RADIUS + view.field.ball_radius + 0.15:
            return Result.SUCCESS, Action(Motion("stop"))
        _, heading = head_towards(th, _angle((x, y), view.ball), view.heads)
        return Result.RUNNING, Action(Motion("point", (meet,), heading=heading))


class Block(Behaviour):
    """Stand between the ball and the own goal at ``distance`` from the goal (behBlock)."""

    name = "Block"

    def __init__(self, distance: float = 2.5, offset: float = 0.0) -> None:
        super().__init__()
        self.distance, self.offset = distance, offset

    def step(self, view: View) -> tuple[Result, Action]:
        gx, gy = view.own_goal
        ball = view.ball or (0.0, 0.0)
        a = _angle((gx, gy), ball)
        d = min(self.distance, max(0.5, _dist(ball, (gx, gy)) - 0.6))
        px = gx + d * math.cos(a) - self.offset * math.sin(a)
        py = gy + d * math.sin(a) + self.offset * math.cos(a)
        return Result.RUNNING, Action(Motion("point", ((px, py),), heading=facing(view, ball),
                                             tolerance=0.05))


class KeepGoal(Behaviour):
    """The keeper: on an arc before the goal, between the ball (or its path) and the goal."""

    name = "KeepGoal"

    def __init__(self, depth: float = 0.45) -> None:
        super().__init__()
        self.depth = depth

    def step(self, view: View) -> tuple[Result, Action]:
        gx, _ = view.own_goal
        f = view.field
        inward = view.attack_sign  # from the own goal line into the field
        line_x = gx + inward * self.depth
        half = f.goal_width / 2.0
        ball = view.ball or (0.0, 0.0)
        bx, by = ball
        vx, vy = view.ball_velocity
        target_y = by * self.depth / max(self.depth, abs(bx - gx)) if view.ball else 0.0
        if view.ball is not None and vx * -inward > 0.3:  # ball coming: meet its line
            t = (line_x - bx) / vx
            if t > 0:
                target_y = by + vy * t
        target_y = max(-half, min(half, target_y))
        return Result.RUNNING, Action(Motion("point", ((line_x, target_y),),
                                             heading=facing(view, ball), max_speed=2.0,
                                             tolerance=0.03))
