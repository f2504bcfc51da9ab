"""Speed and footprint of the whole 4v4 match (issue 7 "Targets"): real-time factor, CPU, memory.

Run from the repository root::

    python bench/bench_match.py [--duration 20] [--grouping per-robot per-node single]
                                [--seed 1] [--domain-id 101] [--json]

For each grouping it plays the full match with :func:`omni_bringup.match.play`: both teams' whole
stacks (cyan the full role table, magenta the baseline), eight omni-cameras, lockstep, for
``--duration`` s of sim time. Meanwhile a sampler thread walks ``/proc`` every ``--interval`` s
for every descendant process of this one (the supervisor's children and anything they start) and
keeps, per process, the newest ``utime + stime`` (``/proc/<pid>/stat``), ``VmHWM`` and the
process group from its command line (``--group NAME``: ``sim``, ``cyan/r1``, ``cyan/central``
..., or the node name in ``per-node``). This process's own CPU is counted as ``observer`` (the
match runner: its observer node, DDS threads, supervisor and progress line), but for the CPU
the sampling itself takes (timed with ``time.thread_time``, in whichever thread samples), counted
as ``bench`` and left out of the total: it measures the match, it is not part of it.

Printed per grouping, as figures (no assertions):

* real-time factor (sim s / wall s) and wall time. Wall figures depend on the machine's load; the
  CPU figures do not, much: they are CPU seconds per simulated second.
* CPU s per sim s per process kind (``sim``, ``robot`` = the 8 robot processes summed, ``team`` =
  both teams' central processes, ``observer`` = this process) and in total; in ``per-node`` the
  kinds are the node names (``vision``, ``localization`` ...) summed over robots; ``single`` has
  one process; ``bench`` as above. Two figures: ``steady``, between the first referee state
  after ``--warmup`` s of sim time and the last one (on each referee state the runner sees,
  once a sim second, the CPU counters are snapshot), and ``all``, the whole run with start-up
  (imports, discovery, the bridge's start settle) and shut-down.
* the machine's speed: :func:`bench.machine.reference_ms` before and after the match (the
  host of a virtual machine gives its cores more or less: compare runs only where these agree).
* peak memory: the largest sum of the descendants' resident sizes (``VmRSS``) seen at one sample
  (the whole match's peak, to the sampling interval), the sum of every process's own peak
  (``VmHWM``), an upper bound, and the largest sum of proportional set sizes (``Pss``: a page
  shared by n processes, the libraries above all, counts 1/n in each), the memory they take
  together.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import threading
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from bench.machine import DOMAIN_ID, reference_ms
from omni_bringup import procstat
from omni_bringup.launcher import GROUPINGS

_GROUP = re.compile(r"--group\x00([^\x00]+)")
OBSERVER = "observer"
BENCH = "bench"


@dataclass
class _Proc:
    group: str
    cpu: float = 0.0  # s, newest utime + stime
    threads_cpu: float = 0.0  # s, of its threads but the main one (DDS, OpenCV, BLAS)
    hwm_kb: int = 0


def _own_cpu() -> float:
    t = os.times()
    return t.user + t.system


@dataclass
class ProcessSampler:
    """Samples every descendant of this process from ``/proc`` (module docstring).

    Each :meth:`sample` reads every known process's CPU counters (one small read each); the
    costlier readings, the process tree (a read per thread of every process), memory (PSS walks
    the page tables) and the threads' CPU, are taken at most once per ``memory_interval`` s, and
    at the last sample. Taken at every sample they cost the match 0.25 CPU s per sim s of its
    two cores (measured: per-robot 4v4, 0.25 s interval).
    """

    interval: float = 0.25
    memory_interval: float = 1.0
    procs: dict[int, _Proc] = field(default_factory=dict)
    peak_rss_kb: int = 0
    peak_pss_kb: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None
    _own0: float = field(default_factory=_own_cpu)
    _memory_at: float = -1e9  # monotonic s of the last full reading
    #: CPU s the sampling took so far
    bench_cpu: float = 0.0

    @staticmethod
    def _children(pid: int) -> list[int]:
        """Child processes of ``pid`` (``/proc/<pid>/task/<tid>/children`` of each thread:
        a read per thread, where scanning ``/proc`` reads every process of the machine)."""
        out = []
        try:
            tids = os.listdir(f"/proc/{pid}/task")
        except OSError:
            return []
        for tid in tids:
            try:
                with open(f"/proc/{pid}/task/{tid}/children", "rb") as f:
                    out += [int(c) for c in f.read().split()]
            except OSError:
                continue
        return out

    @classmethod
    def _descendants(cls) -> list[int]:
        out, todo = [], [os.getpid()]
        while todo:
            for c in cls._children(todo.pop()):
                out.append(c)
                todo.append(c)
        return out

    def _read_memory(self) -> None:
        """The full reading: new processes, their groups, memory and threads' CPU."""
        rss_total = pss_total = 0
        for pid in self._descendants():
            got = procstat.sample(pid)
            if got is None:
                continue  # gone meanwhile: its last sample stays
            proc = self.procs.get(pid)
            if proc is None or proc.group == "other":
                try:
                    with open(f"/proc/{pid}/cmdline", "rb") as f:
                        m = _GROUP.search(f.read().decode(errors="replace"))
                except OSError:
                    continue
                proc = self.procs.setdefault(pid, _Proc("other"))
                if m:  # not before the fork's exec
                    proc.group = m.group(1)
            rss_total += got.rss_bytes // 1024
            pss_total += got.pss_bytes // 1024
            proc.cpu = max(proc.cpu, got.cpu_seconds)
            proc.threads_cpu = max(proc.threads_cpu, procstat.thread_cpu_seconds(pid)[1])
            proc.hwm_kb = max(proc.hwm_kb, got.hwm_bytes // 1024)
        self.peak_rss_kb = max(self.peak_rss_kb, rss_total)
        self.peak_pss_kb = max(self.peak_pss_kb, pss_total)

    def sample(self, *, full: bool = False) -> dict[str, float]:
        """Read every descendant's CPU now (and the rest, when due or ``full``); return the CPU
        seconds so far per group (and observer, and bench)."""
        t0 = time.thread_time()
        with self._lock:
            now = time.monotonic()
            if full or now - self._memory_at >= self.memory_interval:
                self._memory_at = now
                self._read_memory()
            else:
                for pid, proc in self.procs.items():
                    cpu = procstat.cpu_seconds(pid)
                    if cpu is not None:
                        proc.cpu = max(proc.cpu, cpu)
            out: dict[str, float] = defaultdict(float)
            for p in self.procs.values():
                out[p.group] += p.cpu
            self.bench_cpu += time.thread_time() - t0
            out[BENCH] = self.bench_cpu
            out[OBSERVER] = _own_cpu() - self._own0 - self.bench_cpu
            return dict(out)

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            self.sample()

    def __enter__(self) -> ProcessSampler:
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


class SimTimeProbe:
    """On every referee state the match runner sees (once a sim second, and at each command)
    a snapshot of the sampler's CPU counters and of the wall clock (``time.monotonic``), keyed
    by the state's sim time (the runner's own subscription: a probe node of its own would add a
    DDS participant to the match)."""

    def __init__(self, sampler: ProcessSampler) -> None:
        #: (sim s, wall s, CPU s so far per group)
        self.snapshots: list[tuple[float, float, dict[str, float]]] = []
        self._sampler = sampler

    def __call__(self, t: float) -> bool:
        """Snapshot at sim time ``t``; False (none taken) for a time not past the last one."""
        if self.snapshots and t <= self.snapshots[-1][0]:
            return False
        self.snapshots.append((t, time.monotonic(), self._sampler.sample()))
        return True


def _kind(group: str, grouping: str) -> str:
    """The process kind a group belongs to, for the per-kind sums."""
    if group in (OBSERVER, BENCH, "sim", "recorder", "other"):
        return group
    if grouping == "per-node":
        return group.rsplit("/", 1)[-1]  # cyan/r1/vision -> vision
    if grouping == "single":
        return "all"
    return "team" if group.endswith("/central") else "robot"


def _per_kind(cpu: dict[str, float], grouping: str, sim: float) -> dict[str, float]:
    out: dict[str, float] = defaultdict(float)
    for group, seconds in cpu.items():
        out[_kind(group, grouping)] += seconds / sim
    return dict(sorted(out.items())) | {"total": sum(v for k, v in out.items() if k != BENCH)}


def bench(grouping: str, duration: float, seed: int, domain_id: int, interval: float,
          warmup: float, record: str | None = None) -> dict[str, Any]:
    from omni_bringup.match import play

    load_start = os.getloadavg()
    speed_before = reference_ms()
    with ProcessSampler(interval=interval) as sampler:
        probe = SimTimeProbe(sampler)
        game = play(grouping, seed, domain_id, duration, timeout=30.0 * duration + 120.0,
                    opponent="baseline", on_state=probe, record=record)
        final = sampler.sample(full=True)
    speed_after = reference_ms()
    sim = max(game["sim_seconds"], 1e-3)
    snaps = [s for s in probe.snapshots if s[0] >= warmup]
    steady: dict[str, float] = {}
    if len(snaps) >= 2:
        (t0, _, a), (t1, _, b) = snaps[0], snaps[-1]
        steady = _per_kind({g: b.get(g, 0.0) - a.get(g, 0.0) for g in b}, grouping, t1 - t0)
    by_group = {g: v / sim for g, v in sorted(final.items())}
    return {
        "grouping": grouping, "sim_seconds": sim, "wall_seconds": game["wall_seconds"],
        "startup_seconds": game["startup_seconds"],
        "real_time_factor": game["real_time_factor"], "processes": len(sampler.procs),
        "steady_span_s": snaps[-1][0] - snaps[0][0] if len(snaps) >= 2 else 0.0,
        "cpu_per_sim_second_steady": steady,
        "cpu_per_sim_second_all": _per_kind(final, grouping, sim),
        "cpu_per_sim_second_by_group": by_group,
        "peak_rss_mb": sampler.peak_rss_kb / 1024.0,
        "peak_pss_mb": sampler.peak_pss_kb / 1024.0,
        "sum_hwm_mb": sum(p.hwm_kb for p in sampler.procs.values()) / 1024.0,
        "threads_cpu_per_sim_second": sum(p.threads_cpu for p in sampler.procs.values()) / sim,
        "score": game["score"], "load_average_start": load_start,
        "load_average": os.getloadavg(),
        "reference_ms": [speed_before, speed_after],
    }


def _print(r: dict[str, Any]) -> None:
    played = r["wall_seconds"] - r["startup_seconds"]
    print(f"\n{r['grouping']}: {r['sim_seconds']:.1f} s of sim in {played:.1f} s of wall time "
          f"from the first tick = {r['real_time_factor']:.2f}x real time (and "
          f"{r['startup_seconds']:.1f} s of start before it; {r['processes']} processes; "
          f"1-min load average {r['load_average_start'][0]:.1f} at the start, "
          f"{r['load_average'][0]:.1f} at the end, on {os.cpu_count()} cores)")
    if r["sim_seconds"] < 1.0:  # per sim second figures of a match that hardly ran mean nothing
        print(f"  less than one sim second before the timeout: no CPU figures; peak memory "
              f"{r['peak_rss_mb']:.0f} MB resident at once")
        return
    steady, whole = r["cpu_per_sim_second_steady"], r["cpu_per_sim_second_all"]
    print(f"  CPU s per sim s     steady ({r['steady_span_s']:.0f} sim s)   whole run")
    for k in whole:
        s = f"{steady[k]:8.3f}" if k in steady else "       -"
        label = "bench (sampling, not in the total)" if k == BENCH else ""
        print(f"    {k:14s}    {s}            {whole[k]:8.3f}   {label}")
    print(f"  of which in the processes' other threads than the main one (DDS, OpenCV): "
          f"{r['threads_cpu_per_sim_second']:.3f} CPU s / sim s (whole run)")
    print(f"  peak memory: {r['peak_rss_mb']:.0f} MB resident at once (sum of VmRSS), "
          f"{r['sum_hwm_mb']:.0f} MB sum of per-process peaks (VmHWM); "
          f"{r['peak_pss_mb']:.0f} MB proportional (sum of PSS: shared pages counted once)")
    print(f"  score cyan {r['score']['cyan']} : {r['score']['magenta']} magenta")
    before, after = r["reference_ms"]
    print(f"  machine speed (bench/machine.py, lower is faster): reference workload {before:.1f} "
          f"ms of CPU before the match, {after:.1f} ms after")


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--duration", type=float, default=20.0, help="sim seconds per match")
    parser.add_argument("--grouping", nargs="+", default=list(GROUPINGS), choices=GROUPINGS)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--domain-id", type=int, default=DOMAIN_ID)
    parser.add_argument("--interval", type=float, default=0.25, help="/proc sampling, s")
    parser.add_argument("--warmup", type=float, default=2.0,
                        help="sim seconds left out of the steady figures")
    parser.add_argument("--record", metavar="FILE.mcap",
                        help="record the match (the recorder's process is a kind of its own)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not 0 <= args.domain_id <= 101:
        parser.error("--domain-id must be in 0..101")
    results = []
    for grouping in args.grouping:
        r = bench(grouping, args.duration, args.seed, args.domain_id, args.interval,
                  args.warmup, args.record)
        results.append(r)
        if not args.json:
            _print(r)
    if args.json:
        print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
