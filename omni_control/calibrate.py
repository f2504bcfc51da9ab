"""``omni-calibrate``: find the motor constants and controller gains of a robot (chapter section 4).

Drives the chapter's two experiments on a plant reached through the robot's own topics, answering
each odometry sample with the voltages of the next control period (so it runs in lockstep with a
simulator and in real time on a board): the straight-line step of eq. 19 (two motors) and the pure
rotation of eq. 22. It fits alpha and beta (and J, or m and J from a known alpha) with
:mod:`omni_control.calibration`, searches PID/PD gains on the closed loops of eq. 21 and eq. 24
under the chapter's feedback noise, writes a ``ros__parameters`` YAML file that the control node
loads, saves a PNG of the step responses like Fig. 7, and prints the chapter's gains beside the
calibrated ones.

    omni-calibrate                          # on the dynamics model (a model bridge, in-process)
    omni-calibrate --plant topics --namespace /cyan/r1    # on a running robot (sim or board)
    omni-calibrate --plant board --port /dev/ttyACM0      # a motor board: driver and odometry here
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from omni_msgs.msg import MotorVoltages
from rclpy.context import Context

from omni_control import calibration as cal
from omni_runtime import qos
from omni_runtime.convert import quaternion_to_yaw
from omni_runtime.executor import LeanExecutor
from omni_runtime.node import OmniNode, all_finite, stamp_to_sec
from omni_runtime.params import Param, ParameterError
from omni_runtime.process import EXIT_BAD_CONFIG, split_ros_args

__all__ = ["TopicPlantNode", "main"]


class TopicPlantNode(OmniNode):
    """A :class:`~omni_control.calibration.Plant` over a robot's ``odom`` and ``motor_voltages``.

    :meth:`run` first holds zero voltages until the robot has rested for ``rest_time``, then
    applies ``u`` for ``duration`` seconds of the robot's time and records the odometry poses.
    """

    PARAMS = (
        Param("rest_speed", 0.005, "speed below which the robot counts as at rest, m/s",
              min=0.0, max=1.0),
        Param("rest_time", 0.3, "time at rest before a step starts, s", min=0.0, max=10.0),
        Param("timeout", 60.0, "wall seconds an experiment may take", min=1.0, max=3600.0),
    )

    def __init__(self, name: str = "calibrate", **kw: Any) -> None:
        super().__init__(name, **kw)
        self._pub = self.create_publisher(MotorVoltages, "motor_voltages", qos.COMMAND)
        self.create_subscription(Odometry, "odom", self._on_odom, qos.SENSOR)
        self._u = (0.0, 0.0, 0.0)
        self._phase = "idle"
        self._rest_since: float | None = None
        self._start = 0.0
        self._duration = 0.0
        self._t: list[float] = []
        self._poses: list[tuple[float, float, float]] = []
        self.executor_ref: LeanExecutor | None = None

    def _on_odom(self, msg: Odometry) -> None:
        t = stamp_to_sec(msg.header.stamp)
        p = msg.pose.pose
        pose = (p.position.x, p.position.y, quaternion_to_yaw(p.orientation))
        tw = msg.twist.twist
        if not all_finite([*pose, tw.linear.x, tw.linear.y, tw.angular.z]):
            self.reject("non-finite odometry")
            self._answer(msg, (0.0, 0.0, 0.0))
            return
        u = (0.0, 0.0, 0.0)
        if self._phase == "rest":
            speed = math.hypot(tw.linear.x, tw.linear.y) + abs(tw.angular.z) * 0.2
            if speed > self.params["rest_speed"]:
                self._rest_since = None
            elif self._rest_since is None:
                self._rest_since = t
            elif t - self._rest_since >= self.params["rest_time"]:
                self._phase, self._start = "drive", t
        if self._phase == "drive":
            self._t.append(t - self._start)
            self._poses.append(pose)
            if t - self._start >= self._duration - 1e-9:
                self._phase = "done"
            else:
                u = self._u
        self._answer(msg, u)

    def _answer(self, msg: Odometry, u: tuple[float, float, float]) -> None:
        out = MotorVoltages(voltages=list(u))
        out.header.stamp = msg.header.stamp
        out.header.frame_id = msg.child_frame_id
        self._pub.publish(out)

    def run(self, u: tuple[float, float, float], duration: float,
            dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Rest, then drive ``u`` for ``duration`` s; the robot's tick rate sets the sampling."""
        if self.executor_ref is None:
            raise RuntimeError("TopicPlantNode.run needs executor_ref set to its executor")
        self._u, self._duration = u, duration
        self._t, self._poses, self._rest_since = [], [], None
        self._phase = "rest"
        end = time.monotonic() + self.params["timeout"]
        while self._phase != "done":
            if time.monotonic() > end:
                self._phase = "idle"
                raise TimeoutError(
                    f"no experiment completed within {self.params['timeout']:.0f} s: is a robot "
                    f"publishing {self.resolve_topic_name('odom')} and listening on "
                    f"{self.resolve_topic_name('motor_voltages')}?")
            self.executor_ref.spin_once(timeout_sec=0.1)
        return np.array(self._t), np.array(self._poses)


