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

__all__ = ["ProcessSample", "cpu_seconds", "pss_bytes", "sample", "thread_cpu_seconds"]

_TICKS = os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class ProcessSample:
    """One reading: resident set size and its peak, bytes, and user + system CPU time, s."""

    rss_bytes: int
    cpu_seconds: float
    pss_bytes: int = 0  # 0: not readable (smaps_rollup needs Linux 4.14)
    hwm_bytes: int = 0  # VmHWM: the largest resident set size so far


def _stat_cpu(path: str) -> tuple[str, float] | None:
    """(state, utime + stime in s) of a ``/proc/.../stat`` file, or None when it is gone."""
    try:
        with open(path, "rb") as f:
            stat = f.read()
    except OSError:
        return None
    fields = stat[stat.rindex(b")") + 2:].split()  # the name may hold spaces and parentheses
    return fields[0].decode(), (int(fields[11]) + int(fields[12])) / _TICKS


def cpu_seconds(pid: int) -> float | None:
    """``pid``'s user + system CPU time so far, s (one small read: for frequent sampling), or
    None when it is gone (or a zombie)."""
    got = _stat_cpu(f"/proc/{pid}/stat")
    return None if got is None or got[0] == "Z" else got[1]


def sample(pid: int) -> ProcessSample | None:
    """``pid``'s memory and CPU time now, or None when it is gone (or a zombie)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    cpu = cpu_seconds(pid)
    mem = {k: int(v.split()[0]) * 1024 for k, _, v in
           (line.partition(":") for line in status.splitlines())
           if k in ("VmRSS", "VmHWM") and v.split()}
    if cpu is None or "VmRSS" not in mem:
        return None
    return ProcessSample(mem["VmRSS"], cpu, pss_bytes(pid), mem.get("VmHWM", 0))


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
    main = other = 0.0
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return 0.0, 0.0
    for tid in tids:
        got = _stat_cpu(f"/proc/{pid}/task/{tid}/stat")
        if got is None:
            continue  # the thread ended
        if tid == str(pid):
            main += got[1]
        else:
            other += got[1]
    return main, other
