"""Cost of one team world-model fusion step (chapter 7.1), with its accuracy on the side.

Run from the repository root: ``python bench/bench_world_model.py [--steps N] [--seed S]``.

Scene: four own robots report at 30 Hz; each sees the ball and six opponents (the 4 x (ball + 6
obstacles) of the issue), all moving (the ball rolling and bouncing off the field's edges at
up to 4 m/s, opponents wandering at up to 2 m/s). A sighting's noise grows with its distance from
the robot (sigma = 0.02 + 0.03 d, seeded Gaussian), and so does its reported covariance.
One step is :meth:`WorldModelConstructor.step`: checking the four reports, then fusing them
(association, Kalman filters, confidences, possession). The figure is the mean CPU time of a
step after a warm-up (``time.thread_time``: time other processes take does not count, though a
busy machine still slows a step), as microseconds and as a share of one core at the 30 Hz
vision rate (the target is under 5 %). No assertion on any figure.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from world_model.fusion import ObjectKind, Report, Sighting, WorldModelConstructor

RATE = 30.0  # Hz, vision and world model
HALF = (6.0, 4.0)  # half field, m
ROBOTS = ("r1", "r2", "r3", "r4")
N_OPPONENTS = 6
MATCH = 0.5  # m: an opponent with no track this near is counted as missed


def _sighting(kind: ObjectKind, x: float, y: float, rx: float, ry: float,
              rng: np.random.Generator) -> Sighting:
    d = math.hypot(x - rx, y - ry)
    s = 0.02 + 0.03 * d
    return Sighting(kind=kind, x=x + rng.normal(0, s), y=y + rng.normal(0, s),
                    covariance=(s * s, 0.0, 0.0, s * s), confidence=0.9)


def _bounce(p: np.ndarray, v: np.ndarray) -> None:
    for i in range(2):
        if abs(p[i]) > HALF[i]:
            p[i] = math.copysign(HALF[i], p[i])
            v[i] = -v[i]


def run(steps: int, seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    dt = 1.0 / RATE
    own = np.array([[-5.0, 0.0], [-2.0, 2.0], [-2.0, -2.0], [1.0, 0.0]])
    own_v = rng.uniform(-1.0, 1.0, (4, 2))
    opp = rng.uniform(-1.0, 1.0, (N_OPPONENTS, 2)) * np.array(HALF) * 0.8
    opp_v = rng.uniform(-1.0, 1.0, (N_OPPONENTS, 2))
    ball, ball_v = np.array([0.0, 0.0]), np.array([3.0, 2.0])
    wm = WorldModelConstructor("cyan", ROBOTS)
    warmup = min(60, steps // 4)
    cost = 0.0
    reach = wm.params.max_sighting_distance
    known = in_reach = 0

    def visible(p: np.ndarray) -> bool:
        """Within ``max_sighting_distance`` of some robot."""
        return any(math.hypot(float(p[0] - r[0]), float(p[1] - r[1])) <= reach for r in own)

    opp_missed = 0
    ball_err: list[float] = []
    opp_err: list[float] = []
    opp_count: list[int] = []
    for k in range(steps):
        t = k * dt
        for p, v, vmax in ((own, own_v, 1.5), (opp, opp_v, 2.0)):
            v += rng.normal(0.0, 0.5, v.shape) * dt
            np.clip(v, -vmax / math.sqrt(2), vmax / math.sqrt(2), out=v)
            p += v * dt
            for i in range(len(p)):
                _bounce(p[i], v[i])
        ball += ball_v * dt
        _bounce(ball, ball_v)
        reports = []
        for i, name in enumerate(ROBOTS):
            rx, ry = own[i]
            reports.append(Report(
                team="cyan", robot=name, stamp=t, x=float(rx), y=float(ry),
                pose_covariance=(1e-3, 0.0, 0.0, 0.0, 1e-3, 0.0, 0.0, 0.0, 1e-4),
                vx=float(own_v[i, 0]), vy=float(own_v[i, 1]), pose_confidence=0.9,
                ball=_sighting(ObjectKind.BALL, float(ball[0]), float(ball[1]), rx, ry, rng),
                obstacles=tuple(_sighting(ObjectKind.OPPONENT, float(o[0]), float(o[1]), rx, ry,
                                          rng) for o in opp)))
        t0 = time.thread_time()
        model = wm.step(t, reports)
        elapsed = time.thread_time() - t0
        if k < warmup:
            continue
        cost += elapsed
        if visible(ball):
            in_reach += 1
            known += model.ball_known
            if model.ball is not None and model.ball_known:
                ball_err.append(math.hypot(model.ball.x - ball[0], model.ball.y - ball[1]))
        opp_count.append(len(model.opponents))
        for o in opp:
            if not visible(o):
                continue
            d = min((math.hypot(e.x - o[0], e.y - o[1]) for e in model.opponents),
                    default=math.inf)
            if d <= MATCH:
                opp_err.append(d)
            else:
                opp_missed += 1
    n = steps - warmup
    us = cost / n * 1e6

    def rms(e: list[float]) -> float:
        return math.sqrt(sum(x * x for x in e) / len(e)) if e else math.nan

    return {"us_per_step": us, "core_percent_at_30hz": us * 1e-6 * RATE * 100.0,
            "ball_rms_m": rms(ball_err), "opponent_rms_m": rms(opp_err),
            "ball_known_share": known / max(1, in_reach),
            "opponent_missed_share": opp_missed / max(1, opp_missed + len(opp_err)),
            "opponents_mean": sum(opp_count) / max(1, len(opp_count)),
            "speed_gated": float(wm.stats["speed gated"]),
            "manoeuvres": float(wm.stats["manoeuvres"]), "steps": float(n)}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=900, help="fusion steps (30 per second)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    r = run(args.steps, args.seed)
    print(f"world model fusion, {len(ROBOTS)} reporters x (ball + {N_OPPONENTS} obstacles), "
          f"{int(r['steps'])} steps after warm-up")
    print(f"  cost:      {r['us_per_step']:.0f} CPU us/step = {r['core_percent_at_30hz']:.2f} % "
          "of a core at 30 Hz (target < 5 %)")
    print(f"  ball:      RMS error {r['ball_rms_m'] * 100:.1f} cm while some robot is within "
          f"reach, known {r['ball_known_share'] * 100:.1f} % of that time "
          f"({int(r['manoeuvres'])} manoeuvres, {int(r['speed_gated'])} sightings speed-gated)")
    print(f"  opponents: RMS error {r['opponent_rms_m'] * 100:.1f} cm of those within reach; "
          f"{r['opponent_missed_share'] * 100:.1f} % of them without a track within "
          f"{MATCH} m; {r['opponents_mean']:.2f} tracks on average for {N_OPPONENTS}")


if __name__ == "__main__":
    main()
