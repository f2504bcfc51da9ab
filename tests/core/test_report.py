"""omni_bringup.report draws a readable PNG of a hand-made match: field, trajectories, a shot,
the score timeline."""

from __future__ import annotations

import math

import cv2
import numpy as np

from omni_bringup.match_stats import Command, Kick, Track, summarize
from omni_bringup.report import write_report


def test_the_report_is_a_png_of_the_field_with_the_match_drawn_on_it(tmp_path):
    robots = ("cyan/r1", "magenta/r1")
    rows = []
    for i in range(301):
        t = i * 0.01
        ball = (4.0 + 5.0 * (t - 1.0), 0.0, 5.0, 0.0) if t >= 1.0 else (4.0, 0.0, 0.0, 0.0)
        rows.append([t, *ball, -2.0 + t, math.sin(t), 0.0, 3.0, -t, math.pi])
    track = Track.from_rows(robots, rows)
    commands = [Command(0.0, "START"), Command(1.4, "STOP"), Command(1.4, "GOAL", "cyan")]
    stats = summarize(track, commands=commands, kicks=[Kick(1.0, "cyan/r1")])
    assert len(stats.shots) == 1
    blank = write_report(tmp_path / "blank.png", Track.from_rows(robots, rows[:1]),
                         summarize(Track.from_rows(robots, rows[:1])), {}, "empty")
    out = write_report(tmp_path / "sub" / "r.png", track, stats, {"cyan": 1, "magenta": 0},
                       "test match")
    image = cv2.imread(str(out))
    assert image is not None and image.shape == (800, 1600, 3)
    # the carpet's green dominates the field panel; the trajectories and the shot change pixels
    left = image[:, :1000]
    green = (left[:, :, 1] > 100) & (left[:, :, 0] < 80) & (left[:, :, 2] < 80)
    assert green.mean() > 0.3
    empty = cv2.imread(str(blank))
    assert empty is not None and empty.shape == image.shape
    assert np.abs(image.astype(int) - empty.astype(int)).sum() > 0
