"""`physinv run` gives the same results from OpenSim inputs directly, from the problem file that
`physinv import` writes, and from the embedded default trial (slow: OpenSim runs twice)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from physinv.cli import main
from physinv.io.sto import read_table
from tests.conftest import requires_opensim, shared_path


@pytest.mark.slow
@pytest.mark.opensim
@requires_opensim
def test_same_results_from_opensim_inputs_problem_file_and_demo(tmp_path):
    d = shared_path("data", "opensim", "moco3dwalking")
    inputs = ["--model", str(d / "subject_walk_scaled.osim"), "--coordinates", str(d / "coordinates.sto"),
              "--external-loads", str(d / "grf_walk.xml"),
              "--function-based-paths", str(d / "subject_walk_scaled_FunctionBasedPathSet.xml"),
              "--import-rate", "100", "--t0", "0.48", "--t1", "1.61",
              # the embedded trial's processing: exampleMocoInverse's (MOCOINVERSE_EQUIVALENT)
              "--active-force-width", "1.5", "--excitation-floor", "model"]
    common = ["--quiet", "--phases", "phase1,phase2"]
    problem_file = tmp_path / "walk.npz"
    # --assembly opensim: MocoInverse's assembler, as the embedded demo trial was built
    assert main(["import", *inputs, "--assembly", "opensim", "--output", str(problem_file)]) == 0
    assert main(["run", str(problem_file), "--out", str(tmp_path / "from_file"), *common]) == 0
    assert main(["run", *inputs, "--out", str(tmp_path / "direct"), *common]) == 0  # default: coupler functions
    assert main(["demo", "--out", str(tmp_path / "demo"), *common]) == 0
    runs = {k: json.loads((tmp_path / k / "summary.json").read_text()) for k in ("from_file", "direct", "demo")}
    acts = {k: read_table(tmp_path / k / "activations.sto").data for k in runs}
    assert runs["demo"]["objective"] == pytest.approx(runs["from_file"]["objective"], rel=1e-6)
    np.testing.assert_allclose(acts["demo"], acts["from_file"], atol=1e-5)
    # coupled coordinates from the coupler functions move tau_id by up to 0.11 N (the assembler's
    # tolerance, see physinv.io.opensim.constraints): measured 1.1e-5 relative in the objective
    assert runs["direct"]["objective"] == pytest.approx(runs["from_file"]["objective"], rel=5e-5)
    np.testing.assert_allclose(acts["direct"], acts["from_file"], atol=5e-3)
    assert runs["direct"]["provenance"]["inputs"]["coordinates"]["sha256"] == \
        runs["from_file"]["provenance"]["inputs"]["coordinates"]["sha256"]
