"""How many CPU cores are free for this process to fan work out to, now.

The 1-minute load average lags: right after another program's two-thread run it still reads ~2 on
an idle 2-core machine, and a solve started then would run its blocks one after the other. On Linux
the idle share is therefore read from two samples of ``/proc/stat`` a moment apart (``SAMPLE_S`` of
sleep, or the time since `start_sampling` when the caller took the first one before other work, as
the CLI does before the solver's ~0.5 s of imports); elsewhere the load average is used.
"""
from __future__ import annotations

import os
import time

SAMPLE_S = 0.05
"""Seconds between the two ``/proc/stat`` readings."""


def _cpu_times() -> tuple[float, float] | None:
    """(idle, total) jiffies summed over all cores, or None where /proc/stat is unreadable."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return None
    if not fields or fields[0] != "cpu":
        return None
    values = [float(x) for x in fields[1:]]
    idle = values[3] + (values[4] if len(values) > 4 else 0.0)  # idle + iowait
    total = sum(values[:8])  # user nice system idle iowait irq softirq steal (guest is inside user)
    return idle, total


def cores_available() -> int:
    """Cores this process may use (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


_reference: tuple[float, float, float, float] | None = None
"""(idle, total jiffies, monotonic s, this process's CPU s) of `start_sampling`, used once."""

REFERENCE_MAX_AGE_S = 30.0
"""A `start_sampling` reading older than this is not used (it would average over stale load)."""


def start_sampling() -> None:
    """Take `free_cores`' first reading now, for a caller about to do other work first (the CLI,
    before the solver's imports): the next `free_cores` then measures over that time instead of
    sleeping ``SAMPLE_S`` (this process's own CPU use in between counts as idle, as it does
    during the sleep)."""
    global _reference
    first = _cpu_times()
    _reference = None if first is None else (*first, time.monotonic(), time.process_time())


def _idle_since_reference(sample_s: float) -> tuple[tuple[float, float] | None, float]:
    """(the first reading, this process's cores used since it): `start_sampling`'s when it is at
    least ``sample_s`` and at most ``REFERENCE_MAX_AGE_S`` old (used once), else one taken now
    after sleeping ``sample_s``."""
    global _reference
    ref, _reference = _reference, None
    if ref is not None:
        age = time.monotonic() - ref[2]
        if sample_s <= age <= REFERENCE_MAX_AGE_S:
            return (ref[0], ref[1]), max(0.0, (time.process_time() - ref[3]) / age)
    first = _cpu_times()
    if first is not None:
        time.sleep(sample_s)
    return first, 0.0


def free_cores(sample_s: float = SAMPLE_S) -> int:
    """Cores not busy with other work, counting the calling process's own core as free (it is the
    one that would hand work out), between 1 and `cores_available`."""
    cpus = cores_available()
    first, own = _idle_since_reference(sample_s)
    if first is not None:
        second = _cpu_times()
        d_total = second[1] - first[1] if second else 0.0
        if second and d_total > 0:
            idle = cpus * (second[0] - first[0]) / d_total + own
            return max(1, min(cpus, int(idle + 1 + 0.5)))
    try:
        load = os.getloadavg()[0]
    except (OSError, AttributeError):  # no load average on this platform: assume the cores are free
        return cpus
    return max(1, min(cpus, int(cpus - load + 1 + 0.5)))
