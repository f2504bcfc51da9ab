"""A team at a venue (omni_bringup.venue): a stranger on the same network, a cut radio (issue 9).

Hosts are network namespaces on one bridge: the ground station (world model, AI Core), two
robots (model bridge for the motors, odometry, control, Role Engine, probe) and, on each, its team
link, the only process that joins the radio domain; and a stranger. The stranger publishes, on
the radio domain and on the robots' local domain id, plain messages on every robot topic name
(motor voltages, motion goal, kick and kicker commands, role assignment, game state, team world
model) and envelopes it forged, left untagged, signed with its own key or recorded and replayed.
Then one robot's link is cut for 10 s and restored.

Run as a script, this file is the stranger's process body (``stranger``), so that the test owns
every process it starts.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

MARK_V = 7.654321  # the stranger's motor voltage
MARK_GOAL = 987654  # the stranger's motion goal id
MARK_SEQ = 4_000_000_000  # the stranger's role assignment sequence
MARK_X = 5.4321  # the stranger's poses and local worlds, m
ROBOTS = ("r1", "r2")
CUT = 10.0  # s


# -- the stranger's process body ----------------------------------------
def _stranger(radio_domain: int, local_domain: int, key_out: str, seconds: float,
              peers: str) -> None:
    """A laptop on the venue network: it hears everything and tries everything; on the local
    domain it also names the robots' addresses as static peers (``peers``), in case their
    local processes listened beyond localhost."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"  # it reaches out, not just home
    for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        os.environ.pop(var, None)  # nor is it held to loopback as the team's hosts are
    import rclpy
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from omni_msgs.msg import (
        GameState,
        KickerCommand,
        KickRequest,
        LocalWorld,
        MotionGoal,
        MotorVoltages,
        Role,
        RoleAssignment,
        RoleAssignmentEntry,
        SignedEnvelope,
        TeamWorldModel,
    )
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.serialization import serialize_message

    from omni_runtime import qos
    from omni_runtime.executor import LeanExecutor
    from team_link.core import Signer, generate_key
    from team_link.node import envelope_from_msg, envelope_msg
    from team_link.radio import RADIO, radio_topics

    park = RoleAssignment(team="cyan", sequence=MARK_SEQ, assignments=[
        RoleAssignmentEntry(robot=r, role=Role(id=Role.PARK)) for r in ROBOTS])
    plain: list[tuple[type, str, Any, Any]] = [
        (RoleAssignment, "/cyan/role_assignment", park, qos.LATCHED),
        (GameState, "/cyan/game_state", GameState(team="cyan", state=3), qos.LATCHED),
        (TeamWorldModel, "/cyan/team_world_model", TeamWorldModel(team="cyan"), qos.STATE)]
    pose = PoseWithCovarianceStamped()
    pose.header.frame_id = "field"
    pose.pose.pose.position.x = MARK_X
    pose.pose.pose.orientation.w = 1.0
    for robot in ROBOTS:
        ns = f"/cyan/{robot}"
        goal = MotionGoal(goal_id=MARK_GOAL, type=MotionGoal.VELOCITY, max_speed=3.0)
        plain += [
            (MotorVoltages, f"{ns}/motor_voltages", MotorVoltages(voltages=[MARK_V] * 3),
             qos.COMMAND),
            (MotionGoal, f"{ns}/motion_goal", goal, qos.LATCHED),
            (KickRequest, f"{ns}/kick_request", KickRequest(request_id=MARK_GOAL, power=1.0),
             qos.COMMAND),
            (KickerCommand, f"{ns}/kicker_command", KickerCommand(), qos.COMMAND),
            (PoseWithCovarianceStamped, f"{ns}/pose", pose, qos.SENSOR),
            (LocalWorld, f"{ns}/local_world", LocalWorld(team="cyan", robot=robot, pose=pose.pose,
                                                         pose_confidence=1.0), qos.STATE)]
    contexts, nodes, executors, pubs = [], [], [], []
    for domain in (radio_domain, local_domain):
        if domain == local_domain:
            os.environ["ROS_STATIC_PEERS"] = peers  # rcl reads it when the context starts
        ctx = Context()
        rclpy.init(args=["stranger"], context=ctx, domain_id=domain)
        node = Node(f"stranger_{domain}", context=ctx)
        contexts.append(ctx)
        nodes.append(node)
        ex = LeanExecutor(context=ctx)
        ex.add_node(node)
        executors.append(ex)
        pubs += [(node.create_publisher(t, name, q), m) for t, name, m, q in plain]
    down, up = radio_topics("cyan")
    radio = nodes[0]
    forge_down = radio.create_publisher(SignedEnvelope, down, RADIO)
    forge_up = radio.create_publisher(SignedEnvelope, up, RADIO)
    heard: dict[str, list[Any]] = {down: [], up: []}
    mine: set[tuple[Any, ...]] = set()  # it hears its own envelopes too: never re-forge those

    def ident(m: Any) -> tuple[Any, ...]:
        return (m.sender, m.sequence, bytes(m.tag), bytes(m.payload))

    def hear(topic: str) -> Any:
        return lambda m: None if ident(m) in mine else heard[topic].append(m)

    def send(topic: str, m: Any) -> None:
        mine.add(ident(m))
        (forge_down if topic == down else forge_up).publish(m)

    radio.create_subscription(SignedEnvelope, down, hear(down), RADIO)
    radio.create_subscription(SignedEnvelope, up, hear(up), RADIO)
    own = Signer(generate_key(), "cyan/ground")
    sent = {"plain": 0, "replayed": 0, "forged": 0, "untagged": 0, "own key": 0, "heard": 0}
    stop = [time.monotonic() + seconds]
    signal.signal(signal.SIGINT, lambda *_: stop.append(0.0))  # the test ends the attack
    while time.monotonic() < min(stop):
        for ex in executors:
            ex.spin_once(timeout_sec=0.02)
        for pub, msg in pubs:
            pub.publish(msg)
            sent["plain"] += 1
        for topic, got in heard.items():  # replay what was just heard, then forge from it
            sent["heard"] += len(got)
            for msg in got[-2:]:
                send(topic, msg)
                sent["replayed"] += 1
                env = envelope_from_msg(msg)
                forged = envelope_msg(env)
                forged.payload = list(serialize_message(park))
                send(topic, forged)
                untagged = envelope_msg(env)
                untagged.tag = []
                send(topic, untagged)
                sent["forged"] += 1
                sent["untagged"] += 1
            got.clear()
        send(down, envelope_msg(own.seal("/cyan/role_assignment",
                                         "omni_msgs/msg/RoleAssignment",
                                         serialize_message(park))))
        sent["own key"] += 1
        time.sleep(0.03)
    Path(key_out).write_text(json.dumps(sent))
    for node, ctx in zip(nodes, contexts, strict=True):
        node.destroy_node()
        ctx.try_shutdown()




