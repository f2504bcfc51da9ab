"""/proc readings of the benches (omni_bringup.procstat)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

from omni_bringup.procstat import cpu_seconds, pss_bytes, sample, threads_cpu_seconds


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
    assert after.hwm_bytes >= after.rss_bytes
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert sample(child.pid) is None
    assert pss_bytes(child.pid) == 0
    assert cpu_seconds(child.pid) is None
    assert threads_cpu_seconds(child.pid) == 0.0
    del block


def test_the_cheap_cpu_reading_counts_the_whole_process_and_the_threads_reading_the_others(
        ) -> None:
    pid = os.getpid()
    main0, threads0 = cpu_seconds(pid), threads_cpu_seconds(pid)
    assert main0 is not None
    spun, done = threading.Event(), threading.Event()

    def spin() -> None:  # CPU in a thread that is not the main one, which then stays alive
        end = time.thread_time() + 0.3
        while time.thread_time() < end:
            pass
        spun.set()
        done.wait()

    worker = threading.Thread(target=spin)
    worker.start()
    spun.wait()
    try:
        threads1, main1 = threads_cpu_seconds(pid), cpu_seconds(pid)
    finally:
        done.set()
        worker.join()
    assert main1 is not None and main1 - main0 >= 0.2
    assert threads1 - threads0 >= 0.2
