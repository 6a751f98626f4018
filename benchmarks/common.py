"""Helpers shared by the benchmark scripts (no OpenSim, no CasADi imported here).

* `run_child`: run a command in its own process and measure it from outside: wall time, CPU time
  (user + system of the child and the grandchildren it waited for) and peak resident memory, from
  ``os.wait4`` (the kernel's per-child resource record: no psutil, no /usr/bin/time needed).
* `machine_info`, `write_json` (atomic), `median_range`, `corr_columns`, `onset_agreement`.
"""
from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT_SHARED = REPO.parent / "shared"
PYTHON = sys.executable


@dataclass
class ChildRun:
    """A finished child process as seen from outside."""

    returncode: int
    wall_s: float
    cpu_s: float  # user + system, child and the descendants it waited for
    peak_rss_mb: float  # ru_maxrss of the child (max over it and its waited-for descendants)
    log: str  # path of the captured stdout + stderr

    def to_dict(self) -> dict[str, Any]:
        return dict(returncode=self.returncode, wall_s=self.wall_s, cpu_s=self.cpu_s,
                    peak_rss_mb=self.peak_rss_mb, log=self.log)


def run_child(cmd: Sequence[str], *, log: str | os.PathLike, env: Mapping[str, str] | None = None,
              cwd: str | os.PathLike | None = None, timeout_s: float = 3600.0) -> ChildRun:
    """Run ``cmd`` (stdout and stderr to ``log``) and measure it with ``os.wait4``.

    The child is killed (its own process group) after ``timeout_s``.
    """
    log = Path(log)
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as f:
        t0 = time.perf_counter()
        proc = subprocess.Popen(list(map(str, cmd)), stdout=f, stderr=subprocess.STDOUT,
                                env=dict(env) if env is not None else None, cwd=cwd, start_new_session=True)
        deadline = t0 + timeout_s
        while True:
            pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
            if pid == proc.pid:
                break
            if time.perf_counter() > deadline:
                os.killpg(proc.pid, 9)
                pid, status, ru = os.wait4(proc.pid, 0)
                break
            time.sleep(0.05)
        wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    return ChildRun(proc.returncode, wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0, str(log))


def self_usage() -> dict[str, float]:
    """CPU time and peak RSS of the calling process (for the runners' own reports)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return {"cpu_s": r.ru_utime + r.ru_stime, "peak_rss_mb": r.ru_maxrss / 1024.0}


def machine_info() -> dict[str, Any]:
    """Platform, CPU model and count, load average at the time of the call."""
    info: dict[str, Any] = {"platform": platform.platform(), "cpus": os.cpu_count(),
                            "python": platform.python_version()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        info["loadavg_at_start"] = list(os.getloadavg())
    except OSError:
        pass
    try:
        with open("/proc/meminfo") as f:
            info["mem_total_gb"] = round(int(f.readline().split()[1]) / 1024**2, 1)
    except (OSError, ValueError, IndexError):
        pass
    return info


def python_versions() -> dict[str, str]:
    """Versions of the numeric stack in this interpreter (importing casadi is fine here)."""
    out = {"python": platform.python_version()}
    for mod in ("physinv", "numpy", "scipy", "cvxpy", "clarabel", "casadi", "matplotlib"):
        try:
            m = __import__(mod)
            out[mod] = str(getattr(m, "__version__", "?"))
        except Exception:  # pragma: no cover - optional
            pass
    return out


def opensim_version(env: Mapping[str, str]) -> str | None:
    """``opensim.__version__`` from a clean child process (None when opensim is missing)."""
    try:
        r = subprocess.run([PYTHON, "-c", "import opensim; print(opensim.GetVersionAndDate())"],
                           env=dict(env), capture_output=True, text=True, timeout=120)
        return r.stdout.strip().splitlines()[-1] if r.returncode == 0 and r.stdout.strip() else None
    except Exception:
        return None


def jsonable(x: Any) -> Any:
    """numpy scalars/arrays and NaN/inf -> JSON-friendly values (NaN -> None)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    return x


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write JSON atomically (temp file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(jsonable(data), indent=1, allow_nan=False))
    os.replace(tmp, path)
    return path


