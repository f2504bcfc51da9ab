"""How fast this machine is right now: a fixed workload, timed, to read bench figures by.

The machines the benches run on are virtual, and how much CPU a core gives varies with what else
their host runs: on one machine, an hour apart, the same match bench gave 0.60x and 0.92x real
time, its CPU seconds per sim second 2.65 and 1.71. A bench that prints :func:`reference_ms`
before and after its run lets two runs be compared: figures from runs whose reference times
differ much are not comparable.
"""

from __future__ import annotations

import math
import time

import numpy as np

DOMAIN_ID = 101
"""The ROS domain a bench plays on unless told: the test harness (omni_runtime.testing) takes
1..100 for the tests and leaves 0 and 101 free, and a match runs on 0 unless told, so a bench
disturbs neither (each bench had its own default inside the tests' range before)."""


def _workload(scale: float = 1.0) -> float:
    """A small mix like the stack's: Python arithmetic and attribute access, dict and list work,
    and small numpy calls (about 50-100 ms on the machines of ENVIRONMENT.md at ``scale`` 1)."""
    acc = 0.0
    table: dict[int, float] = {}
    for i in range(round(240_000 * scale)):
        x = math.sin(i * 0.001) * 1.5 + math.hypot(i, 3.0)
        table[i & 1023] = x
        acc += x if i & 1 else -x
    rows = [[float(j) for j in range(8)] for _ in range(round(8_000 * scale))]
    acc += sum(r[3] for r in rows)
    a = np.arange(64, dtype=float)
    for _ in range(round(12_000 * scale)):
        acc += float(np.dot(a, a[::-1]))
    return acc


def reference_ms(repeats: int = 3) -> float:
    """The best of ``repeats`` CPU times of the fixed workload, in ms (lower: a faster core)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.thread_time()
        _workload()
        best = min(best, time.thread_time() - t0)
    return best * 1e3


def probe_ms(scale: float = 0.04) -> float:
    """The CPU time of one ``scale`` part of the workload, in ms, scaled back to the whole one
    (2-4 ms of CPU at the default): a reading of the machine's speed taken often during a run,
    where :func:`reference_ms` would take too long. Under load it reads higher than
    :func:`reference_ms`: the run's own processes share the caches."""
    t0 = time.thread_time()
    _workload(scale)
    return (time.thread_time() - t0) * 1e3 / scale
