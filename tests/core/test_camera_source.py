"""omni_camera.source without ROS: a written video plays back exactly, resized, looped; bad
frames, sizes and sources are refused with what was wrong."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from omni_camera.source import FrameSource, write_video


def _frames(n: int = 4) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    return [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(n)]


def test_a_written_video_plays_back_exactly_and_loops(tmp_path: Path) -> None:
    path, frames = tmp_path / "v.avi", _frames()
    write_video(path, frames, 25.0)
    src = FrameSource(str(path))
    assert src.is_file and src.fps == pytest.approx(25.0)
    for rgb in frames:
        bgr = src.read()
        assert bgr is not None and np.array_equal(bgr[:, :, ::-1], rgb)
    assert src.read() is None and src.ended
    looped = FrameSource(str(path), loop=True, size=(32, 24))
    shapes = [f.shape for f in (looped.read() for _ in range(len(frames) + 2)) if f is not None]
    assert shapes == [(24, 32, 3)] * (len(frames) + 2) and looped.loops == 1


def test_bad_input_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least one frame"):
        write_video(tmp_path / "v.avi", [])
    with pytest.raises(ValueError, match="shape"):
        write_video(tmp_path / "v.avi", [*_frames(1), np.zeros((10, 10, 3), np.uint8)])
    with pytest.raises(ValueError, match="cannot open video file"):
        (tmp_path / "junk.avi").write_bytes(b"junk")
        FrameSource(str(tmp_path / "junk.avi"))
    with pytest.raises(ValueError, match="capture device"):
        FrameSource(str(tmp_path / "missing.avi"))
