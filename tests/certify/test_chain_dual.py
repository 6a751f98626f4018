"""The chain dual: exact transitions kept, and g(λ) below the global optimum for every λ."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.certify.certificate import certify
from physinv.certify.chain_dual import ChainDual
from physinv.certify.program import exact_program
from physinv.certify.relaxation import Relaxation
from physinv.experiments.synthetic import make_problem
from physinv.objective import Objective
from physinv.physiology import discretization
from physinv.settings import Settings
from physinv.solver.prepare import PreparedBlock
from tests.certify.toys import one_muscle, three_sample_grid_optimum, two_sample_optimum


@pytest.mark.parametrize("activation,scheme", [("he", "backward_euler"), ("degroote_fregly", "backward_euler"),
                                               ("he", "exact_zoh"), ("linear", "exact_zoh")])
def test_every_exact_step_is_a_kept_transition(activation, scheme):
    """100 000 random exact steps a(k−1) → a(k): the cell of a(k−1) is in the predecessor range of a(k)'s."""
    blk = one_muscle(3, [0.5, 0.5, 0.5], Settings(activation=activation, scheme=scheme))
    dual = ChainDual(Relaxation(exact_program(blk)))
    _, g, p_lo, p_hi = dual.groups[0]
    rng = np.random.default_rng(0)
    a0, u0 = rng.uniform(0, 1, 100_000) ** 2, rng.uniform(0.01, 1, 100_000)
    a1 = discretization.step(blk.activation, scheme, a0, u0, u0, blk.problem.sample_period)
    cell = lambda a: np.clip(np.searchsorted(g, a, side="right") - 1, 0, g.size - 2)  # noqa: E731
    p, q = cell(a0), cell(a1)
    assert np.all((p_lo[q] <= p) & (p <= p_hi[q]))


def test_dual_values_are_below_the_global_optimum_for_any_multipliers():
    """Two-sample He toy (global optimum by dense search): g(λ) ≤ f* at 50 random λ and at the ascent's best."""
    blk = one_muscle(2, [0.8, 0.0], Settings(activation="he"))
    f_star, _ = two_sample_optimum(blk)
    rx = Relaxation(exact_program(blk))
    dual = ChainDual(rx)
    rng = np.random.default_rng(1)
    for _ in range(50):
        assert dual.value(rng.normal(0, 30, 2))[0] <= f_star
    res = dual.maximize(rx.solve().equilibrium_dual, target=f_star, max_evaluations=100)
    assert res.lower_bound <= f_star and res.lower_bound >= res.history[0]


def test_dual_bound_below_the_grid_optimum_with_exact_zoh():
    blk = one_muscle(3, [0.7, 0.05, 0.3], Settings(activation="he", scheme="exact_zoh"))
    rx = Relaxation(exact_program(blk))
    lam = rx.solve().equilibrium_dual
    assert ChainDual(rx).maximize(lam, target=1e9, max_evaluations=30).lower_bound <= three_sample_grid_optimum(blk)


def test_periodic_dual_below_phase2_and_certificate_of_a_he_block():
    """A synthetic He block, periodic: the dual (with μ on a(0) = a(K−1)) is below Phase II's objective,
    ``certify`` in bound mode stops at the Lagrangian and in global mode keeps the best of relaxation,
    dual and branch-and-bound (measured: relaxation 3.2273,
    dual at the localized relaxation's multipliers 3.4281, Phase II 3.4396)."""
    problem = make_problem(8, 30, 2, 60.0, seed=4, reserves=50.0).problem
    blk = PreparedBlock.whole(problem, Settings(activation="he", initial="periodic", objective=Objective()))
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True)
    assert ph2.report.success
    f2 = ph2.report.objective
    rx = Relaxation(exact_program(blk))
    root = rx.solve(references=(ph2.a,))
    chain = ChainDual(rx)
    lam0, mu0 = chain.start(root)
    dual = chain.maximize(lam0, mu0=mu0, target=f2, max_evaluations=10)
    assert root.lower_bound <= f2 and dual.lower_bound <= f2
    cert = certify(blk, phase2=(f2, ph2.a, ph2.c))  # bound: the Lagrangian alone (cheap, every run's default)
    assert cert.status in ("certified", "bounded") and cert.method == "lagrangian" and cert.lower_bound <= f2
    assert "chain_dual" not in cert.details and "relaxation" not in cert.details
    full = certify(blk, phase2=(f2, ph2.a, ph2.c), mode="global", time_limit_s=5.0)  # tightens past it
    assert full.lower_bound >= max(root.lower_bound, cert.lower_bound) - 1e-12 and full.lower_bound <= f2
    assert full.details["chain_dual"]["lower_bound"] <= f2 and 0 <= full.certified_gap < 0.01


