"""/proc readings of the benches (omni_bringup.procstat)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

from omni_bringup.procstat import cpu_seconds, pss_bytes, sample, thread_cpu_seconds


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
    # PSS also moves with the shares of the pages this process shares, as other processes
    # come and go (CI saw the 64 MiB block add 59 MiB), so the margin is wider than RSS's
    assert after.pss_bytes - before.pss_bytes > 48 * 2**20
    assert after.cpu_seconds > before.cpu_seconds
    assert after.hwm_bytes >= after.rss_bytes
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert sample(child.pid) is None
    assert pss_bytes(child.pid) == 0
    assert cpu_seconds(child.pid) is None
    del block


def test_thread_cpu_splits_the_main_thread_from_the_others() -> None:
    _main, other0 = thread_cpu_seconds(os.getpid())
    spun, done = threading.Event(), threading.Event()

    def spin_then_wait() -> None:  # CPU in a thread that is not the main one, still alive
        sum(range(20_000_000))
        spun.set()
        done.wait(30)

    worker = threading.Thread(target=spin_then_wait)
    worker.start()
    spun.wait(30)
    main1, other1 = thread_cpu_seconds(os.getpid())
    sum(range(20_000_000))  # and in the main thread
    main2, other2 = thread_cpu_seconds(os.getpid())
    whole = cpu_seconds(os.getpid())  # the cheap reading: every thread's, the worker's too
    done.set()
    worker.join()
    assert other1 - other0 > 0.1, (other0, other1)
    assert whole is not None and whole >= main2 + other1 - 0.05, (whole, main2, other1)
    assert main2 - main1 > 0.1 and other2 - other1 < main2 - main1, (main1, main2, other2)
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert thread_cpu_seconds(child.pid) == (0.0, 0.0)
