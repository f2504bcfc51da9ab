"""The node stacks of omni-soccer as node specs: one robot's, one team's, the simulator's.

Used by the match runner, scenario tests and plans, so that every caller runs the same nodes
with the same parameters. Grouping into processes is the launcher's business (``group`` is the
per-robot default: a robot's nodes together, a team's central nodes together, the simulator
alone).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from omni_runtime.process import NodeSpec

__all__ = ["CALIBRATED_GAINS", "board_spec", "camera_spec", "real_robot_stack", "robot_stack",
           "sim_spec", "team_link_spec", "team_stack"]

#: What ``omni-calibrate`` finds for the default robot (README, issue 3's note).
CALIBRATED_GAINS: dict[str, Any] = {
    "position.kp": 111.17, "position.ki": 0.1067, "position.kd": 25.51,
    "heading.kp": 20.61, "heading.kd": 2.413,
}


def robot_stack(ns: str, start: tuple[float, float, float], *, vision: bool = True,
                control: dict[str, Any] | None = None, play: bool = False,
                heads: int = 3, localize: bool | None = None,
                localization: dict[str, Any] | None = None) -> list[NodeSpec]:
    """One robot's nodes under ``ns``: [vision,] odometry, control [, localization] [, kicker,
    role engine]. ``localize`` defaults to ``vision``: without either the pose comes from
    elsewhere (a bridge's ``pose``); localization without vision runs on odometry alone.

    Vision comes first: a process takes the messages of one round in the order its nodes were
    added, so a camera tick's image is taken before its encoders, and the observations reach
    localization before the odometry of the same stamp, which is then fused at once. The other
    way round localization held the odometry and armed its ``vision_wait`` timer until the
    observations came later in the same round; arming a timer (rcl's reset) triggers its guard
    condition, so the process's next wait returned at once with nothing to do: up to 30 empty
    rounds per sim second in each robot's process of a 4v4 match."""
    specs = [NodeSpec("omni_vision.node:VisionNode", "vision", ns, group=ns)] if vision else []
    specs += [NodeSpec("omni_kinematics.node:OdometryNode", "odometry", ns,
                       {"publish_tf": False}, group=ns),
              NodeSpec("omni_control.node:ControlNode", "control", ns,
                       {**CALIBRATED_GAINS, **(control or {})}, group=ns)]
    if vision if localize is None else localize:
        x, y, th = start
        specs.append(NodeSpec("omni_localization.node:LocalizationNode", "localization", ns,
                              {"initial.x": x, "initial.y": y, "initial.theta": th,
                               "publish_tf": False, **(localization or {})}, group=ns))
    if play:
        specs += [NodeSpec("omni_kicker.node:KickerNode", "kicker", ns, {"heads": heads},
                           group=ns),
                  NodeSpec("role_engine.node:RoleEngineNode", "role_engine", ns,
                           {"heads": heads}, group=ns)]
    return specs


def team_stack(team: str, robots: Sequence[str], *, ai: bool = True,
               table: str = "full") -> list[NodeSpec]:
    """A team's central nodes under ``/<team>``: world model [and AI Core]."""
    ns = f"/{team}"
    specs = [NodeSpec("world_model.node:WorldModelNode", "world_model", ns,
                      {"robots": list(robots)}, group=f"{team}/central")]
    if ai:
        specs.append(NodeSpec("ai_core.node:AiCoreNode", "ai_core", ns,
                              {"robots": list(robots), "table": table},
                              group=f"{team}/central"))
    return specs


def sim_spec(robots: Sequence[str], poses: Sequence[tuple[float, float, float]], seed: int,
             **params: Any) -> NodeSpec:
    """The pybullet bridge for ``robots`` (namespaces) at ``poses``."""
    return NodeSpec("sim_bridge.node:SimBridgeNode", "sim", "", {
        "robots": list(robots), "poses": [float(v) for p in poses for v in p], "seed": seed,
        **params}, group="sim")


def team_link_spec(team: str, robot: str | None, key_file: str, radio_domain: int, *,
                   robots: Sequence[str] = (), **params: Any) -> NodeSpec:
    """The team link of a robot (``robot``) or of the ground station (``robot`` None, for
    ``robots``), alone in its process: the only one of its host that joins the radio."""
    ns = f"/{team}/{robot}" if robot else f"/{team}"
    parameters: dict[str, Any] = {"key_file": key_file, "radio_domain": radio_domain, **params}
    if robot is None:
        parameters["robots"] = list(robots)
    return NodeSpec("team_link.node:TeamLinkNode", "team_link", ns, parameters,
                    group=f"{ns}/team_link")


def board_spec(ns: str, port: str, **params: Any) -> NodeSpec:
    """The motor-board driver of the real robot ``ns`` on serial ``port``: it stands in for the
    simulator's per-robot flows, so :func:`robot_stack` runs on it unchanged (its process is
    the robot's: the driver's serial thread shares the robot's executor)."""
    return NodeSpec("motor_board.node:MotorBoardNode", "motor_board", ns,
                    {"port": port, **params}, group=ns)


def camera_spec(ns: str, source: str, **params: Any) -> NodeSpec:
    """The camera of the real robot ``ns`` (a capture device or a video file) feeding its
    vision node's ``image``."""
    return NodeSpec("omni_camera.node:CameraNode", "camera", ns, {"source": source, **params},
                    group=ns)


def real_robot_stack(ns: str, port: str, start: tuple[float, float, float], *,
                     camera: str | None = None, control: dict[str, Any] | None = None,
                     play: bool = False, board: dict[str, Any] | None = None,
                     camera_params: dict[str, Any] | None = None) -> list[NodeSpec]:
    """A real robot: its motor board on ``port`` [and its camera ``camera``] with the same
    :func:`robot_stack` as in the simulator. Localization keeps no image schedule (there is no
    lockstep: it fuses each observation when it comes); without a camera it runs on odometry
    alone from ``start``."""
    specs = [board_spec(ns, port, **(board or {})),
             *robot_stack(ns, start, vision=camera is not None, control=control, play=play,
                          localize=True, localization={"vision_period": 0.0})]
    if camera is not None:
        specs.append(camera_spec(ns, camera, **(camera_params or {})))
    return specs
