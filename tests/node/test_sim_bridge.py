"""sim_bridge in lockstep through the harness: dynamics, determinism, watchdog, referee, camera."""

from __future__ import annotations

import functools
import hashlib
import itertools
import math
import struct
from typing import Any

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from omni_msgs.msg import (
    GroundTruth,
    KickerCommand,
    KickerState,
    MotorVoltages,
    Placement,
    RefereeCommand,
    RefereeState,
)
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Image, JointState

from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.geometry import RobotParams
from omni_runtime import intra, qos
from omni_runtime.cdr import image_head, joint_state_head, serialized
from omni_runtime.node import stamp_to_sec
from omni_runtime.schedule import frame_due
from omni_runtime.testing import RosHarness
from sim_bridge.node import SimBridgeNode

NS = "/cyan/r1"


class Driver:
    """Answers every robot's joint_states with voltages ``policy(ns, msg)`` (lockstep)."""

    def __init__(self, ros: RosHarness, namespaces: list[str], policy: Any) -> None:
        self.node = ros.add_node(Node, f"driver_{len(ros.nodes)}")
        self.pubs = {ns: self.node.create_publisher(MotorVoltages, f"{ns}/motor_voltages",
                                                    qos.COMMAND) for ns in namespaces}
        self.policy = policy
        for ns in namespaces:
            self.node.create_subscription(JointState, f"{ns}/joint_states",
                                          functools.partial(self._on, ns), qos.SENSOR)

    def _on(self, ns: str, msg: JointState) -> None:
        u = self.policy(ns, msg)
        if u is None:
            return
        out = MotorVoltages(voltages=[float(v) for v in u])
        out.header.stamp = msg.header.stamp
        self.pubs[ns].publish(out)


def _bridge(ros: RosHarness, name: str = "sim", **params: Any) -> SimBridgeNode:
    base: dict[str, Any] = {"camera_rate": 0.0, "referee": False, "markers_rate": 0.0,
                            "lockstep_timeout": 0.5, "start_settle": 0.3}
    base.update(params)
    return ros.add_node(SimBridgeNode, name, parameter_overrides=base)


def _wait_sim(ros: RosHarness, bridge: SimBridgeNode, seconds: float, timeout: float = 120.0
              ) -> None:
    ros.spin_until(lambda: bridge.lockstep.time >= seconds - 1e-9, timeout=timeout,
                   what=f"{seconds} s of sim time",
                   status=lambda: f"at {bridge.lockstep.time:.2f} s")


def test_constant_voltages_of_eq_19_move_the_robot_as_the_dynamics_model(ros: RosHarness) -> None:
    _bridge(ros, robots=[NS], poses=[0.0, 0.0, 0.0], ball=[3.0, 3.0])
    truth = ros.subscribe(GroundTruth, "/sim/ground_truth", qos.STREAM)
    Driver(ros, [NS], lambda ns, m: (0.0, 6.0, -6.0))
    last = truth.wait(lambda m: m.tick == 150, timeout=60.0, what="tick 150").robots[0]
    model = OmniDynamics(RobotParams())
    model.step((0.0, 6.0, -6.0), 1.5)
    expected = math.hypot(model.x, model.y)
    got = math.hypot(last.x, last.y)
    assert abs(got / expected - 1.0) < 0.05, (got, expected)
    assert abs(last.theta) < 0.01


