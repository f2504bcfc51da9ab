"""Speed of the simulator's own work (sim_bridge.world + camera): no ROS.

Run from the repository root: ``python bench/bench_sim.py [--json] [--seconds S] [--rate HZ]``.

Eight robots (the 4 + 4 kick-off line-up) drive with voltages that change every control tick
(100 Hz: a seeded random walk within +-u_max, so they accelerate, turn, collide and slip), a ball
rolls between them and every head's ball handler is on, so capture, dribbling and contact
bookkeeping run as in a match. ``World.step(0.01)`` is called once per control tick, as the
lockstep bridge does.

Printed, for physics only and again with all eight omni-cameras rendering at 30 Hz (on the
ticks :func:`omni_runtime.schedule.frame_due` gives, as the bridge does): simulated seconds per wall
second (real-time factor), wall time per physics step, the time per rendered image, and for
comparison pybullet's bare ``stepSimulation`` cost in the same scene (so the share of the Python
work per step shows). No assertion on any figure.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import pybullet as pb

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from omni_runtime.field import FieldGeometry
from omni_runtime.schedule import frame_due
from omni_vision.mirror import MirrorModel
from sim_bridge.camera import OmniCameraRenderer, RobotDisc
from sim_bridge.world import SimParams, World, default_robots

CONTROL_DT = 0.01  # s


def run(seconds: float, rate: float, seed: int, cameras: bool = False) -> dict[str, float]:
    field = FieldGeometry()
    camera = OmniCameraRenderer(field, MirrorModel(), noise_std=2.0, seed=seed) if cameras \
        else None
    render_s, images = 0.0, 0
    rng = np.random.default_rng(seed)
    with World(field, default_robots(field), params=SimParams(physics_rate=rate),
               seed=seed) as w:
        names = w.robot_names
        u_max = 24.0
        u = {n: np.zeros(3) for n in names}
        for n in names:
            for head in range(3):
                w.set_handler(n, head, True)
        w.place_ball(0.0, 0.0, vx=1.5, vy=0.7)
        ticks = round(seconds / CONTROL_DT)
        steps_per_tick = round(CONTROL_DT * rate)
        kicks = 0
        t0 = time.perf_counter()
        for tick in range(ticks):
            for n in names:
                u[n] = np.clip(u[n] + rng.normal(0.0, 1.5, 3), -u_max, u_max)
                w.set_voltages(n, u[n].tolist())
            if tick % 50 == 0:  # every 0.5 s whoever holds the ball kicks it on
                for n in names:
                    st = w.kicker_state(n)
                    if st.ball_head != 255:
                        kicks += int(w.kick(n, st.ball_head, 0.6))
            w.step(CONTROL_DT)
            t = tick * CONTROL_DT
            if camera is not None and frame_due(t, t - CONTROL_DT if tick else None, 1 / 30):
                r0 = time.perf_counter()
                states = {n: w.robot_state(n) for n in names}
                ball = w.ball_state()
                for n in names:
                    others = [RobotDisc(s[0], s[1], team="cyan" if o.startswith("cyan")
                                        else "magenta") for o, s in states.items() if o != n]
                    camera.render(states[n][:3], others, ball[:3])
                render_s += time.perf_counter() - r0
                images += len(names)
        wall = time.perf_counter() - t0
        physics_steps = ticks * steps_per_tick
        # Bare pybullet stepping of the same scene (robots keep their last joint forces only for
        # one step, so this is the engine's own cost, without any of the world's Python work).
        cid = w.client_id
        bare_n = min(physics_steps, 5000)
        t1 = time.perf_counter()
        for _ in range(bare_n):
            pb.stepSimulation(physicsClientId=cid)
        bare = (time.perf_counter() - t1) / bare_n
        touch = w.last_touch()
    return {
        "sim_seconds": ticks * CONTROL_DT,
        "wall_seconds": wall,
        "real_time_factor": ticks * CONTROL_DT / wall,
        "physics_rate_hz": rate,
        "physics_steps": float(physics_steps),
        "step_us": wall / physics_steps * 1e6,
        "bare_step_us": bare * 1e6,
        "control_tick_us": wall / ticks * 1e6,
        "kicks": float(kicks),
        "images": float(images),
        "image_ms": render_s / images * 1e3 if images else 0.0,
        "camera_core_share": render_s / (ticks * CONTROL_DT),
        "ball_touched": float(touch is not None),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds to run")
    ap.add_argument("--rate", type=float, default=SimParams().physics_rate,
                    help="physics rate, Hz (>= 500, a multiple of 100)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args(argv)
    if not (a.seconds > 0 and math.isfinite(a.seconds)):
        ap.error("--seconds must be a finite number > 0")
    if a.rate < 500 or abs(a.rate * CONTROL_DT - round(a.rate * CONTROL_DT)) > 1e-9:
        ap.error("--rate must be >= 500 Hz and a multiple of the 100 Hz control rate")
    physics = run(a.seconds, a.rate, a.seed)
    cams = run(a.seconds, a.rate, a.seed, cameras=True)
    if a.json:
        print(json.dumps({"physics_only": physics, "with_cameras": cams}, indent=2))
        return 0
    print(f"8 robots + ball, physics {physics['physics_rate_hz']:.0f} Hz, control "
          f"{1 / CONTROL_DT:.0f} Hz, {physics['sim_seconds']:.1f} sim s per run")
    print(f"physics only:        {physics['real_time_factor']:5.1f} x real time  "
          "(target >= 10 x, aim 20 x)")
    print(f"  per physics step    {physics['step_us']:.1f} us "
          f"(bare stepSimulation {physics['bare_step_us']:.1f} us)")
    print(f"  per control tick    {physics['control_tick_us']:.1f} us; "
          f"kicks fired {physics['kicks']:.0f}")
    print(f"with 8 cameras 30 Hz: {cams['real_time_factor']:5.1f} x real time")
    print(f"  per image           {cams['image_ms']:.2f} ms ({cams['images']:.0f} images; "
          "target < 2 ms)")
    print(f"  camera cost         {cams['camera_core_share']:.2f} core-s per sim s "
          "(target < 0.5)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
