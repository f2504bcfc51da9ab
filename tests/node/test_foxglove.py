"""omni_bringup.foxglove: a WebSocket client connects to the live server, sees the match's
channels advertised, subscribes and receives the ground truth and the scene."""

from __future__ import annotations

import asyncio
import json
import struct

import pytest
import websockets
from geometry_msgs.msg import Point, Vector3
from omni_msgs.msg import GroundTruth, GroundTruthRobot, RefereeState
from websockets.typing import Subprotocol

from omni_bringup.foxglove import FoxgloveBridge, ground_truth_json, referee_json
from omni_runtime.node import sec_to_stamp


def truth_msg(t: float) -> GroundTruth:
    msg = GroundTruth(ball_position=Point(x=1.5, y=-0.5, z=0.11),
                      ball_velocity=Vector3(x=2.0, y=0.0, z=0.0),
                      robots=[GroundTruthRobot(team="cyan", robot="r1", x=-3.0, y=1.0,
                                               theta=0.5)])
    msg.header.stamp = sec_to_stamp(t)
    return msg


def test_the_json_of_the_bridged_channels():
    data = ground_truth_json(truth_msg(2.5))
    assert data["t"] == pytest.approx(2.5)
    assert data["ball"]["x"] == 1.5 and data["ball"]["vx"] == 2.0
    assert data["robots"] == [{"key": "cyan/r1", "x": -3.0, "y": 1.0, "theta": 0.5, "vx": 0.0,
                               "vy": 0.0, "omega": 0.0}]
    state = RefereeState(stage=RefereeState.STAGE_FIRST_HALF, score_cyan=2, score_magenta=1)
    state.header.stamp = sec_to_stamp(7.0)
    assert referee_json(state)["score_cyan"] == 2
    assert referee_json(state)["stage"] == RefereeState.STAGE_FIRST_HALF


async def _client(port: int, bridge: FoxgloveBridge) -> tuple[set[str], dict[str, bytes]]:
    async with websockets.connect(f"ws://127.0.0.1:{port}",
                                  subprotocols=[Subprotocol("foxglove.sdk.v1"),
                                                Subprotocol("foxglove.websocket.v1")],
                                  open_timeout=10) as ws:
        channels: dict[int, str] = {}
        while not {"/scene", "/sim/ground_truth", "/referee/state"} <= set(channels.values()):
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if msg.get("op") == "advertise":
                channels |= {c["id"]: c["topic"] for c in msg["channels"]}
        subs = {i: cid for i, cid in enumerate(channels, start=1)}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": cid} for i, cid in subs.items()]}))
        got: dict[str, bytes] = {}
        for _ in range(200):  # log until every subscribed channel has delivered a message
            bridge._last_truth = float("-inf")
            bridge.truth(truth_msg(3.0))
            state = RefereeState(score_cyan=1)
            state.header.stamp = sec_to_stamp(3.0)
            bridge.referee(state)
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.2)
            except TimeoutError:
                continue
            while True:
                if isinstance(frame, bytes) and frame[0] == 0x01:  # message data
                    sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                    got[channels[subs[sub_id]]] = frame[13:]
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.05)
                except TimeoutError:
                    break
            if len(got) == 3:
                break
        return set(channels.values()), got


def test_a_websocket_client_is_advertised_the_channels_and_receives_messages():
    bridge = FoxgloveBridge(0)  # port 0: any free port
    try:
        assert bridge.port > 0
        topics, got = asyncio.run(_client(bridge.port, bridge))
    finally:
        bridge.close()
    assert {"/scene", "/sim/ground_truth", "/referee/state"} <= topics
    assert set(got) == {"/scene", "/sim/ground_truth", "/referee/state"}
    assert json.loads(got["/sim/ground_truth"])["robots"][0]["key"] == "cyan/r1"
    assert json.loads(got["/referee/state"])["score_cyan"] == 1
    assert len(got["/scene"]) > 50  # a protobuf SceneUpdate with two entities
