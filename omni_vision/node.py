"""Vision node: omni-camera images in, goal, flag, ball and robot observations out (5.1-5.3).

Subscribes ``image_topic`` (``sensor_msgs/Image``, ``rgb8`` or ``bgr8``, of the mirror model's
size; any camera driver can feed it) and publishes, for every image and stamped with its stamp,
one ``observations`` (``omni_msgs/VisionObservations``, frame ``<team>/<robot>/base_link`` from
the namespace), also when nothing is seen. The work is :class:`~omni_vision.detect.VisionDetector`
(polar segmentation, goal posts, flags, ball, robots); this adapter only converts.

An image it cannot read (another encoding, another size than ``mirror.width`` x
``mirror.height``, a row step shorter than a row, data not ``step * height`` bytes, empty) is
refused, counted on ``/diagnostics`` and answered with nothing. Parameters (mirror model, colour
thresholds, field sizes, the flag distance map) may change at run time; a combination the
detector refuses (e.g. a mirror annulus outside the image) is refused with the reason and the
old detector kept.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from omni_msgs.msg import FlagObservation, GoalObservation, ObjectObservation, VisionObservations
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

from omni_runtime import qos
from omni_runtime.field import FieldGeometry
from omni_runtime.names import base_frame_of
from omni_runtime.node import OmniNode
from omni_runtime.params import Param, ParameterError, section_params, section_values
from omni_vision.detect import (
    Detections,
    FlagDistanceMap,
    VisionConfig,
    VisionDetector,
)
from omni_vision.mirror import MirrorModel
from omni_vision.segmentation import ColourThresholds, PixelOrder

__all__ = ["OPENCV_THREADS", "VisionNode", "detector_from_params", "observations_msg",
           "use_opencv_threads"]

#: OpenCV's worker threads of a process (process-wide): for the vision node and the camera
#: renderer of the simulator, the same measured default.
OPENCV_THREADS = Param(
    "opencv_threads", 1, "OpenCV worker threads of this process (0: OpenCV's default, one per "
    "core; on 2 busy cores its pool cost 0.03 to 0.4 ms more CPU a camera image than one "
    "thread, which never cost more: bench_camera.py)", min=0, max=64, read_only=True)


def use_opencv_threads(count: int) -> None:
    """Set OpenCV's worker threads of this process (``OPENCV_THREADS``; 0: OpenCV's default)."""
    import cv2

    cv2.setNumThreads(count or -1)  # -1: OpenCV's default

_DEG = math.pi / 180.0
_MIRROR = MirrorModel()
_FIELD = FieldGeometry()
_CONFIG = VisionConfig()

_COLOUR_PARAMS: tuple[Param, ...] = tuple(
    Param(f"colour.{key}", value, f"{key.split('.')[0]} class: {key.split('.')[1]} interval "
          f"[low, high], {'deg (low > high wraps through red)' if key.endswith('hue') else '0..1'}",
          min=0.0, max=360.0 if key.endswith("hue") else 1.0)
    for key, value in ColourThresholds().to_mapping().items()
)

_GOALS = {"yellow": GoalObservation.YELLOW, "blue": GoalObservation.BLUE}
_FLAGS = {"FRONT_LEFT": FlagObservation.FRONT_LEFT, "FRONT_RIGHT": FlagObservation.FRONT_RIGHT,
          "BACK_LEFT": FlagObservation.BACK_LEFT, "BACK_RIGHT": FlagObservation.BACK_RIGHT}
_FIELD_LIMITS: dict[str, tuple[float, float, str]] = {
    "post_radius": (0.001, 0.5, "goal post radius, m"),
    "flag_radius": (0.001, 0.5, "corner flag radius, m"),
    "ball_radius": (0.01, 0.5, "ball radius, m"),
    "goal_height": (0.1, 5.0, "goal height, m"),
}
_ENDS = {"blue": FlagObservation.END_BLUE, "yellow": FlagObservation.END_YELLOW}
_KINDS = {"ball": ObjectObservation.BALL, "robot_cyan": ObjectObservation.ROBOT_CYAN,
          "robot_magenta": ObjectObservation.ROBOT_MAGENTA,
          "obstacle": ObjectObservation.OBSTACLE}
_ORDERS: dict[str, PixelOrder] = {"rgb8": "rgb", "bgr8": "bgr"}


def detector_from_params(p: dict[str, Any]) -> VisionDetector:
    """The detector of the node's parameter values; ValueError naming what is wrong."""
    derived = {name: (None if p[f"mirror.{name}"] < 0.0 else p[f"mirror.{name}"])
               for name in ("cx", "cy", "r_max", "r_min")}
    mirror = MirrorModel(width=p["mirror.width"], height=p["mirror.height"],
                         focus_height=p["mirror.focus_height"],
                         min_elevation=p["mirror.min_elevation"],
                         max_elevation=p["mirror.max_elevation"], **derived)
    thresholds = ColourThresholds.from_mapping(
        {k.removeprefix("colour."): v for k, v in p.items() if k.startswith("colour.")})
    geometry = FieldGeometry.from_mapping(section_values("field", p))
    config = VisionConfig(thresholds=thresholds, field=geometry,
                          bearing_samples=p["polar.bearing_samples"],
                          min_goal_area=p["goal.min_area"], max_goal_gap=p["goal.max_gap"],
                          occlusion_margin=p["goal.occlusion_margin"],
                          min_ball_area=p["ball.min_area"], max_balls=p["ball.max_count"],
                          min_robot_area=p["robot.min_area"])
    coefficients = list(p["flag_map.coefficients"])
    flag_map = None
    if any(c != 0.0 for c in coefficients):
        flag_map = FlagDistanceMap(tuple(coefficients), tuple(p["flag_map.radius_range"]))
    return VisionDetector(mirror, config, flag_map)


