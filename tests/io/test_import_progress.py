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
