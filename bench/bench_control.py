"""Chapter section 8 experiments on the eq. 15 plant, closed through :class:`OmniController`.

Run from the repository root: ``python bench/bench_control.py [--json] [--sweep]``.

The pose fed back is the true pose plus additive white Gaussian noise (eq. 42-43; sigma_x =
sigma_y = 0.01 m, sigma_theta = 0.01 rad by default, seeded). Control at 100 Hz, plant
(:class:`omni_kinematics.dynamics.OmniDynamics`) at 1 kHz with the voltages held in between.
All measures use the *true* pose.

* line: 1 m along +x from the field centre, heading held. Maximum distance across the line
  (an overshoot along it shows in the final error), and the distance to the end point 3 s after
  the reference stops.
* rotation: a pi/2 heading step in place, 3 s. "Maximum heading error" is the largest |error|
  from the first time the heading reaches the set angle (the first sign change of the error) to
  the end: overshoot and jitter, since the chapter's 0.03 pi cannot include the step itself. If
  the heading never gets there it is the final |error|. The 95 % rise time is shown too.
* sinusoid A: wavelength 5 m, 3.5 m peak-to-peak, one wavelength centred on the field centre,
  one full turn of the robot over the run. Maximum distance from the curve (geometric, not
  time-referenced).

Figures are printed for three gain sets: the chapter's; the calibrated ones, which
``omni-calibrate`` finds from the two step responses of section 4 (:mod:`omni_control.calibration`,
step-response criteria: overshoot, settling, noise); and ``ControlGains.tuned()``, tuned on these
tracking experiments themselves. With the mean ``OmniController.step`` time. No assertion on any
figure. ``--sweep`` repeats the search that chose ``ControlGains.tuned()``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from omni_control import calibration as cal
from omni_control.controller import ControlGains, OmniController
from omni_control.goals import Goal, Heading, LineGoal, PointGoal, sinusoid
from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.geometry import RobotParams, wrap_angle

CONTROL_DT = 0.01  # s, 100 Hz
PLANT_DT = 0.001  # s, 1 kHz
CHAPTER = {"line max deviation": (0.08, "m"), "line final error": (0.04, "m"),
           "rotation max heading error": (0.03 * math.pi, "rad"),
           "rotation rise time 95%": (None, "s"),
           "sinusoid max deviation": (0.12, "m")}
"""The chapter's figures (section 8); the sinusoid's 10-12 cm is quoted by its maximum."""
RISE_MAX = 0.75  # s, --sweep: slowest accepted 95 % rise of the pi/2 turn


@dataclass(frozen=True)
class Noise:
    """Eq. 42-43 feedback noise: standard deviations in m and rad, and the seed."""

    sigma_xy: float = 0.01
    sigma_theta: float = 0.01
    seed: int = 1


def run(gains: ControlGains, goal: Goal, seconds: float, noise: Noise, params: RobotParams,
        start: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Closed loop from ``start`` at rest, heading 0; rows ``t, x, y, theta`` of the true pose."""
    rng = np.random.default_rng(noise.seed)
    plant = OmniDynamics(params, *start)
    ctl = OmniController(params, gains)
    ctl.set_goal(goal)
    n = round(seconds / CONTROL_DT)
    sub = round(CONTROL_DT / PLANT_DT)
    out = np.empty((n + 1, 4))
    scale = np.array([noise.sigma_xy, noise.sigma_xy, noise.sigma_theta])
    for k in range(n + 1):
        t = k * CONTROL_DT
        out[k] = (t, plant.x, plant.y, plant.theta)
        nx, ny, nth = rng.standard_normal(3) * scale
        u = ctl.step((plant.x + nx, plant.y + ny, wrap_angle(plant.theta + nth)), t).u
        for _ in range(sub):
            plant.step(u, PLANT_DT)
    return out


