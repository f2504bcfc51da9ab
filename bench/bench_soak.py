"""Soak: a long lockstep match with memory and CPU sampled per process (issue 9, item 5).

Run from the repository root:
``python bench/bench_soak.py [--minutes 30] [--robots 4] [--grouping per-robot] [--json]``.

Both teams' whole stacks (``--robots`` per team, the full role table against the baseline) and
the pybullet simulator with its omni-cameras play ``--minutes`` of sim time in lockstep, grouped
into processes by the launcher; every ``--sample`` wall seconds each process's resident memory
(``VmRSS``) and CPU time are read from ``/proc``. Printed: per process the memory at the end of
the first sim minute and at the end, its growth in between (the target: under 5 %), the mean CPU
share, and the totals. A bench: it prints figures and never fails on them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from bench.machine import DOMAIN_ID
from omni_bringup.launcher import GROUPINGS
from omni_bringup.procstat import ProcessSample, sample


def _specs(robots: int, seconds: float, seed: int) -> list[Any]:
    from omni_bringup.stack import robot_stack, sim_spec, team_stack
    from sim_bridge.world import default_robots

    names = [f"r{i}" for i in range(1, robots + 1)]
    lineup = [s for s in default_robots() if s.name in names]
    keys = [f"/{s.key}" for s in lineup]
    specs = [sim_spec(keys, [s.pose for s in lineup], seed, half_length=max(seconds / 2, 1.0),
                      half_time_break=0.0, markers_rate=0.0, lockstep_timeout=2.0,
                      duration=seconds)]
    for ns, spec in zip(keys, lineup, strict=True):
        specs += robot_stack(ns, spec.pose, play=True)
    specs += team_stack("cyan", names, table="full")
    specs += team_stack("magenta", names, table="baseline")
    return specs


def soak(minutes: float, robots: int, grouping: str, seed: int, domain_id: int,
         every: float) -> dict[str, Any]:
    from rosgraph_msgs.msg import Clock

    from omni_bringup.launcher import Supervisor, group_nodes
    from omni_runtime import qos
    from omni_runtime.node import stamp_to_sec
    from omni_runtime.testing import RosHarness

    seconds = minutes * 60.0
    observer = RosHarness(domain_id)  # a context, a lean executor and a node on the domain
    now = [0.0]

    def on_clock(msg: Any) -> None:
        now[0] = stamp_to_sec(msg.clock)

    observer.io.create_subscription(Clock, "/clock", on_clock, qos.SENSOR)
    supervisor = Supervisor(group_nodes(_specs(robots, seconds, seed), grouping),
                            env=observer.env(), restart=False, log=lambda m: None)
    rows: list[tuple[float, float, dict[str, ProcessSample]]] = []
    wall0 = time.monotonic()
    supervisor.start()
    try:
        _run(supervisor, observer, now, rows, seconds, every, wall0)
    except KeyboardInterrupt:  # Ctrl-C: the figures of what ran
        print("  interrupted: the figures so far", flush=True)
    finally:
        supervisor.stop()
        observer.close()
    if supervisor.failed:
        raise RuntimeError(supervisor.failed)
    return _summary(rows, minutes, robots, grouping)


def _run(supervisor: Any, observer: Any, now: list[float],
         rows: list[tuple[float, float, dict[str, ProcessSample]]], seconds: float,
         every: float, wall0: float) -> None:
    """Spin until ``seconds`` of sim time, sampling every process each ``every`` wall s."""
    next_sample = wall0
    stalled_since = time.monotonic()
    last_sim = 0.0
    while now[0] < seconds - 0.02 and supervisor.failed is None:
        observer.spin_once(0.1)
        supervisor.poll()
        t = time.monotonic()
        if now[0] > last_sim:
            last_sim, stalled_since = now[0], t
        elif t - stalled_since > 300.0:
            raise RuntimeError(f"sim time stuck at {now[0]:.2f} s for 5 minutes")
        if t >= next_sample:
            next_sample = t + every
            procs = {c.name: sample(c.proc.pid) for c in supervisor.children
                     if c.proc is not None}
            rows.append((now[0], t - wall0, {k: v for k, v in procs.items() if v}))
            if len(rows) % 12 == 1:
                rss = sum(v.rss_bytes for v in rows[-1][2].values()) / 2**20
                print(f"  sim {now[0]:7.1f} s | wall {t - wall0:7.1f} s | "
                      f"RSS {rss:7.1f} MiB in {len(rows[-1][2])} processes", flush=True)


def _summary(rows: list[tuple[float, float, dict[str, ProcessSample]]], minutes: float,
             robots: int, grouping: str) -> dict[str, Any]:
    after_first = [r for r in rows if r[0] >= 60.0]
    if len(after_first) < 2:
        raise RuntimeError("the match ended before a minute of sim time: nothing to compare")
    first, last = after_first[0], rows[-1]
    sim, wall = last[0], last[1]
    procs = {}
    for name, end in last[2].items():
        start = first[2].get(name)
        if start is None:
            continue
        cpu = end.cpu_seconds - start.cpu_seconds
        procs[name] = {
            "rss_mib_at_1min": start.rss_bytes / 2**20, "rss_mib_end": end.rss_bytes / 2**20,
            "growth_pct": 100.0 * (end.rss_bytes - start.rss_bytes) / start.rss_bytes,
            "peak_rss_mib": max(r[2][name].rss_bytes for r in rows if name in r[2]) / 2**20,
            "cpu_pct": 100.0 * cpu / max(last[1] - first[1], 1e-9)}
    total0 = sum(first[2][n].rss_bytes for n in procs)
    total1 = sum(last[2][n].rss_bytes for n in procs)
    return {"minutes": minutes, "robots_per_team": robots, "grouping": grouping,
            "sim_seconds": sim, "wall_seconds": wall, "real_time_factor": sim / wall,
            "samples": len(rows), "total_rss_mib_at_1min": total0 / 2**20,
            "total_rss_mib_end": total1 / 2**20,
            "total_growth_pct": 100.0 * (total1 - total0) / total0, "processes": procs}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="sim minutes")
    ap.add_argument("--robots", type=int, default=4, choices=(1, 2, 3, 4),
                    help="robots per team")
    ap.add_argument("--grouping", default="per-robot", choices=GROUPINGS)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--domain-id", type=int, default=DOMAIN_ID)
    ap.add_argument("--sample", type=float, default=5.0, help="wall seconds between samples")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.minutes <= 1.0:
        ap.error("--minutes must be more than 1: growth is measured after the first minute")
    try:
        out = soak(a.minutes, a.robots, a.grouping, a.seed, a.domain_id, a.sample)
    except RuntimeError as err:
        print(f"soak failed: {err}", file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"\nsoak: {out['sim_seconds']:.0f} s sim in {out['wall_seconds']:.0f} s wall "
          f"({out['real_time_factor']:.2f}x), {a.robots} v {a.robots}, {a.grouping}, "
          f"{out['samples']} samples")
    print(f"{'process':18s} {'RSS @1 min':>11s} {'RSS end':>9s} {'growth':>8s} {'peak':>8s} "
          f"{'CPU':>6s}")
    for name, p in sorted(out["processes"].items()):
        print(f"{name:18s} {p['rss_mib_at_1min']:8.1f} MiB {p['rss_mib_end']:5.1f} MiB "
              f"{p['growth_pct']:+7.2f}% {p['peak_rss_mib']:5.1f} MiB {p['cpu_pct']:5.1f}%")
    print(f"{'total':18s} {out['total_rss_mib_at_1min']:8.1f} MiB "
          f"{out['total_rss_mib_end']:5.1f} MiB {out['total_growth_pct']:+7.2f}%  "
          "(target: growth < 5 % after the first minute)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
