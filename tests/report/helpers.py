"""Test helpers for reports: a small synthetic walking-like problem with GRF, EMG and two full
gait cycles, and headless Chromium."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from physinv.experiments.synthetic import make_problem
from physinv.problem import EMG, Problem

CYCLE_S = 0.8
STANCE_FRACTION = 0.6
FIRST_HS_S = 0.15


def foot_force(t: np.ndarray, offset_s: float, body_weight_n: float = 700.0) -> np.ndarray:
    """A vertical GRF with stance = the first 60 % of each 0.8 s cycle after ``offset_s`` (N)."""
    phase = ((t - offset_s) % CYCLE_S) / CYCLE_S
    shape = np.sin(np.pi * np.clip(phase / STANCE_FRACTION, 0.0, 1.0)) ** 0.5
    return np.where(phase < STANCE_FRACTION, body_weight_n * shape, 0.0)


def gait_problem(seed: int = 0, n_samples: int = 132, lag_samples: int = 2) -> Problem:
    """12 muscles 'm0..m11' (no side suffix), 4 dofs, 60 Hz, 2.2 s: right heel strikes at 0.15,
    0.95, 1.75 s (two full cycles), left foot half a cycle later; EMG channels 'ch_a' → m0 and
    'ch_b' → m1 + m2, copies of the generating excitations delayed by ``lag_samples``."""
    sp = make_problem(12, n_samples, 4, 60.0, seed=seed, reserves=1.0, name="synthetic_gait")
    p = sp.problem
    t = np.asarray(p.time)
    grf = np.stack([foot_force(t, FIRST_HS_S), foot_force(t, FIRST_HS_S + CYCLE_S / 2)], axis=1)
    u = sp.truth.excitation
    a = np.roll(u[:, 0], lag_samples)
    a[:lag_samples] = u[0, 0]
    b = np.roll(u[:, 1:3].mean(axis=1), lag_samples)
    b[:lag_samples] = b[lag_samples]
    data = np.stack([a / a.max(), b / b.max()], axis=1)
    emg = EMG(("ch_a", "ch_b", "ch_none"), data=np.column_stack([data, np.full(t.size, 0.3)]),
              muscle_map={"ch_a": ("m0",), "ch_b": ("m1", "m2"), "ch_none": ()})
    prov = dict(p.provenance, grf_body_names=["calcn_r", "calcn_l"], body_mass_kg=71.4)
    return p.replace(emg=emg, extras={"grf_vertical": grf}, provenance=prov)


def chromium() -> str | None:
    """The headless browser, if installed (Debian package `chromium`)."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def run_chromium(args: list[str], profile: Path, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Run headless Chromium with a throwaway profile and no network services."""
    exe = chromium()
    assert exe is not None
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
           "--disable-dev-shm-usage", f"--user-data-dir={profile}", *args]
    env = dict(os.environ, HOME=str(profile))
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