def _run(seed: int, ros: RosHarness, seconds: float = 10.0) -> str:
    """10 s of 8 robots driven by their own (seeded, noisy) encoders; a hash of ground truth.
    A tick waits up to 30 wall s for its commands: with _bridge's 0.5 s, a stall of the test's
    process (seen once, in a serial run of the whole suite) closed a tick without them, and the
    run was no longer the seed's alone."""
    bridge = _bridge(ros, seed=seed, slip_noise=0.02, lockstep_timeout=30.0)
    truth = ros.subscribe(GroundTruth, "/sim/ground_truth", qos.STREAM)

    def policy(ns: str, msg: JointState) -> tuple[float, float, float]:
        a = msg.position
        return (8.0 * math.sin(3.0 * a[0]), 8.0 * math.cos(2.0 * a[1]), 4.0 * math.sin(a[2]))

    driver = Driver(ros, bridge.namespaces, policy)
    truth.wait(lambda m: m.tick >= round(seconds * 100), timeout=120.0, what=f"{seconds} s")
    assert [m.tick for m in truth.messages] == list(range(len(truth.messages))), "ticks lost"
    assert bridge.lockstep.rejected.total() == 0, dict(bridge.lockstep.rejected)
    digest = hashlib.sha256()
    for m in truth.messages:
        if m.tick * 0.01 <= seconds + 1e-9:
            for r in m.robots:
                digest.update(np.array([m.tick, r.x, r.y, r.theta]).tobytes())
    ros.remove_node(bridge)
    ros.remove_node(driver.node)
    return digest.hexdigest()


def test_same_seed_same_ground_truth_other_seed_differs(ros: RosHarness) -> None:
    first = _run(5, ros)
    assert _run(5, ros) == first, "two lockstep runs with the same seed differ"
    assert _run(6, ros) != first, "another seed gave the same run"


def test_watchdog_zeroes_a_silent_robot_after_150_ms(ros: RosHarness) -> None:
    bridge = _bridge(ros, robots=[NS, "/cyan/r2"], poses=[0.0, 0.0, 0.0, 0.0, 2.0, 0.0],
                     ball=[3.0, 3.0], lockstep_timeout=0.01)
    def policy(ns: str, msg: JointState) -> tuple[float, float, float] | None:
        if ns == NS and stamp_to_sec(msg.header.stamp) >= 0.5:
            return None  # r1's controller dies at 0.5 s
        return (0.0, 6.0, -6.0)

    Driver(ros, [NS, "/cyan/r2"], policy)
    truth = ros.subscribe(GroundTruth, "/sim/ground_truth", qos.STREAM)
    _wait_sim(ros, bridge, 1.2)
    assert list(bridge.lockstep.zeroed()) == [NS]
    speed = {m.tick: math.hypot(m.robots[0].vx, m.robots[0].vy) for m in truth.messages}
    # held for 150 ms after the last command (tick 49), then zeroed: the robot coasts to rest
    assert speed[60] > speed[70] and speed[115] < 0.5 * speed[64]


def test_goal_raises_the_score_and_a_kickoff_follows(ros: RosHarness) -> None:
    bridge = _bridge(ros, referee=True, referee_start="play")
    commands = ros.subscribe(RefereeCommand, "/referee/command", qos.STREAM)
    state = ros.subscribe(RefereeState, "/referee/state", qos.LATCHED)
    place = ros.publisher(Placement, "/sim/place")
    Driver(ros, [f"/{t}/r{i}" for t in ("cyan", "magenta") for i in range(1, 5)],
           lambda ns, m: (0.0, 0.0, 0.0))
    kicker = ros.publisher(KickerCommand, "/cyan/r2/kicker_command")
    ros.wait_for_subscribers(place)
    ros.wait_for_subscribers(kicker)
    _wait_sim(ros, bridge, 0.05)  # placements apply at tick boundaries: let the ticks run
    # cyan (attacking +x, the blue goal) kicks from 2 m in front of it, beside the keeper
    for name, x, y in (("cyan/r2", 3.6, 0.6), ("magenta/r1", 5.7, -0.3),
                       ("magenta/r2", 1.0, -3.0), ("magenta/r3", 1.0, 3.0)):
        place.publish(Placement(object=name, x=x, y=y, theta=0.0))
    place.publish(Placement(object="ball", x=3.6 + 0.25 + 0.11 + 0.01, y=0.6))
    _wait_sim(ros, bridge, bridge.lockstep.time + 0.2)
    assert bridge.world.kicker_state("cyan/r2").heads[0].ball_present
    kicker.publish(KickerCommand(head=0, action=KickerCommand.KICK, power=0.6))
    goal = commands.wait(lambda m: m.command == RefereeCommand.GOAL, timeout=60.0,
                         what="GOAL")
    assert goal.team == RefereeCommand.TEAM_CYAN
    kickoff = commands.wait(lambda m: m.command == RefereeCommand.KICKOFF, timeout=60.0,
                            what="KICKOFF after the goal")
    assert kickoff.team == RefereeCommand.TEAM_MAGENTA
    assert kickoff.counter > goal.counter
    s = state.wait(lambda m: m.score_cyan == 1, what="score 1-0")
    assert s.score_magenta == 0


