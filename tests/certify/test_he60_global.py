"""End to end: ``--certify global`` on the paper's He 60 Hz study closes to the gap tolerance, finds the
optimum the random starts found below the hot start's, and writes it (shared data; slow)."""
from __future__ import annotations

import pytest

from physinv.objective import Objective
from physinv.problem import Problem
from physinv.result import certificate_line
from physinv.settings import Settings
from physinv.solver.pipeline import solve_block
from physinv.solver.prepare import prepare
from tests.conftest import shared_path

HOT_START = 38.352666  # the hot start's objective (benchmarks/results/certified_gap.json, he60)
BEST_RANDOM = 38.287341  # the best of 50 random starts there


@pytest.mark.slow
def test_global_certifies_the_he60_study_and_writes_the_better_point():
    p = Problem.load(shared_path("reference", "export", "3dwalking_dt0.01", "bundle.npz")).resample(60.0)
    settings = Settings(activation="he", time_constants=(0.011, 0.068), objective=Objective(), certify="global")
    out = solve_block(prepare(p, settings).block("right"))
    cert = out.result.certificate
    assert cert["status"] == "certified" and cert["certified_gap"] <= settings.certify_gap, cert.get("details")
    assert cert["written"] == "better point"
    assert cert["hot_start_objective"] == pytest.approx(HOT_START, rel=1e-6)
    assert cert["phase2_objective"] == pytest.approx(BEST_RANDOM, rel=1e-6) == out.result.objective
    assert cert["lower_bound"] <= out.result.objective
    assert out.solutions[out.result.solution].report.details["hot_start_objective"] == cert["hot_start_objective"]
    assert "found this better point" in certificate_line("right", cert)


def test_a_better_point_that_does_not_reconverge_lower_keeps_the_hot_start():
    """``_better_point`` from the hot start's own point: Phase II ends at the same objective, not lower,
    so the hot start's solution is written and the certificate says so (nothing else changes)."""
    from physinv.certify.certificate import Certificate
    from physinv.experiments.synthetic import make_problem
    from physinv.solver.pipeline import _better_point
    from physinv.status import Certification
    from physinv.solver.prepare import PreparedBlock

    problem = make_problem(8, 30, 2, 60.0, seed=4, reserves=50.0).problem
    blk = PreparedBlock.whole(problem, Settings(activation="he", objective=Objective()))
    ph1 = blk.phase1().solve()
    fin = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True)
    f = fin.report.objective
    cert = Certificate("all", "global", Certification.CERTIFIED, f, 0.99 * f, f, 0.0, a=fin.a, c=fin.c)
    assert _better_point(blk, fin, cert) is fin
    d = cert.to_dict()
    assert d["written"].startswith("hot start") and d["phase2_objective"] == f and "hot_start_objective" not in d
    cert.write_better_point(0.995 * f)  # as when it re-converges lower: the certificate describes that point
    d = cert.to_dict()
    assert d["hot_start_objective"] == f and d["certified_gap"] == pytest.approx(1 - 0.99 / 0.995)
    assert d["hot_start_certified_gap"] == pytest.approx(0.01)
