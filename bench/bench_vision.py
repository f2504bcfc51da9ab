"""Speed of omni-vision (omni_vision.detect.VisionDetector) on one core at the default image size
(240 x 240): frames per second (target >= 300) and CPU ms per frame (the best of ``--repeats``
passes over the frames: the machine's speed varies, the best pass is the least disturbed one),
with the accuracy of the goal posts and the ball on the same frames. Prints figures, asserts
nothing.

    python bench/bench_vision.py [--frames 300] [--repeats 3] [--json]

The frames are rendered first (not timed) by sim_bridge.camera: a match scene, the camera robot
and seven others moving over the field, the ball rolling, pixel noise of 3 grey levels. OpenCV
runs single-threaded (``cv2.setNumThreads(1)``); wall times include other load on the machine,
CPU times do not.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import cv2
import numpy as np

from omni_kinematics.geometry import wrap_angle
from omni_runtime.field import FieldGeometry
from omni_vision.detect import VisionDetector
from omni_vision.mirror import MirrorModel
from sim_bridge.camera import OmniCameraRenderer, RobotDisc

Pose = tuple[float, float, float]


def _frames(n: int, seed: int) -> list[tuple[np.ndarray, Pose, tuple[float, float, float]]]:
    field, mirror = FieldGeometry(), MirrorModel()
    renderer = OmniCameraRenderer(field, mirror, noise_std=3.0, seed=seed)
    rng = np.random.default_rng(seed)
    start = np.column_stack([rng.uniform(-5.0, 5.0, 8), rng.uniform(-3.5, 3.5, 8),
                             rng.uniform(-math.pi, math.pi, 8)])
    vel = rng.uniform(-1.5, 1.5, (8, 3))
    ball0, ball_v = rng.uniform(-3.0, 3.0, 2), rng.uniform(-2.0, 2.0, 2)
    out = []
    for i in range(n):
        t = i / 30.0
        poses = start + vel * math.sin(t)
        ball = ball0 + ball_v * math.sin(0.7 * t)
        ball3 = (float(ball[0]), float(ball[1]), field.ball_radius)
        others = [RobotDisc(float(p[0]), float(p[1]), team="cyan" if k < 4 else "magenta")
                  for k, p in enumerate(poses[1:], start=1)]
        pose = (float(poses[0, 0]), float(poses[0, 1]), float(poses[0, 2]))
        out.append((renderer.render(pose, others, ball3), pose, ball3))
    return out


def _accuracy(detector: VisionDetector, frames: list[tuple[np.ndarray, Pose,
                                                           tuple[float, float, float]]]
              ) -> dict[str, float]:
    """Post errors of the goals not marked occluded, ball bearing errors, in degrees."""
    field = detector.config.field
    posts: list[float] = []
    balls: list[float] = []
    occluded = 0
    for img, pose, ball in frames:
        det = detector.detect(img)
        for g in det.goals:
            if g.occluded:
                occluded += 1
                continue
            a, b = (wrap_angle(math.atan2(y - pose[1], x - pose[0]) - pose[2])
                    for x, y in field.goal_posts(g.goal))
            left, right = (a, b) if wrap_angle(a - b) > 0 else (b, a)
            posts += [abs(wrap_angle(g.left_bearing - left)),
                      abs(wrap_angle(g.right_bearing - right))]
        if det.balls:
            truth = wrap_angle(math.atan2(ball[1] - pose[1], ball[0] - pose[0]) - pose[2])
            balls.append(abs(wrap_angle(det.balls[0].bearing - truth)))
    p = np.degrees(np.array(posts or [math.nan]))
    b = np.degrees(np.array(balls or [math.nan]))
    return {"post_err_mean_deg": float(np.mean(p)), "post_err_max_deg": float(np.max(p)),
            "ball_err_mean_deg": float(np.mean(b)), "ball_err_p95_deg": float(np.percentile(b, 95)),
            "goals_occluded": float(occluded), "balls_seen": float(len(balls))}


def measure(n: int, seed: int = 1, repeats: int = 1) -> dict[str, float]:
    cv2.setNumThreads(1)
    mirror = MirrorModel()
    t0 = time.perf_counter()
    detector = VisionDetector(mirror)
    setup_ms = (time.perf_counter() - t0) * 1e3
    frames = _frames(n, seed)
    for img, _, _ in frames[:20]:  # warm-up
        detector.detect(img)
    per: list[float] = []
    wall = cpu = math.inf
    for _ in range(max(1, repeats)):
        pass_times = []
        cpu0, wall0 = time.process_time(), time.perf_counter()
        for img, _, _ in frames:
            t = time.perf_counter()
            detector.detect(img)
            pass_times.append(time.perf_counter() - t)
        pass_wall, pass_cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        if pass_cpu < cpu:
            wall, cpu, per = pass_wall, pass_cpu, pass_times
    ms = np.array(per) * 1e3
    figures = {"width": float(mirror.width), "height": float(mirror.height), "frames": float(n),
               "setup_ms": setup_ms, "ms_median": float(np.median(ms)),
               "ms_p95": float(np.percentile(ms, 95)), "fps_wall": n / wall, "fps_cpu": n / cpu,
               "cpu_ms_per_frame": cpu / n * 1e3, "repeats": float(max(1, repeats))}
    figures.update(_accuracy(detector, frames))
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--frames", type=int, default=300, help="frames to process")
    parser.add_argument("--repeats", type=int, default=3, help="timed passes, the best kept")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    f = measure(max(1, args.frames), repeats=args.repeats)
    if args.json:
        print(json.dumps(f))
        return 0
    print(f"omni-vision, {f['width']:.0f} x {f['height']:.0f} px, {f['frames']:.0f} match frames "
          f"(7 robots, ball, noise 3), one core (set-up {f['setup_ms']:.0f} ms)")
    print(f"  {f['cpu_ms_per_frame']:.3f} CPU ms/frame (best of {f['repeats']:.0f} passes): "
          f"{f['fps_cpu']:.0f} frames/s of CPU time, {f['fps_wall']:.0f} frames/s wall "
          f"(target >= 300); {f['ms_median']:.2f} ms/frame median, {f['ms_p95']:.2f} p95")
    print(f"  goal posts (not occluded): {f['post_err_mean_deg']:.2f} deg mean error, "
          f"{f['post_err_max_deg']:.2f} max; {f['goals_occluded']:.0f} goals marked occluded")
    print(f"  ball: {f['ball_err_mean_deg']:.2f} deg mean error, {f['ball_err_p95_deg']:.2f} p95, "
          f"seen in {f['balls_seen']:.0f} frames")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
