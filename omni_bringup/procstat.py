"""Resident memory and CPU time of a process, from ``/proc`` (the soak bench, fault tests)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ProcessSample", "sample"]

_TICKS = os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class ProcessSample:
    """One reading: resident set size, bytes, and user + system CPU time, s."""

    rss_bytes: int
    cpu_seconds: float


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
    return ProcessSample(rss, (int(fields[11]) + int(fields[12])) / _TICKS)