def _model_bridge_nodes(context: Context, namespace: str) -> list[Any]:
    """A model bridge and an odometry node for ``namespace``, in this process."""
    from omni_kinematics.node import OdometryNode
    from sim_bridge.model_node import ModelBridgeNode

    # the bridge and the node answering it share this process, so a tick goes unanswered only
    # while the process is starved; closing it then (the 0.5 s this had) changed the fit: a
    # fresh clone's test run on 2 loaded cores recovered alpha 2.01 % off where a quiet run
    # gets it to 3e-7. The experiments' own ``timeout`` still ends a run that never answers.
    bridge = ModelBridgeNode("model_bridge", context=context,
                             parameter_overrides={"robots": [namespace], "lockstep_timeout": 10.0})
    odom = OdometryNode("odometry", namespace=namespace, context=context,
                        parameter_overrides={"publish_tf": False})
    return [bridge, odom]


def _board_nodes(context: Context, namespace: str, port: str) -> list[Any]:
    """The motor-board driver on ``port`` and an odometry node for ``namespace``, here.

    The driver's host watchdog waits 0.45 s, not 150 ms: a step experiment holds one voltage,
    which a stall of this process (a loaded host) must not cut to zero mid-step; the board's own
    watchdog (500 ms) still stops the robot if this process dies.
    """
    from motor_board.node import MotorBoardNode
    from omni_kinematics.node import OdometryNode

    board = MotorBoardNode("motor_board", namespace=namespace, context=context,
                           parameter_overrides={"port": port, "watchdog": 0.45})
    odom = OdometryNode("odometry", namespace=namespace, context=context,
                        parameter_overrides={"publish_tf": False})
    return [board, odom]


def calibrate(plant: cal.Plant, *, m: float | None, J: float | None, alpha: float | None,
              L: float, u_line: float, u_rot: float, duration: float) -> cal.CalibrationResult:
    """Both experiments, the fit and the gain search."""
    line = cal.line_step(plant, u_line, duration)
    rotation = cal.rotation_step(plant, u_rot, duration)
    fit = cal.fit_motor(line, rotation, L, m=m, J=J, alpha=alpha)
    return cal.search_gains(fit)


def main(argv: Sequence[str] | None = None) -> int:
    args_list, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="omni-calibrate",
                                     description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--plant", choices=("model", "topics", "board"), default="model",
                        help="model: run the dynamics model here; topics: a running robot; "
                        "board: a motor board on --port (driver and odometry run here)")
    parser.add_argument("--port", default="/dev/ttyACM0", help="the board's serial port")
    parser.add_argument("--namespace", default="/cyan/r1", help="the robot's namespace")
    known = parser.add_mutually_exclusive_group()
    known.add_argument("--m", type=float, help="known mass, kg (default: 20 when nothing known)")
    known.add_argument("--J", type=float, help="known inertia, kg m^2")
    known.add_argument("--alpha", type=float, help="known motor constant from the catalogue, N/V")
    parser.add_argument("--L", type=float, default=0.20, help="drive-wheel distance, m")
    parser.add_argument("--u-line", type=float, default=6.0, help="line step voltage, V")
    parser.add_argument("--u-rot", type=float, default=3.0, help="rotation step voltage, V")
    parser.add_argument("--duration", type=float, default=2.0, help="step length, s")
    parser.add_argument("--out", type=Path, default=Path("calibrated_gains.yaml"))
    parser.add_argument("--png", type=Path, default=Path("calibration.png"))
    parser.add_argument("--node", default="/**", help="node key in the YAML file")
    args = parser.parse_args(args_list)
    if args.m is None and args.J is None and args.alpha is None:
        args.m = 20.0
    context = Context()
    rclpy.init(args=["omni-calibrate", "--ros-args", *ros_args] if ros_args else None,
               context=context)
    executor = LeanExecutor(context=context)
    nodes: list[Any] = []
    try:
        if args.plant == "model":
            nodes += _model_bridge_nodes(context, args.namespace)
        elif args.plant == "board":
            nodes += _board_nodes(context, args.namespace, args.port)
        plant = TopicPlantNode("calibrate", namespace=args.namespace, context=context)
        plant.executor_ref = executor
        nodes.append(plant)
        for node in nodes:
            executor.add_node(node)
        result = calibrate(plant, m=args.m, J=args.J, alpha=args.alpha, L=args.L,
                           u_line=args.u_line, u_rot=args.u_rot, duration=args.duration)
    except (ParameterError, ValueError, TimeoutError) as err:
        print(f"omni-calibrate: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    cal.write_parameter_file(result, args.out, node=args.node)
    cal.plot_step_responses(result, args.png)
    print(cal.summary_table(result))
    print(f"\nwrote {args.out} (load it into the control node with --params-file) and {args.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
