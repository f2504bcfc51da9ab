"""QoS presets of the stack, one per kind of flow (DESIGN.md "What flows").

All are RELIABLE: in lockstep the simulator waits for every robot's command of a tick, so no
sensor sample or command may be dropped. A best-effort subscriber (a viewer) still matches them.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

__all__ = ["COMMAND", "LATCHED", "SENSOR", "STATE", "STREAM"]

#: Sensor streams (encoders, images, observations, odometry, poses): the newest few samples.
SENSOR = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Commands (voltages, kicks, motion goals): every one matters, in order.
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Periodic state (world models, statuses): newest wins.
STATE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=2,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Latched state (role assignment, game state, referee state, static transforms): a late joiner
#: gets the last value at once.
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Streams a consumer wants whole (ground truth, referee commands): a deep history, so a reader
#: that falls behind a fast lockstep simulator by a few hundred ticks loses nothing.
STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=500,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
