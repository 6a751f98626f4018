"""Free cores: from /proc/stat samples where readable, else the load average; always 1..available."""
from __future__ import annotations

import time
import types

import pytest

import physinv.cores as cores


def _clock(monkeypatch, **funcs) -> None:
    """Replace physinv.cores' view of the time module only: patching time.monotonic/sleep themselves
    would also hit other threads of the test process (a dask cluster's event loop)."""
    real = {name: getattr(time, name) for name in ("monotonic", "process_time", "sleep")}
    monkeypatch.setattr(cores, "time", types.SimpleNamespace(**{**real, **funcs}))


def test_free_cores_within_bounds():
    n = cores.free_cores(0.01)
    assert 1 <= n <= cores.cores_available()


def test_free_cores_from_proc_stat_samples(monkeypatch):
    monkeypatch.setattr(cores, "cores_available", lambda: 4)
    readings = iter([(1000.0, 4000.0), (1150.0, 4400.0)])  # 150 of 400 jiffies idle = 1.5 cores idle
    monkeypatch.setattr(cores, "_cpu_times", lambda: next(readings))
    _clock(monkeypatch, sleep=lambda s: None)
    assert cores.free_cores() == 3  # 1.5 idle + this process's own core, rounded


def test_free_cores_falls_back_to_the_load_average(monkeypatch):
    monkeypatch.setattr(cores, "cores_available", lambda: 2)
    monkeypatch.setattr(cores, "_cpu_times", lambda: None)
    monkeypatch.setattr(cores.os, "getloadavg", lambda: (2.0, 2.0, 2.0))
    assert cores.free_cores() == 1  # both cores busy: only this process's own
    monkeypatch.setattr(cores.os, "getloadavg", lambda: (0.1, 0.1, 0.1))
    assert cores.free_cores() == 2


def test_free_cores_measures_since_start_sampling_without_sleeping(monkeypatch):
    monkeypatch.setattr(cores, "cores_available", lambda: 2)
    readings = iter([(1000.0, 2000.0), (1040.0, 2200.0)])  # 40 of 200 jiffies idle = 0.4 cores idle
    monkeypatch.setattr(cores, "_cpu_times", lambda: next(readings))
    clock = iter([10.0, 11.0])  # monotonic: 1 s between the readings
    cpu = iter([5.0, 5.9])  # this process used 0.9 s of CPU in that second: its own core, busy
    _clock(monkeypatch, monotonic=lambda: next(clock), process_time=lambda: next(cpu),
           sleep=lambda s: pytest.fail("slept although a reading was there"))
    cores.start_sampling()
    # 0.4 idle + 0.9 of its own (idle to others) = 1.3 free, + its own core as in the sleeping case: 2
    assert cores.free_cores() == 2
    assert cores._reference is None  # used once


def test_a_stale_or_too_recent_reference_falls_back_to_sleeping(monkeypatch):
    if cores._cpu_times() is None:
        pytest.skip("no /proc/stat here")
    slept = []
    _clock(monkeypatch, sleep=lambda s: slept.append(s))
    cores.start_sampling()
    cores.free_cores(sample_s=60.0)  # the reading is younger than the sample time: sleep
    assert slept == [60.0] and cores._reference is None
    cores.start_sampling()
    monkeypatch.setattr(cores, "_reference", (*cores._reference[:2], cores._reference[2] - 2 * cores.REFERENCE_MAX_AGE_S,
                                              cores._reference[3]))
    cores.free_cores(sample_s=0.01)
    assert slept == [60.0, 0.01]
