"""Cost of the omni-camera renderer (sim_bridge.camera): ms per image at the default size, and the
CPU time of eight cameras at 30 Hz per simulated second (targets: < 2 ms an image, < 0.5 s of a
core per simulated second, i.e. 240 images in under 0.5 s). Prints figures, asserts nothing.

    python bench/bench_camera.py [--seconds 3] [--opencv-threads 1] [--json]

The scene is a match: four cyan and four magenta robots moving on the field, the ball rolling;
every robot renders its own camera each 1/30 s (the other seven robots and the ball in view).
OpenCV runs ``--opencv-threads`` worker threads (1, as the sim bridge's default; 0: OpenCV's
default, one per core): the CPU figures are the process's, all threads, the wall figures include
other load on the machine.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import cv2
import numpy as np

from omni_runtime.field import FieldGeometry
from omni_vision.mirror import MirrorModel
from sim_bridge.camera import OmniCameraRenderer, RobotDisc

CAMERAS = 8
RATE = 30.0


def _match_states(seconds: float, seed: int) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """Robot poses (8, 3) and the ball per camera tick: smooth random motion on the field."""
    rng = np.random.default_rng(seed)
    start = np.column_stack([rng.uniform(-5.0, 5.0, CAMERAS), rng.uniform(-3.5, 3.5, CAMERAS),
                             rng.uniform(-math.pi, math.pi, CAMERAS)])
    vel = rng.uniform(-1.5, 1.5, (CAMERAS, 3))
    ball0, ball_v = rng.uniform(-3.0, 3.0, 2), rng.uniform(-2.0, 2.0, 2)
    out = []
    for i in range(round(seconds * RATE)):
        t = i / RATE
        pose = start + vel * math.sin(t)  # stays on the field
        ball = ball0 + ball_v * math.sin(0.7 * t)
        out.append((pose, (float(ball[0]), float(ball[1]), 0.11)))
    return out


def _run(renderer: OmniCameraRenderer, states: list[tuple[np.ndarray, tuple[float, float, float]]],
         with_objects: bool) -> tuple[list[float], float, float]:
    """Per-image wall times (s), total wall and total CPU time (s) of all cameras."""
    per: list[float] = []
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for poses, ball in states:
        discs = [RobotDisc(float(p[0]), float(p[1]), team="cyan" if i < 4 else "magenta")
                 for i, p in enumerate(poses)] if with_objects else []
        for i in range(CAMERAS):
            t0 = time.perf_counter()
            others = discs[:i] + discs[i + 1:]
            renderer.render(poses[i], others, ball if with_objects else None)
            per.append(time.perf_counter() - t0)
    return per, time.perf_counter() - wall0, time.process_time() - cpu0


def measure(seconds: float, seed: int = 1) -> dict[str, float]:
    field, mirror = FieldGeometry(), MirrorModel()
    t0 = time.perf_counter()
    renderer = OmniCameraRenderer(field, mirror)
    setup_ms = (time.perf_counter() - t0) * 1e3
    noisy = OmniCameraRenderer(field, mirror, noise_std=3.0, seed=seed)
    states = _match_states(seconds, seed)
    _run(renderer, states[:10], True)  # warm-up
    figures: dict[str, float] = {"width": mirror.width, "height": mirror.height,
                                 "simulated_seconds": seconds, "setup_ms": setup_ms}
    for name, r, objects in (("match", renderer, True), ("empty", renderer, False),
                             ("match_noise3", noisy, True)):
        per, wall, cpu = _run(r, states, objects)
        ms = np.array(per) * 1e3
        figures[f"{name}_ms_median"] = float(np.median(ms))
        figures[f"{name}_ms_mean"] = float(ms.mean())
        figures[f"{name}_ms_p95"] = float(np.percentile(ms, 95))
        # CPU seconds the 8 cameras cost per simulated second (240 images)
        figures[f"{name}_cpu_s_per_sim_s"] = cpu / seconds
        figures[f"{name}_cpu_ms_per_image"] = cpu / len(per) * 1e3
        figures[f"{name}_wall_s_per_sim_s"] = wall / seconds
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="simulated seconds to render")
    parser.add_argument("--opencv-threads", type=int, default=1,
                        help="OpenCV worker threads (0: OpenCV's default)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    cv2.setNumThreads(args.opencv_threads or -1)
    f = measure(args.seconds)
    if args.json:
        print(json.dumps(f))
        return 0
    print(f"omni-camera renderer, {f['width']:.0f} x {f['height']:.0f} px, {CAMERAS} cameras at "
          f"{RATE:.0f} Hz, {args.seconds:g} simulated s (set-up {f['setup_ms']:.0f} ms), "
          f"{cv2.getNumThreads()} OpenCV threads; "
          "wall times include other load on the machine, CPU times do not")
    for name, label in (("match", "match (7 robots + ball in view)"),
                        ("empty", "empty field"),
                        ("match_noise3", "match, noise_std 3")):
        print(f"  {label:34s} {f[name + '_ms_median']:.2f} ms/image median, "
              f"{f[name + '_ms_p95']:.2f} p95, {f[name + '_cpu_ms_per_image']:.2f} CPU "
              "(target < 2 ms); "
              f"{f[name + '_cpu_s_per_sim_s']:.3f} s CPU per simulated s "
              f"(240 images; target < 0.5)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
