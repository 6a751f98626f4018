"""Stopping a batch halfway (SIGINT, then SIGKILL of the process) leaves resumable state; reruns compute
only the trials whose complete outputs are missing."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from physinv.batch.runner import run_batch
from physinv.experiments.synthetic import make_problem
from physinv.io.results import is_complete

N_TRIALS = 16
REPO = Path(__file__).resolve().parents[2]


def _complete(out: Path) -> set[str]:
    trials = out / "trials"
    return {p.name.rsplit("-", 1)[0] for p in trials.iterdir() if is_complete(p)} if trials.exists() else set()


def _worker_pids(out: Path) -> set[int]:
    pids = set()
    for m in (out / ".physinv-running").glob("*.json"):
        try:
            pids.add(int(json.loads(m.read_text())["pid"]))
        except (OSError, ValueError, KeyError):
            pass
    return pids


def _gone(pids: set[int], within_s: float) -> bool:
    end = time.monotonic() + within_s
    while time.monotonic() < end:
        alive = [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        if not alive:
            return True
        time.sleep(0.2)
    return False


def _default_sigint() -> None:
    # A shell starts background jobs with SIGINT ignored, and children inherit that: give the
    # batch the disposition of a terminal job, whatever launched the test run.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(manifest: Path, out: Path, workers: int) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-m", "physinv", "batch", str(manifest), "--out", str(out), "--workers",
                             str(workers)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=REPO,
                            preexec_fn=_default_sigint)


def _stop_after(proc: subprocess.Popen, out: Path, n_complete: int, sig: int, timeout_s: float = 240) -> set[str]:
    end = time.monotonic() + timeout_s
    while len(_complete(out)) < n_complete:
        assert proc.poll() is None, f"batch ended early: {proc.communicate()}"
        assert time.monotonic() < end, "batch made no progress"
        time.sleep(0.1)
    proc.send_signal(sig)
    proc.wait(timeout=60)
    return _complete(out)


@pytest.mark.slow
def test_sigint_then_sigkill_then_rerun_finishes_only_what_is_missing(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    rows = ["id,problem"]
    for i in range(N_TRIALS):
        # ~0.5 s per trial: long enough that the signals land while trials are still running
        make_problem(16, 150, 4, 60.0, seed=i).problem.save(d / f"t{i:02d}.npz")
        rows.append(f"t{i:02d},t{i:02d}.npz")
    manifest = d / "m.csv"
    manifest.write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"

    # 1. Ctrl-C: exit code 130, a summary saying what did not run, no worker left behind
    proc = _start(manifest, out, 2)
    _stop_after(proc, out, 2, signal.SIGINT)
    stderr = proc.stderr.read()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    assert _gone(_worker_pids(out), 10)
    done1 = _complete(out)
    assert 2 <= len(done1) < N_TRIALS
    doc = json.loads((out / "summary.json").read_text())
    statuses = {r["id"]: r["status"] for r in doc["trials"]}
    assert doc["batch"]["interrupted"] is True
    assert {i for i, s in statuses.items() if s == "optimal"} == done1
    assert set(statuses.values()) <= {"optimal", "interrupted", "not_run"}
    stamps = {t: p.stat().st_mtime_ns for t in done1 for p in (out / "trials").glob(f"{t}-*/summary.json")}

    # 2. rerun, then SIGKILL: the workers notice their parent died and stop by themselves
    proc = _start(manifest, out, 1)
    _stop_after(proc, out, len(done1) + 2, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    assert _gone(_worker_pids(out), 15), "orphaned workers kept running"
    done2 = _complete(out)
    assert done1 < done2 and len(done2) < N_TRIALS
    after = {t: p.stat().st_mtime_ns for t in done1 for p in (out / "trials").glob(f"{t}-*/summary.json")}
    assert after == stamps  # the second run did not recompute the first run's trials

    # 3. the last rerun computes exactly the rest
    run = run_batch(manifest, out, workers=1, progress=False)
    assert run.exit_code == 0
    assert {r["id"] for r in run.rows if r["skipped"]} == done2
    assert set(run.computed) == {f"t{i:02d}" for i in range(N_TRIALS)} - done2
    assert not list(out.rglob("*.tmp"))  # atomic writes left no temporary file behind
