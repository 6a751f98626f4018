"""The OpenSim worker's progress lines, as the parent shows them (no OpenSim needed)."""
from __future__ import annotations

import io
import logging

from physinv.io.opensim import progress


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_stage_lines_become_log_lines_and_a_terminal_line(tmp_path, monkeypatch, caplog, capsys):
    log = tmp_path / "worker.log"
    monkeypatch.setattr(progress, "QUIET_S", 0.0)
    with open(log, "w") as f:
        f.write("[info] something OpenSim says\n")
        f.write(progress.PREFIX + '{"stage": "kinematics", "done": null, "total": null}\n')
    p = progress.WorkerProgress(log, "OpenSim import", stream=io.StringIO())
    with caplog.at_level(logging.INFO, logger="physinv.io.opensim"):
        p.poll()
        p.poll()  # the same stage is logged once
        with open(log, "a") as f:
            progress.emit("muscles", 3, 10)
            f.write(capsys.readouterr().out)
            f.write(progress.PREFIX + '{"stage": "muscl')  # a line still being written is not read
        p.poll()
    msgs = [r.getMessage() for r in caplog.records]
    assert len(msgs) == 2 and "kinematics" in msgs[0] and "muscles" in msgs[1]

    out = Tty()
    t = progress.WorkerProgress(log, "OpenSim import", stream=out)
    t.poll()
    t.close()
    assert "\rOpenSim import: muscles 3/10" in out.getvalue() and "done" in out.getvalue()


def test_quiet_for_short_imports(tmp_path):
    log = tmp_path / "worker.log"
    log.write_text(progress.PREFIX + '{"stage": "model", "done": null, "total": null}\n')
    out = Tty()
    p = progress.WorkerProgress(log, "OpenSim import", stream=out)
    p.poll()
    p.close()
    assert out.getvalue() == ""  # under QUIET_S nothing is shown


def test_steps():
    assert progress.steps(0) == set()
    s = progress.steps(114)
    assert len(s) == 10 and max(s) == 113


def test_worker_facts_reach_listeners_once_and_a_failing_listener_is_dropped(tmp_path, capsys, caplog):
    log = tmp_path / "worker.log"
    progress.emit("kinematics", facts={"time_constants": [[0.01, 0.04]], "sample_rate_hz": 100.0})
    progress.emit("muscles", 1, 10)  # no facts: nobody is called
    log.write_text(capsys.readouterr().out)
    heard, calls = [], []

    def broken(facts):
        calls.append(facts)
        raise RuntimeError("listener bug")

    with progress.on_worker_facts(heard.append), progress.on_worker_facts(broken):
        p = progress.WorkerProgress(log, "OpenSim import", stream=io.StringIO())
        with caplog.at_level(logging.WARNING, logger="physinv.io.opensim"):
            p.poll()
            p.poll()  # lines are read once
        assert progress._LISTENERS == [heard.append]  # the broken one is gone, the import goes on
    assert heard == [{"time_constants": [[0.01, 0.04]], "sample_rate_hz": 100.0}] and len(calls) == 1
    assert "listener bug" in caplog.text
    assert progress._LISTENERS == []


def test_solver_work_starts_from_the_worker_facts(monkeypatch):
    """overlap_with_import preloads the solver once a worker runs and makes the pipeline's own
    identification call (same arguments, so the pipeline finds the result cached) once the time
    constants are known; each once, and no identification when Phase I is not solved."""
    import threading

    import physinv.solver
    from physinv.settings import Settings
    from physinv.solver import linearize, overlap_with_import

    calls, preloads, done = [], [], threading.Event()

    def fake(*args):
        calls.append(args)
        done.set()
        return [], []

    monkeypatch.setattr(linearize, "identify_for_muscles", fake)
    monkeypatch.setattr(physinv.solver, "preload_in_background", lambda: preloads.append(1))
    s = Settings()
    listen = overlap_with_import(s)
    listen({"worker_started": True})
    assert preloads == [1] and not calls
    listen({"time_constants": [[0.01, 0.04], [0.015, 0.06]], "sample_rate_hz": 100.0})
    listen({"time_constants": [[0.01, 0.04]], "sample_rate_hz": 100.0})  # a second worker part: ignored
    assert done.wait(10) and preloads == [1]
    (kind, ta, td, smoothing, fs, scheme, order, seed), = calls
    assert (kind, smoothing, fs, scheme, order, seed) == (s.activation, s.smoothing, 100.0, s.scheme,
                                                          s.identification_order, s.seed)
    assert ta.tolist() == [0.01, 0.015] and td.tolist() == [0.04, 0.06]
    overlap_with_import(Settings(phases=("classical",)))({"time_constants": [[0.01, 0.04]], "sample_rate_hz": 100.0})
    assert len(calls) == 1


def test_block_processes_are_not_forked_while_an_identification_runs(tmp_path):
    """A background identification (overlap_with_import) may still hold the identification lock when
    solve() forks its block processes; a child that inherits a held lock would wait for ever. Run in a
    subprocess with a time limit so that a deadlock fails the test instead of hanging it."""
    import subprocess
    import sys

    code = """
import threading, time
from physinv.datasets import default_trial_path
from physinv.problem import Problem
from physinv.settings import Settings
from physinv.solver import linearize
from physinv.solver.pipeline import solve
p = Problem.load(default_trial_path())
held = threading.Event()
def hold():
    with linearize._IDENTIFY_LOCK:
        held.set()
        time.sleep(1.0)
threading.Thread(target=hold, daemon=True).start()
held.wait()
r = solve(p, Settings(parallel=True))
print(r.status, r.timings["parallel"])
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**__import__("os").environ, "PHYSINV_CACHE": str(tmp_path)})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["optimal", "1.0"]
