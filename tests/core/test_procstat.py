"""/proc readings of the benches (omni_bringup.procstat)."""

from __future__ import annotations

import os
import subprocess
import sys

from omni_bringup.procstat import pss_bytes, sample


def test_sample_reads_memory_and_cpu_of_a_live_process_and_none_of_a_dead_one() -> None:
    before = sample(os.getpid())
    assert before is not None
    block = bytearray(64 * 2**20)  # touched: resident, and private (counted whole in PSS too)
    for i in range(0, len(block), 4096):
        block[i] = 1
    sum(range(3_000_000))  # some CPU time
    after = sample(os.getpid())
    assert after is not None
    assert after.rss_bytes - before.rss_bytes > 60 * 2**20
    assert 0 < after.pss_bytes <= after.rss_bytes
    assert after.pss_bytes - before.pss_bytes > 60 * 2**20
    assert after.cpu_seconds > before.cpu_seconds
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert sample(child.pid) is None
    assert pss_bytes(child.pid) == 0
    del block
