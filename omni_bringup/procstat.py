"""Resident memory and CPU time of a process, from ``/proc`` (the soak and match benches).

``rss_bytes`` counts every page the process maps, its share of the shared libraries (Fast DDS,
numpy, OpenCV ...) in full, so a sum over many processes overstates the machine's memory;
``pss_bytes`` (proportional set size) divides each shared page among its users: the sum over
processes is what they take together.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ProcessSample", "pss_bytes", "sample", "thread_cpu_seconds"]

_TICKS = os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class ProcessSample:
    """One reading: resident set size, bytes, and user + system CPU time, s."""

    rss_bytes: int
    cpu_seconds: float
    pss_bytes: int = 0  # 0: not readable (smaps_rollup needs Linux 4.14)


def sample(pid: int) -> ProcessSample | None:
    """``pid``'s memory and CPU time now, or None when it is gone (or a zombie)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    rss = next((int(line.split()[1]) * 1024 for line in status.splitlines()
                if line.startswith("VmRSS:")), None)
    fields = stat[stat.rindex(")") + 2:].split()  # the name may hold spaces and parentheses
    if rss is None or fields[0] == "Z":
        return None
    return ProcessSample(rss, (int(fields[11]) + int(fields[12])) / _TICKS, pss_bytes(pid))


def pss_bytes(pid: int) -> int:
    """``pid``'s proportional set size (``/proc/<pid>/smaps_rollup``), or 0 when unreadable."""
    try:
        rollup = Path(f"/proc/{pid}/smaps_rollup").read_text()
    except OSError:
        return 0
    return next((int(line.split()[1]) * 1024 for line in rollup.splitlines()
                 if line.startswith("Pss:")), 0)


def thread_cpu_seconds(pid: int) -> tuple[float, float]:
    """User + system CPU s of ``pid``'s main thread and of all its other threads together (in
    an rclpy process: the DDS threads) from ``/proc/<pid>/task``; (0, 0) when it is gone."""
    main = other = 0
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return 0.0, 0.0
    for tid in tids:
        try:
            with open(f"/proc/{pid}/task/{tid}/stat", "rb") as f:
                stat = f.read()
        except OSError:
            continue  # the thread ended
        fields = stat[stat.rindex(b")") + 2:].split()
        ticks = int(fields[11]) + int(fields[12])
        if tid == str(pid):
            main += ticks
        else:
            other += ticks
    return main / _TICKS, other / _TICKS
