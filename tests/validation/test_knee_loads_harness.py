"""`physinv validate knee-loads` end to end on GC5 trial ss1 (OpenSim import, solves, joint reactions)."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import requires_opensim, shared_path

pytestmark = [pytest.mark.slow, requires_opensim]


def test_harness_on_one_trial(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from physinv.cli import main

    data = shared_path("data", "gc5")
    rc = main(["validate", "knee-loads", "--data", str(data), "--trials", "ss1", "--methods",
               "physinv_default,emg_informed", "--out", str(tmp_path), "--name", "kl", "--quiet"])
    assert rc == 0
    rec = json.loads((tmp_path / "kl.json").read_text())
    for f in ("kl.png", "kl_curves.csv", "kl.html"):
        assert (tmp_path / f).stat().st_size > 1000
    ss1 = rec["trials"]["ss1"]
    assert set(ss1) >= {"physinv_default", "emg_informed", "reference_so_jr", "reference_so_physinv_jr"}
    for m, v in ss1.items():
        assert set(v) == {"rmse_bw", "r", "r2", "peak1_err_bw", "peak2_err_bw"}
        assert all(np.isfinite(x) for x in v.values()), m
    # the source's SO + JR as the README recomputes it
    assert ss1["reference_so_jr"]["rmse_bw"] == pytest.approx(0.308, abs=5e-4)
    assert ss1["reference_so_jr"]["r2"] == pytest.approx(0.840, abs=5e-4)
    # the chain check: the source's SO forces through physinv's JointReaction give the source's reaction
    ref, chk = (np.asarray(rec["curves"]["ss1"][k]) for k in ("reference_so_jr", "reference_so_physinv_jr"))
    assert np.sqrt(np.mean((ref - chk) ** 2)) < 0.1
    # physinv's solves are real: optimal, and contact forces in the physiological range (1.5-4 BW peak)
    info = rec["info"]["trials"]["ss1"]["methods"]
    assert info["emg_informed"]["status"] == "optimal"
    assert info["physinv_default"]["status"] == "optimal"
    for m in ("emg_informed", "physinv_default"):
        assert 1.5 < max(rec["curves"]["ss1"][m]) < 4.0
    assert rec["recommended"] == "physinv_default" and rec["recommended_with_emg"] == "emg_informed"
    assert rec["mean"]["physinv_default"] == ss1["physinv_default"]
    # the defaults were chosen on these trials: physinv's default no worse than the source's own SO + JR
    assert ss1["physinv_default"]["rmse_bw"] <= ss1["reference_so_jr"]["rmse_bw"]
    # EMG: 14 channels tracked (gracilis and gmed flat), one fitted scale each, inside the bounds
    emg = rec["info"]["trials"]["ss1"]["emg"]
    assert emg["flat"] == ["gracilis", "gmed"] and len(emg["map"]) == 14
    scales = info["emg_informed"]["emg_scales"]
    assert set(scales) == set(emg["map"]) and all(0.01 - 1e-6 <= v <= 1 + 1e-6 for v in scales.values())
    # every method's left-leg activations are compared with the EMG; tracking raises the agreement
    agree = {m: info[m]["emg_agreement"] for m in ("physinv_default", "emg_informed")}
    assert set(agree["emg_informed"]["r"]) == {m for ms in emg["map"].values() for m in ms}
    assert agree["emg_informed"]["median_r"] > agree["physinv_default"]["median_r"]
    # tracking moves the solution: the knee curve differs from the effort-only one on the same processing
    a, e = (np.asarray(rec["curves"]["ss1"][k]) for k in ("physinv_default", "emg_informed"))
    assert np.sqrt(np.mean((a - e) ** 2)) > 0.01
    # the timing diagnostic is reported and does not change the scores
    lag = rec["timing_diagnostic"]["trials"]["ss1"]["emg_informed"]
    assert -10 <= lag["lag_pct"] <= 10 and lag["r_at_zero"] == pytest.approx(ss1["emg_informed"]["r"], abs=1e-9)
    assert any("GRF2 acts on no body of the model" in w for w in rec["info"]["trials"]["ss1"]["warnings"])


def test_cli_help_names_every_method():
    """`physinv validate knee-loads --help` lists every method of the harness."""
    from physinv.validation.knee_loads import METHODS

    text = open(Path(__file__).resolve().parents[2] / "physinv" / "cli.py").read()
    helptext = text[text.index('v.add_argument("--methods"'):text.index('v.add_argument("--lowpass"')]
    flat = re.sub(r'"\s*\n\s*"', "", helptext)
    for name in METHODS:
        assert re.search(rf"\b{name}\b", flat), name
