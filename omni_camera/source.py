"""Frames from an OpenCV capture device or a video file (pure, no ROS).

A source is a device index (``"0"``), a device path (``/dev/video0``), a video file, or anything
else ``cv2.VideoCapture`` opens (an RTSP or GStreamer URL). Frames come out as BGR ``uint8``
arrays of shape (H, W, 3), resized to ``size`` when one is given. A file can loop.
:func:`write_video` makes a file a source plays back exactly (recorded or rendered frames).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

__all__ = ["FrameSource", "write_video"]


class FrameSource:
    """One opened capture (see module docstring); ValueError when it cannot be opened."""

    def __init__(self, source: str, *, loop: bool = False,
                 size: tuple[int, int] | None = None) -> None:
        self.source = source
        self.loop = loop
        self.size = size
        self.is_file = Path(source).is_file()
        self.ended = False
        self.frames = 0
        self.loops = 0
        target: int | str = int(source) if source.isdigit() else source
        self._cap = cv2.VideoCapture(target)
        if not self._cap.isOpened():
            self._cap.release()
            what = "video file" if self.is_file else "capture device or URL"
            raise ValueError(f"cannot open {what} {source!r}; a device index (0), a device "
                             "path (/dev/video0) or a readable video file is needed")

    @property
    def fps(self) -> float:
        """The frame rate the capture reports, Hz (0 when it does not say)."""
        fps = float(self._cap.get(cv2.CAP_PROP_FPS))
        return fps if fps > 0.0 and fps == fps else 0.0

    def read(self) -> np.ndarray | None:
        """The next BGR frame; None when a device gives none or a file ended (not looping)."""
        if self.ended:
            return None
        ok, frame = self._cap.read()
        if not ok and self.is_file and self.loop and self.frames:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            self.loops += 1
            ok, frame = self._cap.read()
        if not ok or frame is None:
            if self.is_file:
                self.ended = True
            return None
        if frame.ndim == 2:
            frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        if self.size is not None and (frame.shape[1], frame.shape[0]) != self.size:
            frame = cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA)
        self.frames += 1
        return np.ascontiguousarray(frame[:, :, :3])

    def close(self) -> None:
        self._cap.release()


def write_video(path: Path, frames: Sequence[np.ndarray], fps: float = 30.0, *,
                order: str = "rgb") -> None:
    """``frames`` ((H, W, 3) uint8, ``order`` "rgb" or "bgr") as a lossless FFV1 video file.

    Lossless because colour segmentation reads goal and ball edges to a pixel: the 4:2:0
    chroma of MJPG or H.264 moves them by one or two (metres of position through the arcs).
    ValueError for no frames, frames of different sizes or a file OpenCV cannot write.
    """
    if not frames or order not in ("rgb", "bgr"):
        raise ValueError("write_video needs at least one frame and order 'rgb' or 'bgr'")
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"FFV1"), fps, (w, h))
    if not writer.isOpened():
        raise ValueError(f"cannot write an FFV1 video to {path} (use .avi or .mkv)")
    try:
        for frame in frames:
            if frame.shape != (h, w, 3) or frame.dtype != np.uint8:
                raise ValueError(f"frame of shape {frame.shape} {frame.dtype}: ({h}, {w}, 3) "
                                 "uint8 like the first is needed")
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR) if order == "rgb" else frame)
    finally:
        writer.release()
