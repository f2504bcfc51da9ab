"""World-model node through the harness: local worlds in, one team world model per stamp out."""

from __future__ import annotations

import math
from typing import Any

from omni_msgs.msg import LocalWorld, TeamWorldModel, WorldObject

from omni_runtime import qos
from omni_runtime.convert import yaw_to_quaternion
from omni_runtime.node import sec_to_stamp, stamp_to_sec
from omni_runtime.testing import Inbox, RosHarness
from world_model.node import WorldModelNode

NS = "/cyan"
ROBOTS = ("r1", "r2", "r3", "r4")
HOME = {"r1": (-4.0, 0.0), "r2": (-1.0, 2.0), "r3": (-1.0, -2.0), "r4": (1.0, 0.0)}
DT = 1.0 / 30.0


def _object(kind: int, x: float, y: float, sigma: float = 0.05) -> WorldObject:
    o = WorldObject(kind=kind, covariance=[sigma**2, 0.0, 0.0, sigma**2], confidence=0.9)
    o.position.x, o.position.y = x, y
    return o


def local_world(robot: str, t: float, *, ball: tuple[float, float] | None = (2.0, 1.0),
                obstacles: tuple[tuple[float, float], ...] = ((3.0, -1.0),),
                frame: str = "field", team: str = "cyan", name: str | None = None
                ) -> LocalWorld:
    x, y = HOME[robot]
    msg = LocalWorld(team=team, robot=name or robot, pose_confidence=0.9)
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = frame
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = yaw_to_quaternion(0.0)
    cov = [0.0] * 36
    cov[0] = cov[7] = 0.01
    cov[35] = 0.001
    msg.pose.covariance = cov
    if ball is not None:
        msg.ball, msg.ball_visible = _object(WorldObject.BALL, *ball), True
    msg.obstacles = [_object(WorldObject.OPPONENT, ox, oy) for ox, oy in obstacles]
    return msg


def _setup(ros: RosHarness, **params: Any) -> tuple[WorldModelNode, dict[str, Any],
                                                     Inbox[TeamWorldModel]]:
    node = ros.add_node(WorldModelNode, "world_model", namespace=NS,
                        parameter_overrides=params)
    pubs = {r: ros.publisher(LocalWorld, f"{NS}/{r}/local_world", qos.STATE) for r in ROBOTS}
    inbox = ros.subscribe(TeamWorldModel, f"{NS}/team_world_model", qos.STATE)
    for pub in pubs.values():
        ros.wait_for_subscribers(pub)
    ros.wait_for_publishers(f"{NS}/team_world_model")
    return node, pubs, inbox


def _t(msg: TeamWorldModel) -> float:
    return stamp_to_sec(msg.header.stamp)


def _model_of(inbox: Inbox[TeamWorldModel], t: float) -> TeamWorldModel:
    """Wait for the model stamped ``t``."""
    stamp = sec_to_stamp(t)
    return inbox.wait(lambda m: m.header.stamp == stamp, what=f"the model stamped {t:.4f} s")


def _await_rejections(ros: RosHarness, node: WorldModelNode, n: int) -> None:
    ros.spin_until(lambda: sum(node.rejections.values()) >= n, what=f"{n} rejections",
                   status=lambda: str(dict(node.rejections)))


def test_four_local_worlds_in_one_team_model_out_per_stamp(ros: RosHarness) -> None:
    node, pubs, inbox = _setup(ros)
    n = 8
    for k in range(n):
        for r in ROBOTS:
            pubs[r].publish(local_world(r, k * DT))
        _model_of(inbox, k * DT)
    ros.spin_for(0.2)
    msgs = inbox.messages
    assert [m.header.stamp for m in msgs] == [sec_to_stamp(k * DT) for k in range(n)], \
        "not exactly one model per stamp, in order"
    for m in msgs:  # each went out once the four reports of its stamp were in, not before
        assert all(r.last_report == m.header.stamp for r in m.robots), m.robots
    last = msgs[-1]
    assert last.header.frame_id == "field" and last.team == "cyan"
    assert [r.name for r in last.robots] == list(ROBOTS)
    assert all(r.active for r in last.robots)
    assert (last.robots[0].x, last.robots[0].y) == HOME["r1"]
    assert last.ball_known and last.ball.kind == WorldObject.BALL
    assert math.hypot(last.ball.position.x - 2.0, last.ball.position.y - 1.0) < 0.05
    assert len(last.opponents) == 1, "four robots' sightings of one opponent are one opponent"
    o = last.opponents[0]
    assert o.kind == WorldObject.OPPONENT and o.id > 0 and o.confidence > 0.5
    assert math.hypot(o.position.x - 3.0, o.position.y + 1.0) < 0.05
    assert not node.rejections


