"""Camera node: ``sensor_msgs/Image`` from an OpenCV capture device or a video file.

On a real robot the omni-camera image comes from a camera, not from the motor board. This node
publishes ``image`` (``sensor_msgs/Image``, ``bgr8`` or ``rgb8``, stamped with the node clock when
the frame is read) at ``rate`` from ``source`` (:class:`~omni_camera.source.FrameSource`: a
device index, a device path or a video file, optionally looped), so the vision node
(``omni_vision``, whose input is its ``image_topic`` parameter) sees it as it sees the
simulator's. Any other ROS camera driver can feed the vision node instead.

A source that cannot be opened is refused at start with what was given. A device that stops
giving frames is counted (``/diagnostics``) and reopened after ``reopen_after`` failures in a
row; a file that ends without ``loop`` stops the stream (reported). A file may wait for its
subscribers (``wait_subscribers``) before its first frame.

    omni-node camera --namespace /cyan/r1 --ros-args -p source:=/dev/video0 -p rate:=30.0
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import Image

from omni_camera.source import FrameSource
from omni_runtime import qos
from omni_runtime.names import base_frame_of
from omni_runtime.node import OmniNode
from omni_runtime.params import Param, ParameterError

__all__ = ["CameraNode"]


class CameraNode(OmniNode):
    """Capture device or video file -> ``image`` (see module docstring)."""

    PARAMS = (
        Param("source", "0", "capture device index (0), device path (/dev/video0), video file "
              "or URL"),
        Param("loop", False, "start a video file again when it ends"),
        Param("rate", 30.0, "images per second, Hz; 0: the file's own frame rate (30 if it "
              "does not say)", min=0.0, max=240.0),
        Param("width", 0, "resize to this width, px (0: as captured)", min=0, max=8192),
        Param("height", 0, "resize to this height, px (0: as captured)", min=0, max=8192),
        Param("encoding", "bgr8", "pixel order of the published image",
              choices=("bgr8", "rgb8")),
        Param("topic", "image", "topic of the images"),
        Param("frame_id", "", "frame of the images; empty: <team>/<robot>/base_link"),
        Param("reopen_after", 30, "a device failing this many reads in a row is reopened",
              min=1, max=100_000),
        Param("wait_subscribers", 0, "a video file starts playing once this many subscribers "
              "are matched, so none misses its first frames (0: at once)", min=0, max=1000),
    )

    def __init__(self, name: str = "camera", **kw: Any) -> None:
        super().__init__(name, **kw)
        p = self.params
        if (p["width"] == 0) != (p["height"] == 0):
            raise ParameterError(f"{self.get_fully_qualified_name()}: parameters 'width' and "
                                 f"'height' are {p['width']} and {p['height']}; allowed: both "
                                 "0 (as captured) or both > 0")
        self._size = (p["width"], p["height"]) if p["width"] else None
        self.source = self._open()
        self._frame = p["frame_id"] or base_frame_of(self.get_namespace())
        self._failures = 0
        self.published = 0
        self._pub = self.create_publisher(Image, p["topic"], qos.IMAGE)
        rate = p["rate"] or self.source.fps or 30.0
        self._timer = self.create_timer(1.0 / rate, self._on_timer,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _open(self) -> FrameSource:
        try:
            return FrameSource(self.params["source"], loop=self.params["loop"], size=self._size)
        except ValueError as err:
            raise ParameterError(f"{self.get_fully_qualified_name()}: parameter 'source': "
                                 f"{err}") from None

    def diagnostic_values(self) -> dict[str, str]:
        s = self.source
        return {"source": s.source, "images": str(self.published), "loops": str(s.loops),
                "ended": str(s.ended)}

    def _on_timer(self) -> None:
        if (self.source.is_file and not self.source.frames
                and self._pub.get_subscription_count() < self.params["wait_subscribers"]):
            return
        frame = self.source.read()
        if frame is None:
            if self.source.ended:
                self.get_logger().info(f"end of {self.source.source}; no more images")
                self._timer.cancel()
                return
            self.reject("no frame from the capture device")
            self._failures += 1
            if self._failures >= self.params["reopen_after"]:
                self._failures = 0
                self.source.close()
                try:
                    self.source = self._open()
                except ParameterError as err:
                    self.get_logger().error(str(err), throttle_duration_sec=5.0)
            return
        self._failures = 0
        self._pub.publish(self.image_msg(frame))
        self.published += 1

    def image_msg(self, frame: np.ndarray) -> Image:
        """A BGR frame as the ``Image`` this node publishes (now, in its frame and encoding)."""
        if self.params["encoding"] == "rgb8":
            frame = np.ascontiguousarray(frame[:, :, ::-1])
        h, w = frame.shape[:2]
        msg = Image(height=h, width=w, encoding=self.params["encoding"], is_bigendian=0,
                    step=3 * w)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self._frame
        msg.data = frame.tobytes()
        return msg

    def destroy_node(self) -> None:
        self.source.close()
        super().destroy_node()