def test_ball_over_the_side_line_is_a_throw_in_for_the_other_team(ros: RosHarness) -> None:
    bridge = _bridge(ros, referee=True, referee_start="play", robots=[NS],
                     poses=[0.0, 3.0, math.pi / 2])
    commands = ros.subscribe(RefereeCommand, "/referee/command", qos.STREAM)
    kicker = ros.publisher(KickerCommand, f"{NS}/kicker_command")
    place = ros.publisher(Placement, "/sim/place")
    Driver(ros, [NS], lambda ns, m: (0.0, 0.0, 0.0))
    ros.wait_for_subscribers(place)
    ros.wait_for_subscribers(kicker)
    _wait_sim(ros, bridge, 0.05)
    # head 0 faces +y; the ball sits in its capture zone; cyan kicks it over the touch line
    place.publish(Placement(object="ball", x=0.0, y=3.0 + 0.25 + 0.11 + 0.01))
    t0 = bridge.lockstep.time
    _wait_sim(ros, bridge, t0 + 0.2)
    assert bridge.world.kicker_state("cyan/r1").heads[0].ball_present
    kicker.publish(KickerCommand(head=0, action=KickerCommand.KICK, power=0.5))
    throw = commands.wait(lambda m: m.command == RefereeCommand.THROWIN, timeout=60.0,
                          what="THROWIN")
    assert throw.team == RefereeCommand.TEAM_MAGENTA
    assert abs(throw.ball_placement.y) < 4.0 and abs(throw.ball_placement.x) < 1.0


def test_images_and_kicker_state_on_the_camera_schedule(ros: RosHarness) -> None:
    bridge = _bridge(ros, robots=[NS], poses=[0.0, 0.0, 0.0], camera_rate=30.0, ball=[1.0, 0.0])
    images = ros.subscribe(Image, f"{NS}/image", qos.IMAGE)
    kicker = ros.subscribe(KickerState, f"{NS}/kicker_state", qos.STATE)
    Driver(ros, [NS], lambda ns, m: (0.0, 0.0, 0.0))
    _wait_sim(ros, bridge, 1.0)
    ros.spin_for(0.2)
    ticks = [round(stamp_to_sec(m.header.stamp) * 100)
             for m in images.messages]
    # (tick 0's image goes out before the test's subscription is matched)
    due = [k for k in range(ticks[0], ticks[-1] + 1)
           if frame_due(k * 0.01, (k - 1) * 0.01 if k else None, 1 / 30)]
    assert ticks == due
    assert len(ticks) >= 28
    img = images.messages[0]
    assert (img.width, img.height, img.encoding, img.step) == (240, 240, "rgb8", 720)
    assert len(img.data) == 240 * 240 * 3
    frame = np.frombuffer(bytes(img.data), np.uint8).reshape(240, 240, 3)
    # the orange ball 1 m ahead: orange pixels to the right of the centre (bearing 0)
    orange = (frame[..., 0] > 200) & (frame[..., 1] > 80) & (frame[..., 1] < 180) \
        & (frame[..., 2] < 80)
    vs, us = np.nonzero(orange)
    assert us.size > 5 and us.mean() > 125 and abs(vs.mean() - 119.5) < 5
    k = kicker.wait_count(1)[0]
    assert len(k.heads) == 3 and math.isclose(k.heads[1].angle, 2 * math.pi / 3)