def median_range(values: Sequence[float]) -> dict[str, Any]:
    """{"median", "min", "max", "n", "values"} of finite values (None when there are none)."""
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    if not v:
        return {"median": None, "min": None, "max": None, "n": 0, "values": []}
    return {"median": float(np.median(v)), "min": min(v), "max": max(v), "n": len(v), "values": v}


def fmt_mr(d: Mapping[str, Any], fmt: str = ".3g") -> str:
    """'median [min–max]' of a `median_range` dict."""
    if d.get("median") is None:
        return "-"
    if d["n"] == 1:
        return format(d["median"], fmt)
    return f"{format(d['median'], fmt)} [{format(d['min'], fmt)}–{format(d['max'], fmt)}]"


def corr_columns(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pearson correlation of matching columns (NaN where a column is constant)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    xc, yc = x - x.mean(0), y - y.mean(0)
    den = np.sqrt((xc**2).sum(0) * (yc**2).sum(0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 1e-300, (xc * yc).sum(0) / np.where(den > 0, den, 1.0), np.nan)


def corr_summary(x: np.ndarray, y: np.ndarray, names: Sequence[str], worst: int = 5) -> dict[str, Any]:
    """Median/min correlation over columns, RMS and max |difference|, and the lowest columns."""
    c = corr_columns(x, y)
    order = np.argsort(np.nan_to_num(c, nan=-2.0))[:worst]
    return {"median_corr": float(np.nanmedian(c)), "min_corr": float(np.nanmin(c)),
            "rms": float(np.sqrt(np.mean((np.asarray(x) - np.asarray(y)) ** 2))),
            "max_abs": float(np.max(np.abs(np.asarray(x) - np.asarray(y)))),
            "lowest": {names[j]: float(c[j]) for j in order}}


def on_mask(x: np.ndarray, fraction: float = 0.3) -> np.ndarray:
    """'On' where a signal exceeds min + fraction·(max − min) (columns independently)."""
    x = np.asarray(x, float)
    lo, hi = x.min(0), x.max(0)
    return x > lo + fraction * (hi - lo)


def onset_times(t: np.ndarray, on: np.ndarray) -> np.ndarray:
    """Times where a boolean history switches off → on."""
    idx = np.flatnonzero(~on[:-1] & on[1:]) + 1
    return np.asarray(t)[idx]


def onset_agreement(t: np.ndarray, x: np.ndarray, emg: np.ndarray, fraction: float = 0.3) -> dict[str, float]:
    """Agreement of on/off timing of one excitation history ``x`` with one EMG envelope.

    Both are thresholded at ``fraction`` of their own range. Returns the fraction of samples where
    both agree (on/on or off/off) and the median |time| from each EMG onset to the nearest
    excitation onset (s; NaN when either has no onset).
    """
    a, b = on_mask(x[:, None], fraction)[:, 0], on_mask(emg[:, None], fraction)[:, 0]
    ta, tb = onset_times(t, a), onset_times(t, b)
    lag = float(np.median([np.min(np.abs(ta - s)) for s in tb])) if ta.size and tb.size else float("nan")
    return {"on_off_agreement": float(np.mean(a == b)), "median_onset_lag_s": lag}


def git_state() -> dict[str, Any]:
    """HEAD commit and whether the work tree has changes (benchmarks run on uncommitted code)."""
    def run(*a: str) -> str:
        try:
            return subprocess.run(["git", *a], cwd=REPO, capture_output=True, text=True, timeout=30).stdout
        except Exception:
            return ""
    return {"head": run("rev-parse", "HEAD").strip(),
            "dirty_files": [ln[3:] for ln in run("status", "--porcelain").splitlines() if len(ln) > 3]}
