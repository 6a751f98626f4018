"""One status vocabulary: solver codes mapped once, success and severity, the worst of several."""
from __future__ import annotations

import json

import pytest

from physinv.status import PhaseReport, Status, from_cvxpy, from_ipopt, worst


def test_status_is_text_in_json_and_comparisons():
    assert Status.OPTIMAL == "optimal" and json.dumps({"s": Status.TIME_LIMIT}) == '{"s": "time_limit"}'
    assert str(Status.INFEASIBLE) == "infeasible" and f"{Status.ERROR}" == "error"


@pytest.mark.parametrize("status, success", [(Status.OPTIMAL, True), (Status.ACCEPTABLE, True),
                                             (Status.ITERATION_LIMIT, False), (Status.TIME_LIMIT, False),
                                             (Status.INFEASIBLE, False), (Status.ERROR, False),
                                             (Status.SKIPPED, False)])
def test_success(status, success):
    assert status.success is success


def test_worst_orders_by_severity():
    assert worst(["optimal", "acceptable"]) is Status.ACCEPTABLE
    assert worst([Status.OPTIMAL, Status.INFEASIBLE, Status.TIME_LIMIT]) is Status.INFEASIBLE
    assert worst(["error", "infeasible"]) is Status.ERROR
    assert worst(["skipped", "optimal"]) is Status.OPTIMAL
    assert worst([]) is Status.SKIPPED
    assert worst(["no such status"]) is Status.ERROR


def test_solver_codes_are_mapped_once():
    assert from_ipopt("Solve_Succeeded") is Status.OPTIMAL
    assert from_ipopt("Maximum_WallTime_Exceeded") is Status.TIME_LIMIT
    assert from_ipopt("Infeasible_Problem_Detected") is Status.INFEASIBLE
    assert from_ipopt("something new") is Status.ERROR
    assert from_cvxpy("optimal") is Status.OPTIMAL and from_cvxpy("optimal_inaccurate") is Status.ACCEPTABLE
    assert from_cvxpy("user_limit", "MaxTime") is Status.TIME_LIMIT
    assert from_cvxpy("user_limit") is Status.ITERATION_LIMIT
    assert from_cvxpy(None) is Status.ERROR


def test_phase_report_keeps_a_status():
    r = PhaseReport(phase="phase1", status="optimal")
    assert r.status is Status.OPTIMAL and r.success
    r.status = "iteration_limit"
    assert r.status is Status.ITERATION_LIMIT and not r.success
    assert r.to_dict()["status"] == "iteration_limit"


def test_phase1_time_limit_reads_time_limit():
    """A Phase I stopped by its clock reports time_limit (it said iteration_limit before)."""
    from physinv.datasets import default_trial_path
    from physinv.problem import Problem
    from physinv.settings import Settings
    from physinv.solver.prepare import prepare

    p = Problem.load(default_trial_path())
    blk = prepare(p, Settings()).block("right")
    sol = blk.phase1().solve(time_limit_s=1e-3)
    assert sol.report.status is Status.TIME_LIMIT, sol.report