def test_kicker_state_goes_out_when_it_changes_and_at_the_refresh(ros: RosHarness) -> None:
    refresh, frame = 0.5, 1 / 30
    bridge = _bridge(ros, robots=[NS], poses=[0.0, 0.0, 0.0], camera_rate=30.0, ball=[3.0, 3.0],
                     kicker_refresh=refresh)
    kicker = ros.subscribe(KickerState, f"{NS}/kicker_state", qos.STATE)
    command = ros.publisher(KickerCommand, f"{NS}/kicker_command")
    ros.wait_for_subscribers(command)
    Driver(ros, [NS], lambda ns, m: (0.0, 0.0, 0.0))
    _wait_sim(ros, bridge, 1.6)
    quiet = [(stamp_to_sec(m.header.stamp), m) for m in kicker.messages]
    # charged, no ball, nothing moves: the same state, once per refresh (not 30 a second)
    assert 3 <= len(quiet) <= 5, [t for t, _ in quiet]
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(quiet)]
    assert all(refresh - 1e-6 <= g <= refresh + frame + 1e-6 for g in gaps), gaps
    assert all(m.kicks == 0 and all(h.charged for h in m.heads) for _, m in quiet)
    command.publish(KickerCommand(head=0, action=KickerCommand.KICK, power=0.5))
    _wait_sim(ros, bridge, 2.6)
    ros.spin_for(0.2)
    after = [(stamp_to_sec(m.header.stamp), m) for m in kicker.messages[len(quiet):]]
    fired = [t for t, m in after if m.kicks == 1]
    assert fired, [(t, m.kicks) for t, m in after]
    # head 0 recharges over 2 s: its charge changes every frame, and every frame goes out
    charging = [(t, m.heads[0].charge) for t, m in after if t <= 2.5]
    assert len(charging) >= 20, charging
    assert all(b[0] - a[0] <= frame + 0.01 + 1e-6 and b[1] > a[1]
               for a, b in itertools.pairwise(charging)), charging


def test_bad_commands_are_refused_and_counted(ros: RosHarness) -> None:
    bridge = _bridge(ros, robots=[NS], poses=[0.0, 0.0, 0.0], ball=[2.0, 0.0])
    volts = ros.publisher(MotorVoltages, f"{NS}/motor_voltages")
    kicker = ros.publisher(KickerCommand, f"{NS}/kicker_command")
    place = ros.publisher(Placement, "/sim/place")
    for pub in (volts, kicker, place):
        ros.wait_for_subscribers(pub)
    volts.publish(MotorVoltages(voltages=[math.nan, 0.0, 0.0]))
    kicker.publish(KickerCommand(head=7, action=KickerCommand.KICK, power=0.5))
    kicker.publish(KickerCommand(head=0, action=KickerCommand.KICK, power=math.inf))
    place.publish(Placement(object="nobody", x=0.0, y=0.0))
    place.publish(Placement(object="ball", x=math.nan, y=0.0))
    ros.spin_until(lambda: sum(bridge.rejections.values()) >= 3, what="3 refusals",
                   status=lambda: str(dict(bridge.rejections)))
    Driver(ros, [NS], lambda ns, m: (0.0, 0.0, 0.0))  # placements apply at the next tick
    ros.spin_until(lambda: sum(bridge.rejections.values()) >= 5, what="5 refusals",
                   status=lambda: str(dict(bridge.rejections)))
    assert bridge.rejections[f"{NS}: non-finite voltages"] == 1


def test_realtime_mode_steps_without_commands_and_the_watchdog_zeroes(ros: RosHarness) -> None:
    bridge = _bridge(ros, robots=[NS], poses=[0.0, 0.0, 0.0], ball=[2.0, 0.0], mode="realtime",
                     start_timeout=0.0)
    ros.spin_until(lambda: bridge.lockstep.tick > 30, timeout=30.0, what="30 realtime ticks",
                   status=lambda: f"tick {bridge.lockstep.tick}")
    assert list(bridge.lockstep.zeroed()) == [NS]


@pytest.mark.parametrize("frame_id", ["a", "ab", "abc", "abcd", "cyan/r1/base_link",
                                      "magenta/r12/base_link"])
