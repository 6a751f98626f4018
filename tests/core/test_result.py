"""Result: statuses, the run folder round trip, identification records as objects."""
from __future__ import annotations

import json

import numpy as np
import pytest

from physinv.experiments.synthetic import make_problem
from physinv.io.results import read_result, write_result
from physinv.physiology.activation import HeActivation
from physinv.settings import Settings
from physinv.solver.linearize import ActivationIdentification
from physinv.solver.pipeline import solve
from physinv.status import Status


@pytest.fixture(scope="module")
def result():
    s = make_problem(n_muscles=6, n_dofs=2, n_samples=30, activation_model=HeActivation(0.011, 0.068), seed=4)
    return solve(s.problem, Settings(activation="he", phases=("phase1", "phase2", "classical"), parallel=False))


def test_status_is_the_worst_block_status(result):
    assert result.status is Status.OPTIMAL and result.success
    result.blocks[0].phases["phase2"].status = "time_limit"
    try:
        assert result.status is Status.TIME_LIMIT and not result.success
    finally:
        result.blocks[0].phases["phase2"].status = "optimal"


def test_written_summary_is_what_write_result_returns(result, tmp_path):
    summary = write_result(result, tmp_path / "run")
    assert json.loads((tmp_path / "run" / "summary.json").read_text()) == summary
    back = read_result(tmp_path / "run")
    assert np.allclose(back.force, result.force, equal_nan=True) and back.status == result.status


def test_identification_travels_as_an_object(result, tmp_path):
    write_result(result, tmp_path / "run")
    records = json.loads((tmp_path / "run" / "identification.json").read_text())["models"]
    obj = ActivationIdentification.from_dict(records[0])
    assert obj.fs == pytest.approx(result.identification[0]["fs"]) and obj.preferred_order == 1
    # the validation signal shown in reports is the one identification used, not a re-simulation
    y = obj.model.simulate(obj.u_validation[0])
    rms = float(np.sqrt(np.mean((y - obj.a_validation[0]) ** 2)))
    assert rms < 0.05 and obj.to_dict()["models"] == records[0]["models"]
