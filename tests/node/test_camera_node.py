"""Camera node: a video file written by the test (omni_camera.source.write_video, frames rendered by
the omni-camera renderer) played into the vision node, whose input topic is a parameter; the vision
node reports what the frames show. Sources that cannot be opened and bad sizes are refused."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from omni_msgs.msg import GoalObservation, ObjectObservation, VisionObservations
from sensor_msgs.msg import Image

from omni_camera.node import CameraNode
from omni_camera.source import write_video
from omni_kinematics.geometry import wrap_angle
from omni_runtime import qos
from omni_runtime.field import FieldGeometry
from omni_runtime.params import ParameterError
from omni_runtime.testing import RosHarness
from omni_vision.mirror import MirrorModel
from omni_vision.node import VisionNode
from sim_bridge.camera import OmniCameraRenderer

NS = "/cyan/r1"
F = FieldGeometry()
FRAMES = 12
BALL = (2.0, 1.0, F.ball_radius)


def _poses() -> list[tuple[float, float, float]]:
    """The robot drives across the field, turning: one pose per video frame."""
    return [(-1.0 + 0.15 * k, -0.5, 0.05 * k) for k in range(FRAMES)]


def _write_video(path: Path) -> tuple[int, int]:
    renderer = OmniCameraRenderer(F, MirrorModel(), noise_std=0.0, seed=1)
    frames = [renderer.render(pose, [], BALL) for pose in _poses()]
    write_video(path, frames)
    return frames[0].shape[1], frames[0].shape[0]


def _bearing(pose: tuple[float, float, float], x: float, y: float) -> float:
    return wrap_angle(math.atan2(y - pose[1], x - pose[0]) - pose[2])


def test_a_video_file_feeds_the_vision_node(ros: RosHarness, tmp_path: Path) -> None:
    video = tmp_path / "omni.avi"
    w, h = _write_video(video)
    topic = "omni_camera/image_raw"  # any camera driver's topic: the vision node's parameter
    ros.add_node(VisionNode, "vision", namespace=NS, parameter_overrides={"image_topic": topic})
    images = ros.subscribe(Image, f"{NS}/{topic}", qos.IMAGE)
    seen = ros.subscribe(VisionObservations, f"{NS}/observations", qos.SENSOR)
    ros.wait_for_publishers(f"{NS}/observations")
    camera = ros.add_node(CameraNode, "camera", namespace=NS, parameter_overrides={
        "source": str(video), "topic": topic, "rate": 15.0, "encoding": "rgb8",
        "wait_subscribers": 2})
    ros.spin_until(lambda: camera.source.ended and len(seen.messages) >= len(images.messages),
                   timeout=30.0, what="the video played to its end",
                   status=lambda: f"{len(images.messages)} images, {len(seen.messages)} "
                   "observations")
    # every frame of the file, in order, as rgb8 images of the file's size, once
    assert camera.published == FRAMES == len(images.messages)
    first = images.messages[0]
    assert (first.width, first.height, first.encoding) == (w, h, "rgb8")
    assert first.header.frame_id == "cyan/r1/base_link"
    # the vision node answers each image and sees what each frame shows
    assert len(seen.messages) == FRAMES
    assert [m.header.stamp for m in seen.messages] == [m.header.stamp for m in images.messages]
    for pose, obs in zip(_poses(), seen.messages, strict=True):
        goals = {g.goal: g for g in obs.goals}
        assert set(goals) == {GoalObservation.YELLOW, GoalObservation.BLUE}, pose
        balls = [o for o in obs.objects if o.kind == ObjectObservation.BALL]
        assert len(balls) == 1, pose
        assert abs(wrap_angle(balls[0].bearing - _bearing(pose, BALL[0], BALL[1]))) < math.radians(
            3.0), pose
    # a file that ended stops the stream; nothing more comes
    n = len(images.messages)
    ros.spin_for(0.3)
    assert len(images.messages) == n


def test_a_looping_file_starts_again(ros: RosHarness, tmp_path: Path) -> None:
    video = tmp_path / "omni.avi"
    _write_video(video)
    camera = ros.add_node(CameraNode, "camera", namespace=NS, parameter_overrides={
        "source": str(video), "loop": True, "rate": 120.0, "width": 80, "height": 60})
    images = ros.subscribe(Image, f"{NS}/image", qos.IMAGE)
    images.wait_count(FRAMES + 3, timeout=20.0)
    assert camera.source.loops >= 1 and not camera.source.ended
    assert (images.messages[-1].width, images.messages[-1].height) == (80, 60)
    assert images.messages[-1].encoding == "bgr8"


def test_bad_sources_and_sizes_are_refused(ros: RosHarness, tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="source"):
        ros.add_node(CameraNode, "camera", namespace=NS,
                     parameter_overrides={"source": str(tmp_path / "missing.avi")})
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video at all")
    with pytest.raises(ParameterError, match="source"):
        ros.add_node(CameraNode, "camera", namespace=NS, parameter_overrides={"source": str(junk)})
    with pytest.raises(ParameterError, match="width"):
        ros.add_node(CameraNode, "camera", namespace=NS,
                     parameter_overrides={"source": str(junk), "width": 100})