def test_serialized_encoders_and_images_read_back_as_built(frame_id: str) -> None:
    """The hand-serialized messages (every padding a frame id's length can give) read back,
    through rclpy's own deserialization, as the messages with the same fields."""
    rng = np.random.default_rng(len(frame_id))
    for _ in range(20):
        stamp = Time(sec=int(rng.integers(-2**31, 2**31)), nanosec=int(rng.integers(0, 10**9)))
        angles = tuple(float(v) for v in rng.normal(0.0, 1e3, 3))
        js = deserialize_message(serialized(joint_state_head(frame_id, ("odo1", "odo2", "odo3")),
                                            stamp,
                                            struct.pack("<3d", *angles), b"\0" * 8), JointState)
        assert (js.header.stamp, js.header.frame_id) == (stamp, frame_id)
        assert (list(js.name), tuple(js.position)) == (["odo1", "odo2", "odo3"], angles)
        assert len(js.velocity) == len(js.effort) == 0
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        frame = rng.integers(0, 256, (h, w, 3), np.uint8)
        data = serialized(image_head(frame_id, h, w), stamp, frame.data)
        msg = Image(height=h, width=w, encoding="rgb8", step=w * 3)
        msg.header.stamp, msg.header.frame_id = stamp, frame_id
        msg.data = frame.tobytes()
        assert deserialize_message(data, Image) == msg
        assert len(data) == len(serialize_message(msg))


def test_bridge_serializes_sensors_unless_its_process_delivers_them_itself(ros: RosHarness
                                                                           ) -> None:
    """A bridge whose publishers go to DDS only sends encoders and images serialized; one in a
    process with intra-process delivery sends the messages, which its local subscriptions
    share. Both read the same, after the same steps of the same world."""
    params: dict[str, Any] = {"robots": [NS], "poses": [0.5, -1.0, 0.3], "camera_rate": 30.0,
                              "ball": [1.0, 0.0], "camera_noise": 0.0}
    plain = _bridge(ros, **params)
    intra.enable(ros.context)
    local = _bridge(ros, "sim_local", **params)
    stamp = Time(sec=3, nanosec=250_000_000)
    for bridge in (plain, local):
        bridge.world.set_voltages("cyan/r1", [6.0, -3.0, 2.0])
        bridge.world.step(0.2)
    raw, built = (b._joint_state(NS, "cyan/r1", stamp) for b in (plain, local))
    assert isinstance(raw, bytes) and isinstance(built, JointState)
    assert deserialize_message(raw, JointState) == built
    assert any(abs(v) > 0.01 for v in built.position)
    pose, ball = plain.world.robot_state("cyan/r1"), plain.world.ball_state()
    raw, built = (b._image(NS, "cyan/r1", stamp, pose, {}, ball) for b in (plain, local))
    assert isinstance(raw, bytes) and isinstance(built, Image)
    assert deserialize_message(raw, Image) == built
    assert len(np.unique(np.frombuffer(bytes(built.data), np.uint8))) > 10


def test_clock_is_published_to_readers_and_a_late_reader_gets_the_next_ticks(
        ros: RosHarness) -> None:
    # the simulator publishes /clock only where intra.has_readers (what is not read cannot be
    # seen): a publisher without readers has none, a subscription anywhere makes one
    node = ros.add_node(Node, "talker")
    pub = node.create_publisher(JointState, "/probe", qos.SENSOR)
    assert not intra.has_readers(pub)
    ros.subscribe(JointState, "/probe", qos.SENSOR)
    ros.spin_until(lambda: intra.has_readers(pub), timeout=10.0, what="the reader matched")
    # the simulator ticks with no /clock reader (ground truth read), then one joins
    bridge = _bridge(ros, robots=[NS], poses=[0.0, 0.0, 0.0], ball=[3.0, 3.0])
    truth = ros.subscribe(GroundTruth, "/sim/ground_truth", qos.STREAM)
    Driver(ros, [NS], lambda ns, m: (1.0, 1.0, 1.0))
    truth.wait(lambda m: m.tick >= 20, timeout=60.0, what="tick 20")
    assert not intra.has_readers(bridge._clock_pub)
    clock = ros.subscribe(ClockMsg, "/clock", qos.SENSOR)
    first = clock.wait(lambda m: True, timeout=30.0, what="a /clock after its reader joined")
    assert stamp_to_sec(first.clock) >= 0.2  # a later tick's: none was kept for it
