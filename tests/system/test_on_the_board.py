"""The robot's node stack on the motor board instead of the simulator: ``omni-board-emulator`` in
its own process on a pseudo-terminal, the stack of :func:`~omni_bringup.stack.real_robot_stack`
(driver, odometry, localization on odometry alone, control) drives the chapter's 1 m line in real
time. Measured on the emulator's own ground truth, it stays within the tolerances the lockstep
simulator test asserts (tests/system/test_motion_loop.py). With a camera node playing a video,
vision and localization correct a wrong start pose.
(``omni-calibrate --plant board`` on the emulator is a bench, bench/bench_board.py: in real time
its fit depends on the machine's load.)"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

from geometry_msgs.msg import PoseWithCovarianceStamped
from omni_msgs.msg import MotionGoal, MotionStatus, Waypoint

from motor_board.emulator import spawn, stop
from omni_bringup.stack import real_robot_stack
from omni_camera.source import write_video
from omni_runtime import qos
from omni_runtime.field import FieldGeometry
from omni_runtime.process import load_class
from omni_runtime.testing import RosHarness
from omni_vision.mirror import MirrorModel
from sim_bridge.camera import OmniCameraRenderer

NS = "/cyan/r1"
START = (-0.5, 0.0, 0.0)
SEEN = (1.0, -1.5, 0.4)  # the camera test's pose: off the field's axes


def test_one_metre_line_through_the_driver_against_the_emulator(
        ros: RosHarness, tmp_path: Path) -> None:
    link, log = tmp_path / "board", tmp_path / "truth.jsonl"
    emulator = spawn(link, "--pose", *(str(v) for v in START), "--truth-log", str(log),
                     env=ros.env())
    try:
        nodes = {spec.name: ros.add_node(load_class(spec.cls), spec.name,
                                         namespace=spec.namespace,
                                         parameter_overrides=spec.parameters)
                 for spec in real_robot_stack(NS, str(link), START)}
        assert set(nodes) == {"motor_board", "odometry", "control", "localization"}
        status = ros.subscribe(MotionStatus, f"{NS}/motion_status", qos.STATE)
        goal = ros.publisher(MotionGoal, f"{NS}/motion_goal", qos.LATCHED)
        ros.wait_for_subscribers(goal)
        ros.spin_until(lambda: nodes["motor_board"].link.state == "running", timeout=20.0,
                       what="the board's handshake")
        goal.publish(MotionGoal(goal_id=1, type=MotionGoal.LINE,
                                waypoints=[Waypoint(x=0.5, y=0.0)],
                                heading_mode=MotionGoal.HEADING_HOLD))
        ros.spin_until(lambda: any(m.status == MotionStatus.REACHED and m.goal_id == 1
                                   for m in status.messages),
                       timeout=60.0, what="REACHED on the 1 m line through the driver")
        ros.spin_for(0.5)
        link = nodes["motor_board"].diagnostic_values()
    finally:
        assert stop(emulator) == 0, "the emulator did not stop cleanly"
    path = [json.loads(line) for line in log.read_text().splitlines()]
    # what a failure needs: the driver's link record and the board's view of the run
    gap = max(b["t"] - a["t"] for a, b in itertools.pairwise(path))
    record = (f"driver {link}; board: {sum(r['cut'] for r in path)} status periods cut, "
              f"largest gap between its periods {gap:.3f} s")
    assert len(path) > 100, "too little ground truth"
    moving = [r for r in path if r["x"] > START[0] + 0.005]
    assert moving, "the robot did not move"
    deviation = max(abs(r["y"]) for r in path)
    final = math.hypot(path[-1]["x"] - 0.5, path[-1]["y"])
    heading = max(abs(r["theta"]) for r in path)
    print(f"\n1 m line through the motor-board driver: max deviation {deviation * 100:.2f} cm, "
          f"final error {final * 100:.2f} cm, max heading {heading:.4f} rad "
          f"({len(path)} status periods)")
    # the lockstep simulator's tolerances (test_motion_loop.py)
    print(record)
    assert deviation < 0.04, f"max deviation {deviation:.3f} m (chapter: 0.08 m); {record}"
    assert final < 0.03, f"final error {final:.3f} m (chapter: 0.04 m); {record}"
    assert heading < 0.05, f"max heading {heading:.3f} rad; {record}"
    # the board's record: it was driven by commands, never cut by its watchdog during the run
    assert not any(r["cut"] for r in moving if r["x"] < 0.45)
    assert all(math.isfinite(u) for r in path for u in r["applied"])



def test_board_and_camera_localize_the_robot(ros: RosHarness, tmp_path: Path) -> None:
    """The stack with a camera: a video of what the robot at SEEN sees, looped by the camera
    node, through vision into localization, which starts 0.2 m off and finds SEEN."""
    video = tmp_path / "start.avi"
    renderer = OmniCameraRenderer(FieldGeometry(), MirrorModel(), noise_std=2.0, seed=4)
    write_video(video, [renderer.render(SEEN) for _ in range(5)])  # noise differs each frame
    link = tmp_path / "board"
    emulator = spawn(link, "--pose", *(str(v) for v in SEEN), env=ros.env())
    try:
        specs = real_robot_stack(NS, str(link), SEEN, camera=str(video),
                                 camera_params={"loop": True, "rate": 15.0})
        off = (SEEN[0] + 0.15, SEEN[1] - 0.13, SEEN[2])
        nodes = {}
        for spec in specs:
            if spec.name == "localization":  # a wrong start the camera must correct
                spec.parameters.update({"initial.x": off[0], "initial.y": off[1],
                                        "initial.sigma_xy": 0.3})
            nodes[spec.name] = ros.add_node(load_class(spec.cls), spec.name,
                                            namespace=spec.namespace,
                                            parameter_overrides=spec.parameters)
        assert set(nodes) == {"motor_board", "odometry", "control", "vision", "localization",
                              "camera"}
        poses = ros.subscribe(PoseWithCovarianceStamped, f"{NS}/pose", qos.SENSOR)
        localization = nodes["localization"]

        def error() -> float:
            if not poses.messages:
                return math.inf
            p = poses.messages[-1].pose.pose.position
            return math.hypot(p.x - SEEN[0], p.y - SEEN[1])

        ros.spin_until(lambda: sum(localization.fixes.values()) >= 20 and error() < 0.05,
                       timeout=40.0, what="vision fixes pulling the pose to the true start",
                       status=lambda: f"{localization.diagnostic_values()}, error {error():.3f} m")
        assert nodes["camera"].published >= 20
    finally:
        assert stop(emulator) == 0, "the emulator did not stop cleanly"
