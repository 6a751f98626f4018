"""Raw EMG through the OpenSim import (slow: OpenSim runs twice): refused for tracking without
--emg-process (clear error, non-zero exit, no complete folder); processed with it, and tracked."""
from __future__ import annotations

import json

import numpy as np
import pytest

from physinv.cli import main
from physinv.io.sto import read_table
from physinv.problem import Problem
from tests.conftest import requires_opensim, shared_path


@pytest.mark.slow
@pytest.mark.opensim
@requires_opensim
def test_raw_emg_csv_refused_then_processed(tmp_path, capsys):
    d = shared_path("data", "opensim", "moco3dwalking")
    env = read_table(d / "electromyography.sto")  # processed envelopes at 2000 Hz
    rng = np.random.default_rng(0)
    raw = rng.normal(size=env.data.shape) * (0.02 + env.data)  # zero-mean broadband, modulated by the envelope
    csv = tmp_path / "raw_emg.csv"
    rows = np.column_stack([env.time, raw])
    np.savetxt(csv, rows, delimiter=",", header="time," + ",".join(env.columns), comments="", fmt="%.9g")
    inputs = ["--model", str(d / "subject_walk_scaled.osim"), "--coordinates", str(d / "coordinates.sto"),
              "--external-loads", str(d / "grf_walk.xml"),
              "--function-based-paths", str(d / "subject_walk_scaled_FunctionBasedPathSet.xml"),
              "--t0", "0.48", "--t1", "1.61", "--emg-file", str(csv), "--emg-side", "right",
              "--emg-map", "gastrocnemius=gasmed_r,gaslat_r"]
    raw_problem, processed = tmp_path / "raw.npz", tmp_path / "processed.npz"
    # raw EMG never becomes a problem (the problem's plausibility check), so it can never be tracked
    code = main(["import", *inputs, "--output", str(raw_problem)])
    err = capsys.readouterr().err
    assert code != 0 and "raw EMG" in err and "--emg-process" in err
    assert not raw_problem.exists()

    assert main(["import", *inputs, "--emg-process", "true", "--output", str(processed)]) == 0
    p = Problem.load(processed)
    assert p.emg.muscle_map["soleus"] == ("soleus_r",) and p.emg.muscle_map["gastrocnemius"] == ("gasmed_r", "gaslat_r")
    for c in ("soleus", "gastrocnemius", "tibialis_anterior"):
        e = np.interp(p.time, env.time, env.data[:, env.columns.index(c)])
        assert np.corrcoef(p.emg.data[:, p.emg.channels.index(c)], e)[0, 1] > 0.9, c
    ok = tmp_path / "processed_run"
    assert main(["run", str(processed), "--emg-weight", "5", "--emg-track", "soleus,gastrocnemius",
                 "--phases", "phase1,phase2", "--out", str(ok), "--quiet", "--emg-reference", "false"]) == 0
    et = json.loads((ok / "summary.json").read_text())["emg_tracking"]
    assert et["tracked_channels"] == ["soleus", "gastrocnemius"] and et["tracked_median_r"] > 0.8
