"""Free cores: from /proc/stat samples where readable, else the load average; always 1..available."""
from __future__ import annotations

import physinv.cores as cores


def test_free_cores_within_bounds():
    n = cores.free_cores(0.01)
    assert 1 <= n <= cores.cores_available()


def test_free_cores_from_proc_stat_samples(monkeypatch):
    monkeypatch.setattr(cores, "cores_available", lambda: 4)
    readings = iter([(1000.0, 4000.0), (1150.0, 4400.0)])  # 150 of 400 jiffies idle = 1.5 cores idle
    monkeypatch.setattr(cores, "_cpu_times", lambda: next(readings))
    monkeypatch.setattr(cores.time, "sleep", lambda s: None)
    assert cores.free_cores() == 3  # 1.5 idle + this process's own core, rounded


def test_free_cores_falls_back_to_the_load_average(monkeypatch):
    monkeypatch.setattr(cores, "cores_available", lambda: 2)
    monkeypatch.setattr(cores, "_cpu_times", lambda: None)
    monkeypatch.setattr(cores.os, "getloadavg", lambda: (2.0, 2.0, 2.0))
    assert cores.free_cores() == 1  # both cores busy: only this process's own
    monkeypatch.setattr(cores.os, "getloadavg", lambda: (0.1, 0.1, 0.1))
    assert cores.free_cores() == 2
