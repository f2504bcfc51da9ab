"""The node kinds of omni-soccer, by the short name ``omni-node`` and plans use."""

from __future__ import annotations

__all__ = ["NODES", "resolve"]

#: short name -> ``module:Class``
NODES: dict[str, str] = {
    "ai_core": "ai_core.node:AiCoreNode",
    "camera": "omni_camera.node:CameraNode",
    "control": "omni_control.node:ControlNode",
    "kicker": "omni_kicker.node:KickerNode",
    "localization": "omni_localization.node:LocalizationNode",
    "model_bridge": "sim_bridge.model_node:ModelBridgeNode",
    "recorder": "omni_bringup.recorder:RecorderNode",
    "motor_board": "motor_board.node:MotorBoardNode",
    "odometry": "omni_kinematics.node:OdometryNode",
    "role_engine": "role_engine.node:RoleEngineNode",
    "sim": "sim_bridge.node:SimBridgeNode",
    "team_link": "team_link.node:TeamLinkNode",
    "vision": "omni_vision.node:VisionNode",
    "world_model": "world_model.node:WorldModelNode",
}


def resolve(kind: str) -> str:
    """A short name from :data:`NODES`, or a ``module:Class`` path as it is."""
    if ":" in kind:
        return kind
    try:
        return NODES[kind]
    except KeyError:
        known = ", ".join(sorted(NODES)) or "(none)"
        raise ValueError(f"unknown node {kind!r}; known nodes: {known}") from None