def test_certificate_of_a_nearly_convex_block_and_of_an_uncovered_cost():
    """DeGrooteFregly (default) block: certified within 1e-3 by the Lagrangian of the relaxation alone; MocoInverse's cost
    (excitations in the cost) is reported as not covered, with the reason."""
    problem = make_problem(8, 30, 2, 60.0, seed=4, reserves=50.0).problem
    blk = PreparedBlock.whole(problem, Settings())
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True, multipliers=ph1.multipliers)
    cert = certify(blk, phase2=(ph2.report.objective, ph2.a, ph2.c))
    assert cert.status == "certified" and cert.method == "lagrangian" and cert.certified_gap <= 1e-3
    moco = PreparedBlock.whole(problem, Settings(objective=Objective.mocoinverse()))
    out = certify(moco, phase2=(1.0, ph2.a, ph2.c))
    assert out.status == "not_covered" and "excitation" in out.message and np.isnan(out.lower_bound)


def test_the_dual_ceiling_lies_above_every_dual_bound_and_below_phase2():
    """He block: the Dantzig–Wolfe master's value (``ceiling``) is ≥ every g the subgradient ascent
    finds (weak duality for the convexified program) and ≤ Phase II's objective (its column is in)."""
    from physinv.certify.chain_dual import ceiling

    problem = make_problem(8, 30, 2, 60.0, seed=4, reserves=50.0).problem
    blk = PreparedBlock.whole(problem, Settings(activation="he"))
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True)
    f2 = ph2.report.objective
    rx = Relaxation(exact_program(blk))
    chain = ChainDual(rx)
    lam0, _ = chain.start(rx.solve(references=(ph2.a,)))
    top = ceiling(chain, lam0, ph2.a, iterations=15)
    climbed = chain.maximize(lam0, target=f2, max_evaluations=30)
    assert top.lower <= top.upper <= f2 * (1 + 1e-7)
    assert climbed.lower_bound <= top.upper + 1e-7 * abs(top.upper)
    assert all(u2 <= u1 for (_, u1), (_, u2) in zip(top.history, top.history[1:]))  # the ceiling only falls


def test_global_reports_a_better_point_only_when_it_is_lower_by_more_than_rounding():
    """A Phase II from another start that ends at the same optimum (within IPOPT's tolerance) is not a
    better point; one lower by more than ``BETTER`` is, and the console line says so."""
    from physinv.certify.certificate import BETTER
    from physinv.result import certificate_line

    problem = make_problem(8, 30, 2, 60.0, seed=4, reserves=50.0).problem
    blk = PreparedBlock.whole(problem, Settings(activation="he", initial="periodic", objective=Objective()))
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True)
    f2 = ph2.report.objective
    for factor, better in ((1 - 0.1 * BETTER, False), (1 - 1e-3, True)):
        cert = certify(blk, phase2=(f2, ph2.a, ph2.c), mode="global", time_limit_s=2.0,
                       upper=lambda traj, c, v=f2 * factor: (v, ph2.a, ph2.c))
        assert (cert.upper_bound < f2) == better, (factor, cert.upper_bound, f2)
        assert ("found a better point" in certificate_line("all", cert.to_dict())) == better