def _bearing(b: float) -> float:
    """A bearing for the message: finite, in [-pi, pi) (the core's are already)."""
    if not math.isfinite(b):
        return 0.0
    return -math.pi if b >= math.pi else max(-math.pi, b)


def _distance(d: float | None) -> tuple[float, bool]:
    if d is None or not math.isfinite(d) or d <= 0.0:
        return 0.0, False
    return float(d), True


def observations_msg(det: Detections) -> VisionObservations:
    """The message of one image's detections (header left to the caller).

    Each message is made with no arguments and its fields set one by one: the node's publisher
    gave the classes ``omni_runtime.fast_init``'s constructor, which only the no-argument call
    takes (with keywords rosidl's own runs: 46 -> 20 us a frame of 12 observations)."""
    out = VisionObservations()
    for g in det.goals:
        gm = GoalObservation()
        gm.goal = _GOALS[g.goal]
        gm.left_bearing = _bearing(g.left_bearing)
        gm.right_bearing = _bearing(g.right_bearing)
        gm.centre_bearing = _bearing(g.centre_bearing)
        gm.distance, gm.has_distance = _distance(g.distance)
        gm.occluded = g.occluded
        gm.confidence = float(g.confidence)
        out.goals.append(gm)
    for f in det.flags:
        fm = FlagObservation()
        fm.flag = _FLAGS.get(f.name or "", FlagObservation.UNKNOWN)
        fm.end = _ENDS.get(f.end or "", FlagObservation.END_UNKNOWN)
        fm.bearing = _bearing(f.bearing)
        fm.distance, fm.has_distance = _distance(f.distance)
        fm.size = float(f.size)
        fm.confidence = float(f.confidence)
        out.flags.append(fm)
    for o in det.objects:
        om = ObjectObservation()
        om.kind = _KINDS[o.kind]
        om.bearing = _bearing(o.bearing)
        om.distance, om.has_distance = _distance(o.distance)
        om.size = float(o.size)
        om.confidence = float(o.confidence)
        out.objects.append(om)
    return out


class _RefusedError(ValueError):
    """An image the node cannot read; the message says why."""


