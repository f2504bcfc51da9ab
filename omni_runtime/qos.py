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

__all__ = ["ANNOUNCEMENTS", "COMMAND", "IMAGE", "LATCHED", "SENSOR", "STATE", "STREAM"]

#: Sensor streams (encoders, observations, odometry, poses): the newest samples. The depth is
#: also the writer's history, which a reliable reader loses samples from when its process
#: falls behind by more (the recorder on a loaded machine): 20 is 0.2 s at 100 Hz.
SENSOR = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=20,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Camera images (170 kB at 240 x 240): a shallow history, kept in memory at both ends.
IMAGE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Commands (voltages, kicks, motion goals): every one matters, in order. Depth 50 (0.5 s of
#: voltages at 100 Hz) for the writer's history, as for SENSOR: with 10, the fault test's
#: recorder lost 4 voltages in a row once, with a lint run beside it on the 2 cores.
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Periodic state (world models, statuses): newest wins. Depth 10 (0.33 s at 30 Hz) for the
#: writer's history, as for SENSOR (with 2, the fault test's recorder lost 3 kicker statuses
#: in a row at load 20).
STATE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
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

#: The reader of a latched topic that every process writes (the taps' endpoints, the processes'
#: matches): deep, since the depth is of the topic, not of each writer (the taps of a match's 11
#: processes announce some 150 times while their nodes are made).
ANNOUNCEMENTS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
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
