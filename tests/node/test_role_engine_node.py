"""Role Engine node through the harness: role and world in, motion goals and kicks out."""

from __future__ import annotations

import math

from geometry_msgs.msg import PoseWithCovarianceStamped
from omni_msgs.msg import (
    KickerState,
    KickRequest,
    MotionGoal,
    Role,
    RoleAssignment,
    RoleAssignmentEntry,
    RoleParameters,
    RoleStatus,
    TeamWorldModel,
)

from omni_runtime import qos
from omni_runtime.convert import yaw_to_quaternion
from omni_runtime.node import sec_to_stamp
from omni_runtime.testing import RosHarness
from role_engine.node import RoleEngineNode

NS = "/cyan/r1"


def _pose(x: float, y: float, th: float) -> PoseWithCovarianceStamped:
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = "field"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = yaw_to_quaternion(th)
    return msg


def _world(t: float, ball: tuple[float, float]) -> TeamWorldModel:
    msg = TeamWorldModel(team="cyan", ball_known=True)
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = "field"
    msg.ball.position.x, msg.ball.position.y = ball
    return msg


def test_attacker_goes_for_the_ball_then_shoots(ros: RosHarness) -> None:
    node = ros.add_node(RoleEngineNode, "role_engine", namespace=NS)
    roles = ros.publisher(RoleAssignment, "/cyan/role_assignment", qos.LATCHED)
    world = ros.publisher(TeamWorldModel, "/cyan/team_world_model", qos.STATE)
    pose = ros.publisher(PoseWithCovarianceStamped, f"{NS}/pose", qos.SENSOR)
    kicker = ros.publisher(KickerState, f"{NS}/kicker_state", qos.STATE)
    goals = ros.subscribe(MotionGoal, f"{NS}/motion_goal", qos.LATCHED)
    kicks = ros.subscribe(KickRequest, f"{NS}/kick_request")
    status = ros.subscribe(RoleStatus, f"{NS}/role_status", qos.STATE)
    for pub in (roles, world, pose, kicker):
        ros.wait_for_subscribers(pub)
    roles.publish(RoleAssignment(team="cyan", sequence=4, assignments=[RoleAssignmentEntry(
        robot="r1", role=Role(id=Role.ATTACKER),
        parameters=RoleParameters(shooting_distance=3.0))]))
    pose.publish(_pose(0.0, 0.0, 0.0))
    kicker.publish(KickerState(ball_head=KickerState.NO_HEAD))
    ros.spin_for(0.3)
    world.publish(_world(0.1, (2.0, 1.0)))
    g = goals.wait(lambda m: m.type == MotionGoal.POINT, what="a motion goal to the ball")
    assert g.heading_mode == MotionGoal.HEADING_FIXED
    target = (g.waypoints[0].x, g.waypoints[0].y)
    assert math.hypot(target[0] - 2.0, target[1] - 1.0) < 0.5  # short of the ball
    s = status.wait(lambda m: m.behaviour == "CatchBall")
    assert s.role.id == Role.ATTACKER and s.assignment_sequence == 4
    # the ball is held, 2.5 m from the goal at +x: shoot
    pose.publish(_pose(3.5, 0.3, 0.0))
    kicker.publish(KickerState(ball_head=0, kicks=0))
    ros.spin_for(0.3)
    world.publish(_world(0.2, (3.86, 0.3)))
    k = kicks.wait(what="a kick request")
    assert k.mode == KickRequest.KICK and k.power > 0.9
    y_at_goal = 0.3 + math.tan(k.direction) * (6.0 - 3.5)
    assert abs(y_at_goal) < 1.0
    assert status.wait(lambda m: m.behaviour == "ShootToGoal").role.id == Role.ATTACKER
    # garbage: a NaN ball is refused
    world.publish(_world(0.3, (math.nan, 0.0)))
    ros.spin_until(lambda: sum(node.rejections.values()) >= 1, what="a refusal")
    # the ball lost: the behaviour wants no kick any more, and the request is cancelled once
    kicker.publish(KickerState(ball_head=KickerState.NO_HEAD, kicks=0))
    ros.spin_for(0.3)
    world.publish(_world(0.4, (2.0, 0.3)))
    cancel = kicks.wait(lambda m: m.mode == KickRequest.CANCEL, what="the kick cancelled")
    assert cancel.request_id > k.request_id
    world.publish(_world(0.5, (2.0, 0.3)))
    ros.spin_for(0.3)
    assert sum(m.mode == KickRequest.CANCEL for m in kicks.messages) == 1