@pytest.fixture
def venue(tmp_path: Path) -> Iterator[Any]:
    from omni_bringup.venue import Venue, venue_problem
    from omni_runtime.testing import domain_for_test

    problem = venue_problem()
    if problem:
        pytest.fail(f"{problem}; run the suite as root on a machine with ip")
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_for_test())}
    with Venue(tmp_path, f"ln{os.getpid() % 100000}", env) as v:  # unique per test process
        yield v


def _link_values(venue: Any, host: str) -> list[dict[str, str]]:
    """The diagnostics values of ``host``'s team link (``/cyan/team_link`` on the ground), in
    the order they came."""
    name = "/cyan/team_link" if host == "ground" else f"/cyan/{host}/team_link"
    return [r["values"] for r in venue.records(host, "link") if r["name"] == name]


def _rejected(values: dict[str, str]) -> dict[str, int]:
    return {k[len("rejected: "):]: int(v) for k, v in values.items()
            if k.startswith("rejected: ")}


@pytest.mark.dds
def test_venue_stranger_and_radio_cut(venue: Any, tmp_path: Path) -> None:
    from omni_msgs.msg import Role

    from omni_runtime.testing import domain_for_test
    from team_link.core import generate_key, write_key

    radio = domain_for_test()
    key = tmp_path / "cyan.key"
    write_key(key, generate_key())
    venue.start_team("cyan", ROBOTS, key, radio)
    venue.add_host("stranger")
    local = venue.env["ROS_DOMAIN_ID"]
    venue.start("stranger", "stranger", [__file__, "stranger", str(radio), local,
                                         str(tmp_path / "stranger.json"), "60",
                                         ";".join(venue.address(r) for r in ROBOTS)])

    def both_active() -> bool:
        return any(m["active"] == list(ROBOTS) for m in venue.records("ground", "model"))

    venue.wait(both_active, 120, "the team world model with both robots, through the links",
               lambda: f"ground saw {venue.records('ground', 'model')[-3:]}")
    def assigned(robot: str) -> list[dict[str, int]]:
        return [r["roles"] for r in venue.records(robot, "roles") if len(r["roles"]) == 2]

    venue.wait(lambda: all(assigned(r) for r in ROBOTS), 15,
               "a role assignment for both robots on each robot's localhost")
    # the stranger has been at it since its host came up; what it replays and forges it has
    # heard first, which on a loaded machine can take a while (seen: none of it had reached
    # r2 after a fixed 3 s, in a run of the whole suite): until each robot's link has
    # rejected some of every kind (at most 60 s). The links' diagnostics come once a second, so
    # the last one can predate what the world model already showed (a CI run failed on a
    # ground diagnostics that had accepted from r2 but not yet from r1): until each link's
    # latest also counts an envelope accepted from every peer it hears
    reasons = ("forged", "replayed", "wrong key", "untagged")
    plain_world = "untagged: plain omni_msgs/msg/LocalWorld on the radio"

    def all_kinds_rejected() -> bool:
        for robot in ROBOTS:
            links = _link_values(venue, robot)
            if not links or any(_rejected(links[-1]).get(k, 0) < 1 for k in reasons):
                return False
            if "accepted from cyan/ground" not in links[-1]:
                return False
        ground = _link_values(venue, "ground")
        return bool(ground) and _rejected(ground[-1]).get(plain_world, 0) >= 1 and all(
            f"accepted from cyan/{r}" in ground[-1] for r in ROBOTS)

    venue.wait(all_kinds_rejected, 60, "every kind of the stranger's messages rejected and "
               "every peer's envelopes accepted",
               lambda: f"r2's link: {venue.records('r2', 'link')[-1:]}, ground's: "
                       f"{_link_values(venue, 'ground')[-1:]}")

    # (a) the stranger moved no motor and changed no role
    venue.stop("stranger")
    sent = json.loads((tmp_path / "stranger.json").read_text())
    assert sent["replayed"] > 0 and sent["plain"] > 0 and sent["heard"] > 0, sent
    for robot in ROBOTS:
        volts = [r["v"] for r in venue.records(robot, "volts")]
        assert volts, f"{robot}: no motor voltages on its localhost"
        assert all(math.isfinite(v) and abs(v - MARK_V) > 1e-6 for vs in volts for v in vs)
        assert all(r["id"] != MARK_GOAL for r in venue.records(robot, "goal"))
        roles = venue.records(robot, "roles")
        assert all(r["seq"] != MARK_SEQ and set(r["roles"].values()) != {10} for r in roles)
        assert all(abs(r["x"] - MARK_X) > 1e-6 for r in venue.records(robot, "pose"))
        links = _link_values(venue, robot)
        assert links, f"{robot}: no diagnostics of its team link"
        rejected = _rejected(links[-1])
        for reason in reasons:
            assert rejected.get(reason, 0) >= 1, f"{robot}: {reason} not counted: {links[-1]}"
        assert any(k.startswith("untagged: plain") for k in rejected), links[-1]
        accepted_from = {k for k in links[-1] if k.startswith("accepted from")}
        assert accepted_from == {"accepted from cyan/ground"}, links[-1]
    ground_link = _link_values(venue, "ground")
    assert ground_link and _rejected(ground_link[-1]).get(plain_world, 0) >= 1, ground_link[-1:]
    assert {k for k in ground_link[-1] if k.startswith("accepted from")} == {
        f"accepted from cyan/{r}" for r in ROBOTS}
    assert all(MARK_X not in r["xs"] for r in venue.records("ground", "model"))

    # (b) cut the link of a robot that is not the keeper (it chases the ball) for 10 s
    roles = assigned("r1")[-1]
    cut = next(r for r in ROBOTS if roles[r] != Role.GOAL_KEEPER)
    other = next(r for r in ROBOTS if r != cut)
    before = venue.records(cut, "status")
    assert before, f"{cut} reported no role status before the cut"
    role = before[-1]["role"]
    cut_at = time.time()
    venue.link(cut, up=False)
    time.sleep(CUT)
    back_at = time.time()  # before the link is up: what came earlier came through none
    venue.link(cut, up=True)
    venue.wait(lambda: any(cut in m["active"] and m["stamp"] > back_at
                           for m in venue.records("ground", "model")), 8,
               f"{cut} back in the team world model")
    assert not venue.dead(), venue.dead()

    ground = venue.records("ground", "model")
    # published during the cut (by when they arrived: on the link's return the kernel sends
    # the envelopes it held for want of an ARP answer, stamped during the cut)
    during = [m for m in ground if cut_at + 2.0 < m["t"] < back_at]
    assert during and all(m["active"] == [other] for m in during), \
        f"the team did not age {cut} out while its link was cut"
    first_back = min(m["stamp"] for m in ground if m["stamp"] > back_at and cut in m["active"])
    assert first_back - back_at < 2.0, f"{cut} back after {first_back - back_at:.2f} s (stamps)"
    alone = [r for r in venue.records(cut) if cut_at + 1.0 < r["t"] < back_at]
    volts = [r["v"] for r in alone if r["kind"] == "volts"]
    assert len(volts) > 50, f"{cut} published {len(volts)} voltage messages during the cut"
    assert all(math.isfinite(v) for vs in volts for v in vs)
    path = [(r["x"], r["y"]) for r in alone if r["kind"] == "pose"]
    travelled = sum(math.dist(a, b) for a, b in itertools.pairwise(path))
    assert travelled > 0.5, f"{cut} moved {travelled:.2f} m during the cut"
    own_view = [r for r in alone if r["kind"] == "model"]
    assert own_view and all(r["active"] == [cut] for r in own_view), \
        f"{cut}'s Role Engine got no own-view world model during the cut"
    assert all(r["role"] == role for r in alone if r["kind"] == "status")
    assert not [r for r in alone if r["kind"] == "roles"], "a role assignment crossed a cut link"


if __name__ == "__main__":
    if sys.argv[1:2] != ["stranger"]:
        raise SystemExit(f"usage: {sys.argv[0]} stranger RADIO LOCAL OUT SECONDS PEERS")
    _stranger(int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], float(sys.argv[5]), sys.argv[6])