class VisionNode(OmniNode):
    """Images -> observations (see module docstring)."""

    PARAMS = (
        OPENCV_THREADS,
        Param("image_topic", "image", "topic of the omni-camera images (sensor_msgs/Image, "
              "rgb8 or bgr8)", read_only=True),
        Param("base_frame", "", "frame of the observations; empty: <team>/<robot>/base_link"),
        Param("mirror.width", _MIRROR.width, "image width, px", min=16, max=8192),
        Param("mirror.height", _MIRROR.height, "image height, px", min=16, max=8192),
        Param("mirror.focus_height", _MIRROR.focus_height,
              "height of the mirror's focus above the carpet, m (eq. 32)", min=0.05, max=5.0),
        Param("mirror.min_elevation", _MIRROR.min_elevation,
              "elevation imaged at r_min, rad", min=-1.57, max=1.0),
        Param("mirror.max_elevation", _MIRROR.max_elevation,
              "elevation imaged at r_max, rad (below the eq. 32 asymptote, 1.144)",
              min=-1.5, max=1.14),
        Param("mirror.cx", -1.0, "image column of the mirror's axis, px; -1: the centre",
              min=-1.0, max=8192.0),
        Param("mirror.cy", -1.0, "image row of the mirror's axis, px; -1: the centre",
              min=-1.0, max=8192.0),
        Param("mirror.r_max", -1.0, "image radius of max_elevation, px; -1: 2 px inside the "
              "nearest border", min=-1.0, max=8192.0),
        Param("mirror.r_min", -1.0, "image radius of min_elevation, px; -1: the linear map "
              "through r = 0 at -90 deg", min=-1.0, max=8192.0),
        Param("polar.bearing_samples", _CONFIG.bearing_samples,
              "rows of the polar grid (bearing resolution 360 deg / rows)", min=90, max=4096),
        *_COLOUR_PARAMS,
        *section_params("field", _FIELD, _FIELD_LIMITS),
        Param("goal.min_area", _CONFIG.min_goal_area, "polar samples a goal needs", min=1,
              max=100000),
        Param("goal.max_gap", _CONFIG.max_goal_gap, "widest gap an occluder may cut into a "
              "goal, rad", min=0.0, max=math.pi),
        Param("goal.occlusion_margin", _CONFIG.occlusion_margin, "a robot this close to a "
              "goal's interval occludes it, rad", min=0.0, max=0.5),
        Param("ball.min_area", _CONFIG.min_ball_area, "polar samples a ball needs", min=1,
              max=100000),
        Param("ball.max_count", _CONFIG.max_balls, "balls reported, most confident first",
              min=0, max=100),
        Param("robot.min_area", _CONFIG.min_robot_area, "polar samples a robot or obstacle "
              "needs", min=1, max=100000),
        Param("flag_map.coefficients", [0.0], "flag distance map from calibration images "
              "(omni_vision.detect.build_flag_distance_map): 1/d polynomial in the normalised "
              "base radius; [0.0]: none, the mirror model gives the distance"),
        Param("flag_map.radius_range", [0.0, 0.0], "the flag distance map's calibrated base "
              "radii [low, high], px", min=0.0, max=8192.0),
    )

    def __init__(self, name: str = "vision", **kw: Any) -> None:
        super().__init__(name, **kw)
        use_opencv_threads(self.params["opencv_threads"])
        try:
            self._detector = detector_from_params(self.params)
        except ValueError as e:
            raise ParameterError(f"{self.get_fully_qualified_name()}: {e}") from None
        self._default_frame = base_frame_of(self.get_namespace())
        self._frame = self.params["base_frame"] or self._default_frame
        self._images = 0
        self._seconds = 0.0
        self.add_on_set_parameters_callback(self._check_change)
        self._pub = self.create_publisher(VisionObservations, "observations", qos.SENSOR)
        self.create_subscription(Image, self.params["image_topic"], self._on_image, qos.IMAGE)

    # -- parameters -------------------------------------------------------------------------
    def _check_change(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse a change the detector cannot be built with (the typed checks ran before)."""
        proposed = dict(self.params)
        proposed.update({p.name: p.value for p in params if p.name in proposed})
        try:
            detector_from_params(proposed)
        except (ValueError, TypeError) as e:
            self.get_logger().warning(f"refused: {e}")
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def on_parameters_changed(self, names: list[str]) -> None:
        self._detector = detector_from_params(self.params)
        self._frame = self.params["base_frame"] or self._default_frame

    def diagnostic_values(self) -> dict[str, str]:
        mean = self._seconds / self._images * 1e3 if self._images else 0.0
        return {"images": str(self._images), "ms per image": f"{mean:.2f}"}

    # -- images -----------------------------------------------------------------------------
    def _decode(self, msg: Image) -> tuple[np.ndarray, PixelOrder]:
        """The image as an (H, W, 3) uint8 view, or _RefusedError with what is wrong."""
        order = _ORDERS.get(msg.encoding)
        if order is None:
            raise _RefusedError(f"image encoding {msg.encoding!r}: rgb8 or bgr8 is accepted")
        m = self._detector.mirror
        h, w, step = int(msg.height), int(msg.width), int(msg.step)
        if h == 0 or w == 0:
            raise _RefusedError(f"empty image ({w} x {h} px)")
        if (w, h) != (m.width, m.height):
            raise _RefusedError(f"image of {w} x {h} px: the mirror model expects {m.width} x "
                                f"{m.height} (parameters mirror.width, mirror.height)")
        if step < 3 * w:
            raise _RefusedError(f"image step {step} bytes is shorter than a row of {w} "
                                f"three-byte pixels ({3 * w} bytes)")
        if len(msg.data) != step * h:
            raise _RefusedError(f"image data of {len(msg.data)} bytes: step {step} x height "
                                f"{h} = {step * h} bytes are needed")
        raw = np.frombuffer(msg.data, np.uint8).reshape(h, step)
        return np.ascontiguousarray(raw[:, :3 * w]).reshape(h, w, 3), order

    def _on_image(self, msg: Image) -> None:
        try:
            image, order = self._decode(msg)
        except _RefusedError as e:
            self.reject(str(e))
            return
        t0 = time.perf_counter()
        try:
            det = self._detector.detect(image, order)
        except Exception as e:  # a bug must not stop the robot's vision: counted and logged
            self.get_logger().error(f"vision failed on an image: {type(e).__name__}: {e}")
            self.reject("vision failed on an image")
            return
        self._seconds += time.perf_counter() - t0
        self._images += 1
        out = observations_msg(det)
        out.header.stamp = msg.header.stamp
        out.header.frame_id = self._frame
        self._pub.publish(out)
