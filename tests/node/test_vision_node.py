"""Vision node through the harness: images in, observations out with the image's stamp; images
it cannot read refused and counted, the node alive afterwards; parameters checked."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from omni_msgs.msg import FlagObservation, GoalObservation, ObjectObservation, VisionObservations
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

from omni_kinematics.geometry import wrap_angle
from omni_runtime import qos
from omni_runtime.fast_init import speed_up
from omni_runtime.field import FieldGeometry
from omni_runtime.node import sec_to_stamp
from omni_runtime.params import ParameterError
from omni_runtime.testing import RosHarness
from omni_vision.detect import (
    Detections,
    FlagDetection,
    GoalDetection,
    ObjectDetection,
    VisionDetector,
)
from omni_vision.mirror import MirrorModel
from omni_vision.node import VisionNode, observations_msg
from sim_bridge.camera import OmniCameraRenderer, RobotDisc

NS = "/cyan/r1"
DEG = math.pi / 180.0
F = FieldGeometry()
RENDERER = OmniCameraRenderer(F, MirrorModel(), noise_std=3.0, seed=2)
POSE = (1.0, -0.5, 0.4)
ROBOT = RobotDisc(1.0, 1.5, team="magenta")
BALL = (2.5, -1.0, F.ball_radius)


def _msg(img: np.ndarray, t: float, encoding: str = "rgb8", step: int | None = None,
         data: bytes | None = None, width: int | None = None, height: int | None = None
         ) -> Image:
    h, w = img.shape[:2]
    msg = Image(height=h if height is None else height, width=w if width is None else width,
                encoding=encoding, step=3 * w if step is None else step)
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = "cyan/r1/camera"
    msg.data = img.tobytes() if data is None else data
    return msg


def _bearing(x: float, y: float) -> float:
    return wrap_angle(math.atan2(y - POSE[1], x - POSE[0]) - POSE[2])


def _setup(ros: RosHarness, topic: str = "image", **params: Any) -> tuple[Any, Any, Any]:
    node = ros.add_node(VisionNode, "vision", namespace=NS, parameter_overrides=params)
    pub = ros.publisher(Image, f"{NS}/{topic}", qos.IMAGE)
    inbox = ros.subscribe(VisionObservations, f"{NS}/observations", qos.SENSOR)
    ros.wait_for_subscribers(pub)
    ros.wait_for_publishers(f"{NS}/observations")
    return node, pub, inbox


def _rejected(node: VisionNode, n: int) -> Callable[[], bool]:
    return lambda: sum(node.rejections.values()) >= n


def _check_scene(out: VisionObservations) -> None:
    """The goals, ball and robot of POSE are where the geometry puts them."""
    goals = {g.goal: g for g in out.goals}
    assert set(goals) == {GoalObservation.YELLOW, GoalObservation.BLUE}
    for name, code in (("yellow", GoalObservation.YELLOW), ("blue", GoalObservation.BLUE)):
        a, b = (_bearing(x, y) for x, y in F.goal_posts(name))
        left, right = (a, b) if wrap_angle(a - b) > 0 else (b, a)
        g = goals[code]
        assert abs(wrap_angle(g.left_bearing - left)) < DEG
        assert abs(wrap_angle(g.right_bearing - right)) < DEG
        assert not g.occluded and g.has_distance and g.confidence > 0.9
    balls = [o for o in out.objects if o.kind == ObjectObservation.BALL]
    assert len(balls) == 1 and balls[0].has_distance
    assert abs(wrap_angle(balls[0].bearing - _bearing(BALL[0], BALL[1]))) < 2 * DEG
    d = math.hypot(BALL[0] - POSE[0], BALL[1] - POSE[1])
    assert abs(balls[0].distance / d - 1.0) < 0.1
    robots = [o for o in out.objects if o.kind == ObjectObservation.ROBOT_MAGENTA]
    assert len(robots) == 1
    assert abs(wrap_angle(robots[0].bearing - _bearing(ROBOT.x, ROBOT.y))) < 2 * DEG
    for b in [g.left_bearing for g in out.goals] + [f.bearing for f in out.flags] \
            + [o.bearing for o in out.objects]:
        assert math.isfinite(b) and -math.pi <= b < math.pi


def test_image_in_observations_out_with_its_stamp(ros: RosHarness) -> None:
    node, pub, inbox = _setup(ros)
    img = RENDERER.render(POSE, [ROBOT], BALL)
    pub.publish(_msg(img, 12.5))
    out = inbox.wait_count(1)[0]
    assert out.header.stamp == sec_to_stamp(12.5)
    assert out.header.frame_id == "cyan/r1/base_link"
    _check_scene(out)
    assert len(out.flags) >= 2
    assert all(f.flag in (FlagObservation.FRONT_LEFT, FlagObservation.FRONT_RIGHT,
                          FlagObservation.BACK_LEFT, FlagObservation.BACK_RIGHT,
                          FlagObservation.UNKNOWN) for f in out.flags)
    # bgr8 with padded rows gives the same observations
    padded = np.zeros((img.shape[0], img.shape[1] * 3 + 8), np.uint8)
    padded[:, :img.shape[1] * 3] = img[..., ::-1].reshape(img.shape[0], -1)
    pub.publish(_msg(img, 12.6, encoding="bgr8", step=img.shape[1] * 3 + 8,
                     data=padded.tobytes()))
    second = inbox.wait_count(2)[1]
    assert second.header.stamp == sec_to_stamp(12.6)
    assert second.goals == out.goals and second.objects == out.objects
    # one message per image, also when nothing is seen
    pub.publish(_msg(np.full_like(img, 128), 12.7))  # grey: no colour class
    empty = inbox.wait_count(3)[2]
    assert empty.header.stamp == sec_to_stamp(12.7)
    assert (len(empty.goals), len(empty.flags), len(empty.objects)) == (0, 0, 0)
    assert not node.rejections


def test_bad_images_are_refused_counted_and_the_node_lives_on(ros: RosHarness) -> None:
    node, pub, inbox = _setup(ros)
    img = RENDERER.render(POSE, [ROBOT], BALL)
    bad = [
        _msg(img, 1.0, encoding="mono8"),
        _msg(img, 1.1, encoding="rgba8"),
        _msg(np.zeros((100, 100, 3), np.uint8), 1.2),  # not the mirror model's size
        _msg(img, 1.3, step=100),  # a row longer than the step
        _msg(img, 1.4, data=img.tobytes()[:-5]),  # data not step * height
        _msg(img, 1.5, data=b"", width=0, height=0),  # empty
    ]
    for k, msg in enumerate(bad, start=1):
        pub.publish(msg)  # one at a time: the node answers each before the next comes
        ros.spin_until(_rejected(node, k), what=f"{k} rejections",
                       status=lambda: str(dict(node.rejections)))
    reasons = " | ".join(node.rejections)
    for words in ("'mono8'", "'rgba8'", "100 x 100", "step 100", "bytes", "empty"):
        assert words in reasons, reasons
    assert inbox.messages == [], "a refused image produced observations"
    pub.publish(_msg(img, 2.0))
    out = inbox.wait_count(1)[0]
    assert out.header.stamp == sec_to_stamp(2.0)
    _check_scene(out)
    # a readable image of garbage is answered, with finite numbers only
    noise = np.random.default_rng(3).integers(0, 256, img.shape, dtype=np.uint8)
    pub.publish(_msg(noise, 2.1))
    garbage = inbox.wait_count(2)[1]
    values = [v for g in garbage.goals for v in (g.left_bearing, g.right_bearing,
                                                 g.centre_bearing, g.distance)]
    values += [v for f in garbage.flags for v in (f.bearing, f.distance, f.size)]
    values += [v for o in garbage.objects for v in (o.bearing, o.distance, o.size)]
    assert all(math.isfinite(v) for v in values)
    assert len(node.rejections) == len(bad)


def test_detections_to_message() -> None:
    """An unnamed flag is UNKNOWN, a missing distance is has_distance false with 0."""
    det = Detections(
        goals=(GoalDetection("blue", 0.3, -0.2, 0.05, None, True, 0.25, 0.31, -0.21, 50.0),),
        flags=(FlagDetection(None, "blue", ("blue", "yellow", "blue"), -3.0, 90.0, 2.5, 40.0,
                             0.5),
               FlagDetection("BACK_LEFT", "yellow", ("yellow", "blue", "yellow"), 2.0, None,
                             None, 10.0, 0.7)),
        objects=(ObjectDetection("ball", 1.0, 2.0, 30.0, 0.9),
                 ObjectDetection("obstacle", -1.0, None, 80.0, 0.6)))
    msg = observations_msg(det)
    [g] = msg.goals
    assert (g.goal, g.occluded, g.has_distance, g.distance) == (GoalObservation.BLUE, True,
                                                                False, 0.0)
    assert [f.flag for f in msg.flags] == [FlagObservation.UNKNOWN, FlagObservation.BACK_LEFT]
    assert [f.has_distance for f in msg.flags] == [True, False]
    assert [o.kind for o in msg.objects] == [ObjectObservation.BALL, ObjectObservation.OBSTACLE]
    assert msg.objects[0].distance == 2.0 and not msg.objects[1].has_distance



def _message_with_keywords(det: Detections) -> VisionObservations:
    """The message of detections built with rosidl's keyword constructors (the reference for
    observations_msg, which sets the fields of argument-less messages)."""
    goals = {"yellow": GoalObservation.YELLOW, "blue": GoalObservation.BLUE}
    kinds = {"ball": ObjectObservation.BALL, "robot_cyan": ObjectObservation.ROBOT_CYAN,
             "robot_magenta": ObjectObservation.ROBOT_MAGENTA,
             "obstacle": ObjectObservation.OBSTACLE}
    out = VisionObservations()
    for g in det.goals:
        out.goals.append(GoalObservation(
            goal=goals[g.goal], left_bearing=g.left_bearing, right_bearing=g.right_bearing,
            centre_bearing=g.centre_bearing, distance=g.distance or 0.0,
            has_distance=g.distance is not None, occluded=g.occluded, confidence=g.confidence))
    for f in det.flags:
        out.flags.append(FlagObservation(
            flag=getattr(FlagObservation, f.name or "UNKNOWN"),
            end={"blue": FlagObservation.END_BLUE, "yellow": FlagObservation.END_YELLOW}.get(
                f.end or "", FlagObservation.END_UNKNOWN), bearing=f.bearing,
            distance=f.distance or 0.0, has_distance=f.distance is not None, size=f.size,
            confidence=f.confidence))
    for o in det.objects:
        out.objects.append(ObjectObservation(
            kind=kinds[o.kind], bearing=o.bearing, distance=o.distance or 0.0,
            has_distance=o.distance is not None, size=o.size, confidence=o.confidence))
    return out


def test_the_message_of_rendered_scenes_is_the_keyword_built_one() -> None:
    """observations_msg sets each field of argument-less messages (the fast constructor of
    omni_runtime.fast_init, as the node's publisher installs it): every field equals the
    message built with keywords, goals, flags and objects, on scenes with all of them."""
    speed_up(VisionObservations)
    detector = VisionDetector(MirrorModel())
    renderer = OmniCameraRenderer(F, MirrorModel(), noise_std=3.0, seed=4)
    kinds: set[str] = set()
    for k in range(12):
        pose = (-3.0 + 0.5 * k, 1.5 - 0.3 * k, 0.5 * k)
        others = [RobotDisc(pose[0] + 1.2, pose[1] - 0.4, team="cyan"),
                  RobotDisc(pose[0] - 0.8, pose[1] + 1.0, team="magenta")]
        det = detector.detect(renderer.render(pose, others, (pose[0] + 1.0, pose[1] + 0.6,
                                                              F.ball_radius)))
        kinds |= {o.kind for o in det.objects}
        kinds |= {name for name, seen in (("goal", det.goals), ("flag", det.flags)) if seen}
        msg = observations_msg(det)
        assert msg == _message_with_keywords(det), det
    assert {"ball", "robot_cyan", "robot_magenta", "goal", "flag"} <= kinds, kinds

def test_image_topic_parameter_and_run_time_changes(ros: RosHarness) -> None:
    node, pub, inbox = _setup(ros, topic="camera/omni", image_topic="camera/omni")
    img = RENDERER.render(POSE, [ROBOT], BALL)
    pub.publish(_msg(img, 3.0))
    _check_scene(inbox.wait_count(1)[0])
    # a flag map that shrinks with the radius is refused with the reason, the old one kept
    res = node.set_parameters_atomically([
        Parameter("flag_map.coefficients", value=[0.1, 0.2]),
        Parameter("flag_map.radius_range", value=[50.0, 90.0])])
    assert not res.successful and "decreasing" in res.reason, res.reason
    assert node.params["flag_map.coefficients"] == [0.0]
    # a new image size is accepted: the old size is then refused
    [ok] = node.set_parameters([Parameter("mirror.width", value=320)])
    assert ok.successful, ok.reason
    pub.publish(_msg(img, 3.1))
    ros.spin_until(lambda: sum(node.rejections.values()) >= 1, what="a rejection")
    assert "320 x 240" in " ".join(node.rejections)
    node.set_parameters([Parameter("mirror.width", value=240)])
    pub.publish(_msg(img, 3.2))
    assert inbox.wait_count(2)[1].header.stamp == sec_to_stamp(3.2)


def test_a_bad_configuration_is_refused_at_start(ros: RosHarness) -> None:
    with pytest.raises(ParameterError, match="FlagDistanceMap"):
        ros.add_node(VisionNode, "vision", parameter_overrides={
            "flag_map.coefficients": [0.2, 0.1], "flag_map.radius_range": [90.0, 50.0]})
    with pytest.raises(ParameterError, match=r"colour.yellow.hue"):
        ros.add_node(VisionNode, "vision2", parameter_overrides={"colour.yellow.hue": [40.0,
                                                                                        400.0]})
