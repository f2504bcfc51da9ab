"""The one frame schedule the simulator renders by and localization waits by."""

from __future__ import annotations

from omni_runtime.schedule import frame_due


def test_camera_frames_fall_on_the_first_tick_at_or_after_each_period() -> None:
    # 100 Hz ticks, 30 Hz camera: frames at 0, 1/30, 2/30 ... land on ticks 0, 4, 7, 10, 14 ...
    ticks = [k for k in range(21) if frame_due(k * 0.01, (k - 1) * 0.01 if k else None, 1 / 30)]
    assert ticks == [0, 4, 7, 10, 14, 17, 20]
    # 30 frames in every simulated second
    assert sum(frame_due(k * 0.01, (k - 1) * 0.01 if k else None, 1 / 30)
               for k in range(100, 200)) == 30


def test_no_stream_and_first_stamp() -> None:
    assert not frame_due(0.05, 0.04, 0.0)
    assert frame_due(0.0, None, 0.1)
    assert not frame_due(0.05, None, 0.1)
    assert frame_due(0.1, 0.09, 0.1)