def test_a_silent_robot_ages_out_in_the_message(ros: RosHarness) -> None:
    node, pubs, inbox = _setup(ros, age_out=0.3)
    for k in range(3):
        for r in ROBOTS:
            pubs[r].publish(local_world(r, k * DT))
        _model_of(inbox, k * DT)
    # r4 falls silent at tick 3; each tick's model then goes out when the next tick begins,
    # until r4 is no longer awaited (0.3 s after its last report)
    for k in range(3, 20):
        for r in ROBOTS[:3]:
            pubs[r].publish(local_world(r, k * DT))
        _model_of(inbox, (k - 1) * DT)  # out when tick k begins
    last = _model_of(inbox, 19 * DT)  # out without waiting for r4
    r4 = last.robots[3]
    assert r4.name == "r4" and not r4.active and r4.confidence == 0.0
    assert r4.last_report == sec_to_stamp(2 * DT)
    assert all(r.active for r in last.robots[:3]) and last.ball_known
    early = next(m for m in inbox.messages if m.header.stamp == sec_to_stamp(4 * DT))
    assert early.robots[3].active, "r4 is active until the age-out has passed"
    # r4 reports again (first, so that tick 20 waits for it as well)
    pubs["r4"].publish(local_world("r4", 20 * DT))
    ros.spin_until(lambda: (node.core.last_stamp("r4") or 0.0) > 19.5 * DT,
                   what="r4's report")
    for r in ROBOTS[:3]:
        pubs[r].publish(local_world(r, 20 * DT))
    back = _model_of(inbox, 20 * DT)
    assert back.robots[3].active and back.robots[3].last_report == sec_to_stamp(20 * DT)
    stamps = [_t(m) for m in inbox.messages]
    assert stamps == sorted(set(stamps)), "a stamp published twice or out of order"


def test_garbage_is_refused_counted_and_leaves_the_model(ros: RosHarness) -> None:
    node, pubs, inbox = _setup(ros)
    for k in range(3):
        for r in ROBOTS:
            pubs[r].publish(local_world(r, k * DT))
        _model_of(inbox, k * DT)
    before = node.core.model
    t = 3 * DT
    nan_pose = local_world("r1", t)
    nan_pose.pose.pose.position.x = math.nan
    inf_ball = local_world("r2", t)
    inf_ball.ball.position.y = math.inf
    bad_kind = local_world("r3", t)
    bad_kind.obstacles[0].kind = 9
    bad_conf = local_world("r4", t)
    bad_conf.pose_confidence = 2.0
    garbage = [
        ("r1", nan_pose), ("r2", inf_ball), ("r3", bad_kind), ("r4", bad_conf),
        ("r1", local_world("r1", t, frame="cyan/r1/odom")),
        ("r1", local_world("r1", t, team="magenta")),
        ("r1", local_world("r1", t, name="r9")),  # unknown robot
        ("r1", local_world("r1", t, name="r2")),  # another robot's topic
        ("r2", local_world("r2", 1 * DT)),  # older than r2's last
        ("r3", local_world("r3", 2 * DT)),  # as old as r3's last
    ]
    for i, (robot, msg) in enumerate(garbage):
        pubs[robot].publish(msg)  # one at a time: STATE keeps only the newest two
        _await_rejections(ros, node, i + 1)
    ros.spin_for(0.2)
    assert len(inbox.messages) == 3, "refused input produced a model"
    assert node.core.model is before, "refused input changed the model"
    assert len(node.rejections) >= 8, f"reasons not told apart: {dict(node.rejections)}"
    # good input still works afterwards
    for r in ROBOTS:
        pubs[r].publish(local_world(r, t))
    good = _model_of(inbox, t)
    assert good.ball_known and len(good.opponents) == 1
    assert sum(node.rejections.values()) == len(garbage)
