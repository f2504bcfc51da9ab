"""The Role Engine (chapter 7.2.2): runs the assigned role as a sequence of behaviours.

It initiates a newly assigned role by properly ending the previous one (the old behaviour is
dropped and the robot told to stop before the new role's first behaviour starts), determines the
behaviour the role needs from the robot's state and the AI Core's parameters (shooting distance,
home position, pass target), feeds it to the Behaviour layer tick by tick, watches its result
(success, failure, running) and chooses the next. Chapter 7.3's example is the Attacker:
CatchBall until the ball is held, DribbleBall to the shooting distance, ShootToGoal, and again.

Roles (``omni_msgs/Role``): GoalKeeper, CenterDefence, Defender, Supporter,
CenterFieldSupporter, Attacker and the set-piece roles Kicker, Receiver, Wall, Park.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from role_engine.behaviours import (
    BALL_AT_ROBOT,
    MIN_OPENING,
    Action,
    Behaviour,
    Block,
    CatchBall,
    DribbleBall,
    GoToPosition,
    Intercept,
    KeepGoal,
    Motion,
    Pass,
    Receive,
    Result,
    ShootToGoal,
    View,
    opening,
)

__all__ = ["ROLE_NAMES", "RoleEngine", "RoleParams"]

# omni_msgs/Role ids (kept here so the core does not import ROS).
NONE, GOAL_KEEPER, CENTER_DEFENCE, DEFENDER, SUPPORTER, CENTER_FIELD_SUPPORTER, ATTACKER, \
    KICKER, RECEIVER, WALL, PARK = range(11)
ROLE_NAMES = {NONE: "None", GOAL_KEEPER: "GoalKeeper", CENTER_DEFENCE: "CenterDefence",
              DEFENDER: "Defender", SUPPORTER: "Supporter",
              CENTER_FIELD_SUPPORTER: "CenterFieldSupporter", ATTACKER: "Attacker",
              KICKER: "Kicker", RECEIVER: "Receiver", WALL: "Wall", PARK: "Park"}


@dataclass(frozen=True)
class RoleParams:
    """The parameters that come with a role (``omni_msgs/RoleParameters``)."""

    shooting_distance: float = 3.0
    home: tuple[float, float] | None = None
    pass_target: str = ""
    max_speed: float = 0.0


ATTACK_SUPPORT_AHEAD = 2.0
"""m up the field from a ball a team-mate holds where an attacker waits for the pass."""
TAKE_OVER_DISTANCE = 1.2
"""A non-attacking field player plays a ball this near (m) when no team-mate is nearer."""


PRESSURE_DISTANCE = 1.2
"""m: an opponent this near the held ball is about to touch it, which takes it (most held balls
of a recorded 120 s match were lost so within 0.5 s of the catch)."""
PRESSED_SHOT_DISTANCE = 8.0
"""m from the goal within which a pressed attacker shoots: 8 m/s at power 1 reaches the goal
within about a second."""
PRESSED_MIN_OPENING = math.radians(8.0)
"""The aimable mouth a pressed shot needs (:func:`~role_engine.behaviours.opening`): 8 deg is
it seen square-on from 10.7 m."""


def _pressed(view: View) -> bool:
    """An opponent stands within :data:`PRESSURE_DISTANCE` of the ball this robot holds."""
    ball = view.ball or view.pose[:2]
    return any(math.hypot(o[0] - ball[0], o[1] - ball[1]) < PRESSURE_DISTANCE
               for o in view.opponents)


def _fast_ball(view: View) -> bool:
    return math.hypot(*view.ball_velocity) > 1.0


def _ball_held_by_opponent(view: View) -> bool:
    """An opponent stands at the ball (it dribbles it: its speed is the robot's, not a shot's)."""
    return view.ball is not None and any(
        math.hypot(o[0] - view.ball[0], o[1] - view.ball[1]) < BALL_AT_ROBOT
        for o in view.opponents)


def _first_to_ball(view: View, reach: float) -> bool:
    """The ball is within ``reach`` of this robot and no team-mate is nearer to it."""
    if view.ball is None:
        return False
    bx, by = view.ball
    mine = math.hypot(bx - view.pose[0], by - view.pose[1])
    return mine <= reach and all(math.hypot(bx - mx, by - my) > mine
                                 for mx, my in view.teammates.values())


class RoleEngine:
    """One robot's role and its running behaviour; :meth:`tick` gives the action of this tick."""

    def __init__(self, planner: Any = None) -> None:
        self.role = NONE
        self.params = RoleParams()
        self.behaviour: Behaviour | None = None
        self.result = Result.RUNNING
        self.planner = planner
        self._ending = False

    def assign(self, role: int, params: RoleParams) -> None:
        """Take a new role (or new parameters); ends the old role properly."""
        if role not in ROLE_NAMES:
            raise ValueError(f"role id {role} is not one of {sorted(ROLE_NAMES)}")
        if role != self.role:
            self.behaviour = None
            self._ending = self.role != NONE  # one tick of "stop" ends the old role
            self.result = Result.RUNNING
        self.role, self.params = role, params

    @property
    def behaviour_name(self) -> str:
        return self.behaviour.name if self.behaviour is not None else ""

    def tick(self, view: View) -> Action:
        if self._ending:
            self._ending = False
            return Action(Motion("stop"))
        if self.role == NONE:
            return Action(Motion("stop"))
        self.behaviour = self._choose(view)
        self.result, action = self.behaviour.tick(view)
        return action

    # -- the roles: which behaviour now -----------------------------------------------------
    def _choose(self, view: View) -> Behaviour:
        role, p = self.role, self.params
        current = self.behaviour
        mate_has_it = view.mate_with_ball is not None and not view.has_ball
        if role in (ATTACKER, KICKER) and mate_has_it:
            # a team-mate holds the ball: a touch would take it from the team-mate (the
            # simulator's and the referees' rule), so the attacker runs ahead to be passed to
            return self._support(view, current, ahead=ATTACK_SUPPORT_AHEAD)
        if role in (ATTACKER, KICKER):
            return self._attack(view, current, with_pass=role == KICKER)
        if role in (CENTER_DEFENCE, DEFENDER, SUPPORTER) and not mate_has_it and (
                view.has_ball or _first_to_ball(view, TAKE_OVER_DISTANCE)):
            # Chapter 7.2.2: the Role Engine picks the behaviour the situation needs. A field
            # player that holds the ball, or is the team's nearest to a ball within reach, plays
            # it (2 against 1 where the opponent has one chaser) and goes back to its post after.
            return self._attack(view, current, with_pass=False)
        if role == GOAL_KEEPER:
            if view.has_ball:
                return self._keep(current, ShootToGoal, ShootToGoal)  # clear it forward
            return self._keep(current, KeepGoal, KeepGoal)
        if role == CENTER_DEFENCE:
            return self._keep(current, Block, lambda: Block(2.5))
        if role == DEFENDER:
            side = 1.0 if (view.ball or (0.0, 0.0))[1] < 0 else -1.0
            return self._keep(current, Block, lambda: Block(3.5, offset=side * 1.0))
        if role == WALL:
            return self._keep(current, Block, lambda: Block(4.0))
        if role == RECEIVER and view.ball is not None and _fast_ball(view):
            return self._keep(current, Receive, Receive)
        if role == SUPPORTER:
            return self._support(view, current, ahead=-1.5)
        home = p.home or (-view.attack_sign * 2.0, 0.0)
        return self._keep(current, GoToPosition,
                          lambda: GoToPosition(home, face_ball=True, planner=self.planner,
                                               hold=role != PARK))

    def _attack(self, view: View, current: Behaviour | None, with_pass: bool) -> Behaviour:
        """Chapter 7.3's attacker: CatchBall until held, DribbleBall to the shooting distance,
        ShootToGoal (a Kicker with a pass target passes instead); Intercept a fast ball. Within
        the shooting distance but beside the goal (:data:`~role_engine.behaviours.MIN_OPENING`)
        it dribbles on, round to the goal's front. Departures from the chapter's sequence, for
        the simulator's rule that a touch takes a held ball: with an opponent at the ball
        (:func:`_pressed`) it shoots from up to :data:`PRESSED_SHOT_DISTANCE`, and a shot once
        begun is not broken off for a dribble while it runs."""
        p = self.params
        if view.has_ball:
            to_goal = math.hypot(view.opponent_goal[0] - view.pose[0],
                                 view.opponent_goal[1] - view.pose[1])
            mouth = opening(view)
            near = to_goal <= p.shooting_distance and mouth >= MIN_OPENING
            # pressed: shoot from farther out rather than lose the ball to the touch
            pressed = _pressed(view) and to_goal <= PRESSED_SHOT_DISTANCE \
                and mouth >= PRESSED_MIN_OPENING
            if with_pass and p.pass_target and p.pass_target in view.teammates:
                return self._keep(current, Pass, lambda: Pass(p.pass_target))
            if near or pressed or (isinstance(current, ShootToGoal)
                                   and self.result is Result.RUNNING):
                return self._keep(current, ShootToGoal, ShootToGoal)  # a shot begun goes on
            return self._keep(current, DribbleBall,
                              lambda: DribbleBall(distance=p.shooting_distance))
        if view.ball is not None and _fast_ball(view) and not _ball_held_by_opponent(view):
            return self._keep(current, Intercept, Intercept)
        return self._keep(current, CatchBall, CatchBall)

    def _support(self, view: View, current: Behaviour | None, ahead: float) -> Behaviour:
        """Stand ``ahead`` m up the field from the ball (behind it when negative) and 2 m to
        the side with more room, facing the ball; Receive a fast one."""
        if view.ball is not None and _fast_ball(view):
            return self._keep(current, Receive, Receive)
        ball = view.ball or (0.0, 0.0)
        f = view.field
        side = -1.0 if ball[1] > 0 else 1.0
        x = max(-f.half_length + 0.5, min(f.half_length - 0.5,
                                           ball[0] + view.attack_sign * ahead))
        spot = (x, max(-3.0, min(3.0, ball[1] + side * 2.0)))
        return GoToPosition(spot, face_ball=True, planner=self.planner, hold=True)

    def _keep(self, current: Behaviour | None, kind: type, make: Any) -> Behaviour:
        """The running behaviour if it is already of ``kind`` and running, else a new one."""
        if current is not None and isinstance(current, kind) and self.result is Result.RUNNING:
            return current
        behaviour: Behaviour = make()
        return behaviour