def _distance_to_polyline(p: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each point ``p`` (n, 2) to the polyline ``line`` (m, 2)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    w = p[:, None, :] - a[None, :, :]
    s = np.clip((w * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0.0, 1.0)
    d = w - s[..., None] * ab
    dist: np.ndarray = np.sqrt((d * d).sum(-1)).min(axis=1)
    return dist


def experiments(gains: ControlGains, noise: Noise, params: RobotParams) -> dict[str, float]:
    """The three section-8 experiments; measure name -> value (m or rad)."""
    res: dict[str, float] = {}
    origin = (0.0, 0.0, 0.0)

    line = LineGoal(start=(0.0, 0.0), end=(1.0, 0.0), heading=Heading.hold())
    tr = run(gains, line, line.duration(origin) + 3.0, noise, params)
    res["line max deviation"] = float(np.abs(tr[:, 2]).max())
    res["line final error"] = float(math.hypot(tr[-1, 1] - 1.0, tr[-1, 2]))

    step = 0.5 * math.pi
    rot = PointGoal(target=(0.0, 0.0), heading=Heading.fixed(step))
    tr = run(gains, rot, 3.0, noise, params)
    err = np.array([wrap_angle(step - th) for th in tr[:, 3]])
    crossed = np.nonzero(err <= 0.0)[0]
    res["rotation max heading error"] = float(
        np.abs(err[crossed[0]:]).max() if crossed.size else abs(err[-1]))
    risen = np.nonzero(np.abs(err) <= 0.05 * step)[0]
    res["rotation rise time 95%"] = float(tr[risen[0], 0]) if risen.size else math.inf

    probe = sinusoid()
    turn = 2.0 * math.pi / probe.duration(origin)
    curve = sinusoid(heading=Heading.constant_rate(turn))
    x0, y0, _, _ = curve.fn(0.0)
    tr = run(gains, curve, curve.duration(origin) + 1.0, noise, params, (x0, y0))
    ts = np.linspace(0.0, curve.duration(origin), 4001)
    path = np.array([curve.fn(t)[:2] for t in ts])
    res["sinusoid max deviation"] = float(_distance_to_polyline(tr[:, 1:3], path).max())
    return res


def step_time_us(gains: ControlGains, params: RobotParams, steps: int = 100_000) -> float:
    """Mean wall time of one ``OmniController.step`` on a sinusoid goal, microseconds."""
    ctl = OmniController(params, gains)
    goal = sinusoid(heading=Heading.constant_rate(0.5))
    rng = np.random.default_rng(0)
    poses = [tuple(p) for p in rng.uniform((-2.5, -1.8, -3.1), (2.5, 1.8, 3.1), (1000, 3))]
    total = 0.0
    for k in range(steps):
        if k % 1000 == 0:
            ctl.set_goal(goal)
        pose = poses[k % 1000]
        t = k * CONTROL_DT
        t0 = time.perf_counter()
        ctl.step(pose, t)
        total += time.perf_counter() - t0
    return 1e6 * total / steps


def sweep(noise: Noise, params: RobotParams, log: Callable[[str], None]) -> ControlGains:
    """Grid search behind ``ControlGains.tuned()``.

    Cost: the sum of the four section-8 measures, each over the chapter's figure, among the
    gains whose pi/2 turn rises (95 %) within ``RISE_MAX`` s. The constraint is needed because
    the heading error measure alone rewards an ever slower heading loop.
    """
    best: tuple[float, ControlGains] | None = None
    keys = ("line max deviation", "line final error", "rotation max heading error",
            "sinusoid max deviation")
    grid = itertools.product((1.0, 2.0, 3.0, 4.0, 5.0), (6.0, 9.0, 12.0, 18.0, 24.0),
                             (0.02, 0.05, 0.1), (0.01, 0.03, 0.1))
    for p_xy, p_th, tau_xy, tau_th in grid:
        g = ControlGains.from_poles(params, p_xy, p_th, tau_xy=tau_xy, tau_theta=tau_th)
        r = experiments(g, noise, params)
        if r["rotation rise time 95%"] > RISE_MAX:
            continue
        cost = sum(r[k] / float(CHAPTER[k][0] or 1.0) for k in keys)
        log(f"p_xy={p_xy} p_theta={p_th} tau_xy={tau_xy} tau_theta={tau_th} cost={cost:.3f}")
        if best is None or cost < best[0]:
            best = (cost, g)
    assert best is not None
    log(f"best: {best[1]} cost={best[0]:.3f}")
    return best[1]


def calibrated_gains(params: RobotParams) -> ControlGains:
    """What ``omni-calibrate`` finds for ``params``: fit of the section 4 steps, gain search."""
    plant = cal.DynamicsPlant(params, noise_sigma=(0.001, 0.001, 0.001), seed=1)
    fit = cal.fit_motor(cal.line_step(plant, 6.0, 2.0), cal.rotation_step(plant, 3.0, 2.0),
                        params.L, m=params.m)
    return cal.search_gains(fit).tuned


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sigma-xy", type=float, default=0.01, help="feedback noise, m")
    ap.add_argument("--sigma-theta", type=float, default=0.01, help="feedback noise, rad")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=100_000, help="controller steps timed")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--sweep", action="store_true", help="rerun the search for tuned gains")
    a = ap.parse_args(argv)
    if a.sigma_xy < 0 or a.sigma_theta < 0 or a.steps < 1:
        ap.error("--sigma-xy and --sigma-theta must be >= 0 and --steps >= 1")
    noise = Noise(a.sigma_xy, a.sigma_theta, a.seed)
    params = RobotParams()
    if a.sweep:
        sweep(noise, params, print)
        return 0
    sets = {"chapter": ControlGains.chapter(), "calibrated": calibrated_gains(params),
            "tuned": ControlGains.tuned(params)}
    figs = {name: experiments(g, noise, params) for name, g in sets.items()}
    times = {name: step_time_us(g, params, a.steps) for name, g in sets.items()}
    if a.json:
        print(json.dumps({"noise": asdict(noise),
                          "measures": figs, "chapter": {k: v[0] for k, v in CHAPTER.items()},
                          "step_us": times}, indent=2))
        return 0
    head = ("experiment", "measure", "ours: chapter gains", "ours: calibrated gains",
            "ours: tuned gains", "chapter")
    rows = []
    for key, (ref, unit) in CHAPTER.items():
        exp, measure = key.split(" ", 1)
        ref_s = "-" if ref is None else f"{ref:.3f} {unit}"
        rows.append((exp, measure, *(f"{figs[n][key]:.3f} {unit}" for n in sets), ref_s))
    rows.append(("timing", "step time (target < 50 us)", *(f"{times[n]:.1f} us" for n in sets),
                 "-"))
    width = [max(len(r[i]) for r in (head, *rows)) for i in range(len(head))]
    print(f"noise: sigma_xy = {noise.sigma_xy} m, sigma_theta = {noise.sigma_theta} rad, "
          f"seed {noise.seed}; control {1 / CONTROL_DT:.0f} Hz, plant {1 / PLANT_DT:.0f} Hz")
    for r in (head, tuple("-" * w for w in width), *rows):
        print(" | ".join(c.ljust(w) for c, w in zip(r, width, strict=True)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
