"""The robot's motion stack in lockstep over DDS: model bridge (eq. 15 plant), control, odometry.

Also ``omni-calibrate`` through the robot's topics: alpha and beta within 2 %, and its parameter
file accepted by the control node.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import yaml
from omni_msgs.msg import GroundTruth, MotionGoal, MotionStatus, Waypoint

from omni_bringup.stack import CALIBRATED_GAINS
from omni_control.node import ControlNode
from omni_kinematics.geometry import RobotParams
from omni_runtime import qos
from omni_runtime.testing import RosHarness
from sim_bridge.model_node import ModelBridgeNode

ROOT = Path(__file__).resolve().parents[2]
NS = "/cyan/r1"


def test_one_metre_line_in_lockstep(ros: RosHarness) -> None:
    bridge = ros.add_node(ModelBridgeNode, "model_bridge", parameter_overrides={
        "robots": [NS], "poses": [-0.5, 0.0, 0.0], "pose_noise_xy": 0.01,
        "pose_noise_theta": 0.01, "seed": 3})
    ros.add_node(ControlNode, "control", namespace=NS, parameter_overrides=CALIBRATED_GAINS)
    truth = ros.subscribe(GroundTruth, "/sim/ground_truth", qos.SENSOR)
    status = ros.subscribe(MotionStatus, f"{NS}/motion_status", qos.STATE)
    goal = ros.publisher(MotionGoal, f"{NS}/motion_goal", qos.LATCHED)
    ros.wait_for_subscribers(goal)
    goal.publish(MotionGoal(goal_id=1, type=MotionGoal.LINE, waypoints=[Waypoint(x=0.5, y=0.0)],
                            heading_mode=MotionGoal.HEADING_HOLD))
    ros.spin_until(lambda: any(m.status == MotionStatus.REACHED and m.goal_id == 1
                               for m in status.messages),
                   timeout=60.0, what="REACHED on the 1 m line",
                   status=lambda: f"sim time {bridge.lockstep.time:.2f} s")
    ros.spin_for(0.5)
    path = [(m.robots[0].x, m.robots[0].y, m.robots[0].theta) for m in truth.messages]
    assert path, "no ground truth"
    deviation = max(abs(y) for _x, y, _t in path)
    final = math.hypot(path[-1][0] - 0.5, path[-1][1])
    assert deviation < 0.04, f"max deviation {deviation:.3f} m (chapter: 0.08 m)"
    assert final < 0.03, f"final error {final:.3f} m (chapter: 0.04 m)"
    assert max(abs(t) for *_xy, t in path) < 0.05
    # lockstep: every tick was answered, none was closed by the wall-clock timeout
    assert bridge.lockstep.rejected.total() == 0, dict(bridge.lockstep.rejected)
    ticks = [m.tick for m in truth.messages]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))


def test_omni_calibrate_recovers_alpha_beta_and_writes_a_file_the_node_loads(
        ros: RosHarness, tmp_path: Path) -> None:
    out, png = tmp_path / "gains.yaml", tmp_path / "fig7.png"
    truth = RobotParams(alpha=3.1, beta=19.0, J=0.8)
    params = tmp_path / "robot.yaml"
    params.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        "robot": {"alpha": truth.alpha, "beta": truth.beta, "J": truth.J}}}}))
    proc = subprocess.run(
        [sys.executable, "-m", "omni_control.calibrate", "--out", str(out), "--png", str(png),
         "--m", "20", "--ros-args", "--params-file", str(params)],
        env=ros.env(), cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    values = yaml.safe_load(out.read_text())["/**"]["ros__parameters"]
    assert abs(values["robot.alpha"] / truth.alpha - 1.0) < 0.02, values
    assert abs(values["robot.beta"] / truth.beta - 1.0) < 0.02, values
    assert abs(values["robot.J"] / truth.J - 1.0) < 0.05, values
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    node = ros.add_node(ControlNode, "control", namespace=NS,
                        cli_args=["--ros-args", "--params-file", str(out)])
    for name, value in values.items():
        assert node.params[name] == value, name
    assert node._controller.gains.kp_xy == values["position.kp"]
