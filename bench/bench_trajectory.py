"""Trajectory module (role_engine.trajectory): time per plan among 7 moving robots, replanning.

Run from the repository root: ``python bench/bench_trajectory.py [--n 400] [--json]``.

* plan: ``n`` seeded scenes on the 12 m x 8 m field (bounds: the lines plus 0.5 m; both goal areas
  forbidden), a start and a goal drawn on the field, 7 robots anywhere on it moving at a normal
  random velocity (sigma 0.8 m/s per axis). Wall and CPU milliseconds per :func:`plan` (mean,
  median, 95th percentile, max), the share of clear plans, of straight ones, and the detour
  (length over the straight distance) of the others.
* replan at 10 Hz: ``episodes`` runs in which the robot drives its plan the way the controller
  drives a PATH goal (a new plan starts from rest where the robot is), the 7 robots move and
  bounce off the bounds (so their predicted lines go wrong), and :class:`Planner` is asked every
  0.1 s. Milliseconds per ``replan``, plans sent (``changed``) per episode by reason, against
  the number of times a fresh :func:`plan` alone would have changed side (its first corner moving
  by more than 0.3 m between two ticks), and the smallest body gap seen.

The machine is shared: wall times vary with its load; CPU time less so. No figure is asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from omni_control.goals import Limits, PathGoal
from omni_runtime.field import FieldGeometry
from role_engine.trajectory import Box, Obstacle, Plan, Planner, PlannerConfig, goal_areas, plan

LIMITS = Limits(v_max=1.5, a_max=2.0)
FIELD = FieldGeometry()
BOUNDS = Box.field(FIELD, 0.5)
AREAS = goal_areas(FIELD)
CFG = PlannerConfig()
N_OBSTACLES = 7


def _scene(rng: random.Random) -> tuple[tuple[float, float], tuple[float, float],
                                         list[Obstacle]]:
    start = (rng.uniform(-4.5, 4.5), rng.uniform(-3.5, 3.5))
    goal = (rng.uniform(-4.5, 4.5), rng.uniform(-3.5, 3.5))
    obs: list[Obstacle] = []
    while len(obs) < N_OBSTACLES:
        o = Obstacle(rng.uniform(-5.5, 5.5), rng.uniform(-3.8, 3.8),
                     rng.gauss(0.0, 0.8), rng.gauss(0.0, 0.8))
        if math.hypot(o.x - start[0], o.y - start[1]) > 1.0:
            obs.append(o)
    return start, goal, obs


def _pct(xs: list[float], q: float) -> float:
    ys = sorted(xs)
    return ys[min(len(ys) - 1, int(q * len(ys)))]


def bench_plan(n: int, seed: int) -> dict[str, float]:
    rng = random.Random(seed)
    wall: list[float] = []
    cpu: list[float] = []
    clear = straight = 0
    detours: list[float] = []
    for _ in range(n):
        start, goal, obs = _scene(rng)
        w0, c0 = time.perf_counter(), time.process_time()
        p = plan(start, goal, obs, LIMITS, BOUNDS, forbidden=AREAS)
        cpu.append((time.process_time() - c0) * 1e3)
        wall.append((time.perf_counter() - w0) * 1e3)
        clear += p.clear
        if len(p.waypoints) == 2:
            straight += 1
        else:
            d = math.hypot(p.goal[0] - start[0], p.goal[1] - start[1])
            detours.append(p.length / d if d > 0 else 1.0)
    return {"plans": n, "ms mean": statistics.mean(wall), "ms median": _pct(wall, 0.5),
            "ms p95": _pct(wall, 0.95), "ms max": max(wall), "cpu ms mean": statistics.mean(cpu),
            "clear share": clear / n, "straight share": straight / n,
            "detour mean": statistics.mean(detours) if detours else 1.0}


def _bounce(o: Obstacle, dt: float) -> Obstacle:
    x, y, vx, vy = o.x + o.vx * dt, o.y + o.vy * dt, o.vx, o.vy
    lim_x, lim_y = BOUNDS.x_max - o.radius, BOUNDS.y_max - o.radius
    if abs(x) > lim_x:
        x, vx = math.copysign(lim_x, x), -vx
    if abs(y) > lim_y:
        y, vy = math.copysign(lim_y, y), -vy
    return Obstacle(x, y, vx, vy, o.radius)


def _corner(p: Plan) -> tuple[float, float]:
    return p.waypoints[1] if len(p.waypoints) > 2 else p.waypoints[-1]


def bench_replan(episodes: int, seed: int) -> dict[str, float]:
    rng = random.Random(seed)
    dt, sim_dt = 0.1, 0.01
    ms: list[float] = []
    reasons: Counter[str] = Counter()
    flips = 0
    gap_min = math.inf
    contacts = 0
    reached = 0
    for _ in range(episodes):
        start, goal, obs = _scene(rng)
        planner = Planner(LIMITS, BOUNDS, forbidden=AREAS, config=CFG)
        pos, t = start, 0.0
        path: PathGoal | None = None
        origin = (start[0], start[1], 0.0)
        sent = 0.0
        last_fresh: tuple[float, float] | None = None
        touching = False
        while t < 20.0:
            w0 = time.perf_counter()
            p = planner.replan(pos, goal, obs, now=t)
            ms.append((time.perf_counter() - w0) * 1e3)
            if planner.changed:
                reasons[planner.reason] += 1
                path = PathGoal(waypoints=p.waypoints, limits=LIMITS)
                origin, sent = (pos[0], pos[1], 0.0), t
            fresh = _corner(plan(pos, goal, obs, LIMITS, BOUNDS, forbidden=AREAS))
            if last_fresh is not None and math.dist(fresh, last_fresh) > 0.3:
                flips += 1
            last_fresh = fresh
            assert path is not None
            for _k in range(round(dt / sim_dt)):
                t += sim_dt
                ref = path.reference(t - sent, origin)
                pos = (ref.x, ref.y)
                obs = [_bounce(o, sim_dt) for o in obs]
                gap = min(math.hypot(pos[0] - o.x, pos[1] - o.y) - CFG.robot_radius - o.radius
                          for o in obs)
                gap_min = min(gap_min, gap)
                if gap < 0.0 and not touching:
                    contacts += 1
                touching = gap < 0.0
            if math.dist(pos, p.goal) < 0.02 and t - sent >= p.duration:
                reached += 1
                break
    out: dict[str, float] = {
        "episodes": episodes, "replan ms mean": statistics.mean(ms),
        "replan ms p95": _pct(ms, 0.95), "plans sent per episode":
            sum(reasons.values()) / episodes,
        "fresh-plan side flips per episode": flips / episodes,
        "goal reached share": reached / episodes, "smallest body gap m": gap_min,
        "contacts": contacts}
    for r, k in sorted(reasons.items()):
        out[f"sent: {r}"] = k / episodes
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=400, help="scenes for the plan timing")
    ap.add_argument("--episodes", type=int, default=30, help="10 Hz replanning episodes")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    plan_fig = bench_plan(a.n, a.seed)
    replan_fig = bench_replan(a.episodes, a.seed + 1)
    if a.json:
        print(json.dumps({"plan": plan_fig, "replan": replan_fig}, indent=2))
        return
    print(f"plan() with {N_OBSTACLES} moving robots, field bounds, goal areas forbidden")
    for k, v in plan_fig.items():
        print(f"  {k:36s} {v:10.3f}")
    print("Planner.replan() at 10 Hz, robots bouncing off the bounds")
    for k, v in replan_fig.items():
        print(f"  {k:36s} {v:10.3f}")


if __name__ == "__main__":
    main()
