"""``omni-match --foxglove PORT``: the match live in Foxglove, through the Foxglove SDK's own
WebSocket server (``foxglove-sdk``; open ``ws://localhost:PORT`` in Foxglove).

Bridged, from what the match runner receives anyway (no extra subscription on the graph):

* ``/scene`` (``foxglove.SceneUpdate``, frame ``field``): the robots as team-coloured cylinders
  with a heading arrow, the ball as an orange sphere, from ``/sim/ground_truth``;
* ``/sim/ground_truth`` (JSON): robots' poses and velocities, ball position and velocity;
* ``/referee/state`` (JSON): stage, command in force, score, half time.

Messages go out at most ``rate`` times per wall second per channel (the ground truth comes at
the tick rate; a viewer needs no more). Log times are the messages' sim time stamps, so the
Foxglove timeline is the match's clock.
"""

from __future__ import annotations

import math
import time
from typing import Any

import foxglove
from foxglove.channels import SceneUpdateChannel
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CylinderPrimitive,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Vector3,
)

from omni_runtime.field import FieldGeometry

__all__ = ["FoxgloveBridge", "ground_truth_json", "referee_json"]

ROBOT_RADIUS, ROBOT_HEIGHT = 0.25, 0.5  # sim_bridge.world.SimParams, m
_TEAM = {"cyan": Color(r=0.0, g=0.8, b=0.9, a=1.0), "magenta": Color(r=0.9, g=0.0, b=0.7, a=1.0)}
_BALL = Color(r=1.0, g=0.55, b=0.0, a=1.0)

_TRUTH_SCHEMA = {
    "type": "object", "title": "omni_soccer.GroundTruth",
    "properties": {
        "t": {"type": "number"},
        "ball": {"type": "object", "properties": {k: {"type": "number"}
                                                  for k in ("x", "y", "z", "vx", "vy")}},
        "robots": {"type": "array", "items": {"type": "object", "properties": {
            "key": {"type": "string"},
            **{k: {"type": "number"} for k in ("x", "y", "theta", "vx", "vy", "omega")}}}},
    },
}
_REFEREE_SCHEMA = {
    "type": "object", "title": "omni_soccer.RefereeState",
    "properties": {k: {"type": "number"} for k in (
        "t", "stage", "command", "team", "score_cyan", "score_magenta", "half_time_elapsed",
        "half_time_left")} | {"cyan_defends_negative_x": {"type": "boolean"}},
}


def _sec(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def ground_truth_json(msg: Any) -> dict[str, Any]:
    """An ``omni_msgs/GroundTruth`` as the JSON of the ``/sim/ground_truth`` channel."""
    b, v = msg.ball_position, msg.ball_velocity
    return {"t": _sec(msg.header.stamp),
            "ball": {"x": b.x, "y": b.y, "z": b.z, "vx": v.x, "vy": v.y},
            "robots": [{"key": f"{r.team}/{r.robot}", "x": r.x, "y": r.y, "theta": r.theta,
                        "vx": r.vx, "vy": r.vy, "omega": r.omega} for r in msg.robots]}


def referee_json(msg: Any) -> dict[str, Any]:
    """An ``omni_msgs/RefereeState`` as the JSON of the ``/referee/state`` channel."""
    return {"t": _sec(msg.header.stamp), "stage": msg.stage, "command": msg.command.command,
            "team": msg.command.team, "score_cyan": msg.score_cyan,
            "score_magenta": msg.score_magenta, "half_time_elapsed": msg.half_time_elapsed,
            "half_time_left": msg.half_time_left,
            "cyan_defends_negative_x": bool(msg.cyan_defends_negative_x)}


def _yaw(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0))


def scene(truth: dict[str, Any], field_: FieldGeometry | None = None) -> SceneUpdate:
    """The robots and the ball of one ground-truth JSON as a Foxglove scene."""
    f = field_ or FieldGeometry()
    entities = []
    for r in truth["robots"]:
        team = r["key"].split("/", 1)[0]
        pose = Pose(position=Vector3(x=r["x"], y=r["y"], z=ROBOT_HEIGHT / 2.0),
                    orientation=_yaw(r["theta"]))
        entities.append(SceneEntity(
            id=r["key"], frame_id="field",
            cylinders=[CylinderPrimitive(pose=pose, size=Vector3(
                x=2 * ROBOT_RADIUS, y=2 * ROBOT_RADIUS, z=ROBOT_HEIGHT), bottom_scale=1.0,
                top_scale=1.0, color=_TEAM.get(team, _BALL))],
            arrows=[ArrowPrimitive(pose=Pose(position=Vector3(x=r["x"], y=r["y"],
                                                              z=ROBOT_HEIGHT + 0.02),
                                             orientation=_yaw(r["theta"])),
                                   shaft_length=ROBOT_RADIUS, shaft_diameter=0.04,
                                   head_length=0.1, head_diameter=0.1,
                                   color=Color(r=1.0, g=1.0, b=1.0, a=1.0))]))
    b = truth["ball"]
    entities.append(SceneEntity(id="ball", frame_id="field", spheres=[SpherePrimitive(
        pose=Pose(position=Vector3(x=b["x"], y=b["y"], z=max(b["z"], f.ball_radius)),
                  orientation=_yaw(0.0)),
        size=Vector3(x=2 * f.ball_radius, y=2 * f.ball_radius, z=2 * f.ball_radius),
        color=_BALL)]))
    return SceneUpdate(entities=entities)


class FoxgloveBridge:
    """A Foxglove WebSocket server on ``port`` (``host`` 127.0.0.1) with the channels above."""

    def __init__(self, port: int, host: str = "127.0.0.1", rate: float = 20.0) -> None:
        self.context = foxglove.Context()
        self.server = foxglove.start_server(name="omni-match", host=host, port=port,
                                            context=self.context)
        self.port = self.server.port
        self._scene = SceneUpdateChannel("/scene", context=self.context)
        self._truth = foxglove.Channel("/sim/ground_truth", schema=_TRUTH_SCHEMA,
                                       context=self.context)
        self._referee = foxglove.Channel("/referee/state", schema=_REFEREE_SCHEMA,
                                         context=self.context)
        self._period = 1.0 / rate
        self._last_truth = -math.inf

    def truth(self, msg: Any) -> None:
        now = time.monotonic()
        if now - self._last_truth < self._period:
            return
        self._last_truth = now
        data = ground_truth_json(msg)
        stamp = int(data["t"] * 1e9)
        self._truth.log(data, log_time=stamp)
        self._scene.log(scene(data), log_time=stamp)

    def referee(self, msg: Any) -> None:
        data = referee_json(msg)
        self._referee.log(data, log_time=int(data["t"] * 1e9))

    def close(self) -> None:
        self.server.stop()
