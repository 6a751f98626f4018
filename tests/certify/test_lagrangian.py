"""The relaxation's Lagrangian at fitted multipliers: a valid bound for any multipliers, tight where Phase II is."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.certify.lagrangian import Lagrangian, lagrangian_bound
from physinv.certify.program import exact_program
from physinv.certify.relaxation import Relaxation
from physinv.experiments.synthetic import make_problem
from physinv.objective import Objective
from physinv.settings import Settings
from physinv.solver.prepare import PreparedBlock
from tests.certify.toys import one_muscle, two_sample_optimum


def _solved(settings: Settings, seed: int = 4):
    problem = make_problem(8, 30, 2, 60.0, seed=seed, reserves=50.0).problem
    blk = PreparedBlock.whole(problem, settings)
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True, multipliers=ph1.multipliers)
    assert ph2.report.success
    return blk, ph2


@pytest.mark.parametrize("scheme,initial", [("backward_euler", "steady"), ("trapezoidal", "free"),
                                            ("midpoint", "periodic")])
def test_any_multipliers_give_a_bound_below_the_relaxation_with_the_same_cuts(scheme, initial):
    """Weak duality, checked against Clarabel: the relaxation with exactly the Lagrangian's cuts solved
    as a QP has an optimum no lower than g at the fitted multipliers nor at 30 random ones (μ ≥ 0);
    a wrong sign in g would put some of them above it."""
    blk, ph2 = _solved(Settings(scheme=scheme, initial=initial))
    rx = Relaxation(exact_program(blk))
    lg = Lagrangian(rx, ph2.a, ph2.c)
    lo, hi = rx.full_ranges()
    status, qp, *_ = rx._solve_once(lg.cuts, lo, hi, np.zeros(0, int))
    assert status == "optimal"
    fitted = lg.fit()
    assert fitted.lower_bound <= qp + 1e-7 * abs(qp)
    assert fitted.lower_bound >= qp - 1e-3 * abs(qp)  # and the fit is close to the dual optimum here
    rng = np.random.default_rng(0)
    nA, nE, nG = lg.A.shape[0], lg.E.shape[0], lg.h.size
    values = []
    for _ in range(30):
        s = rng.uniform(0.0, 2.0)
        lam = fitted.equilibrium_dual * s + rng.normal(0.0, 1.0, nA)
        mu = np.maximum(0.0, rng.normal(0.0, 1.0, nG))
        values.append(lg.value(lam, rng.normal(0.0, 1.0, nE), mu))
    assert max(values) <= qp + 1e-9 * abs(qp)
    with pytest.raises(ValueError, match="non-negative"):
        lg.value(np.zeros(nA), np.zeros(nE), -np.ones(nG))


@pytest.mark.parametrize("activation", ["degroote_fregly", "he"])
def test_bound_below_the_global_optimum_of_a_two_sample_problem(activation):
    """The two-sample toy whose global optimum is known by dense search (``two_sample_optimum``):
    the Lagrangian bound at Phase II's point is below it (and close with DeGrooteFregly)."""
    blk = one_muscle(2, [0.8, 0.0], Settings(activation=activation))
    f_star, a_star = two_sample_optimum(blk)
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True)
    lb = lagrangian_bound(Relaxation(exact_program(blk)), ph2.a, ph2.c).lower_bound
    assert lb <= f_star
    if activation == "degroote_fregly":
        assert f_star - lb <= 1e-4 * f_star


def test_certificate_uses_it_where_it_certifies_and_cubic_costs_are_left_to_the_relaxation():
    """DeGrooteFregly: the Lagrangian certifies alone; Σ (F/C)³ has no closed-form inner minimum here,
    so the relaxation (Clarabel) gives the bound."""
    from physinv.certify import certify

    blk, ph2 = _solved(Settings())
    cert = certify(blk, phase2=(ph2.report.objective, ph2.a, ph2.c))
    assert cert.status == "certified" and cert.method == "lagrangian" and "relaxation" not in cert.details
    cubic = Settings(objective=Objective(force=1.0, force_power=3, activation=0.0))
    blk3, ph3 = _solved(cubic)
    assert lagrangian_bound(Relaxation(exact_program(blk3)), ph3.a, ph3.c) is None
    cert3 = certify(blk3, phase2=(ph3.report.objective, ph3.a, ph3.c))
    assert cert3.method == "relaxation" and cert3.lower_bound <= ph3.report.objective
