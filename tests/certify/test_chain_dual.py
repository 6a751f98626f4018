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
    _, g, p_lo, p_hi, _ = dual.groups[0]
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
    res = dual.maximize(rx.solve().equilibrium_dual, max_evaluations=100)
    assert res.lower_bound <= f_star and res.lower_bound >= res.history[0]


def test_dual_bound_below_the_grid_optimum_with_exact_zoh():
    blk = one_muscle(3, [0.7, 0.05, 0.3], Settings(activation="he", scheme="exact_zoh"))
    rx = Relaxation(exact_program(blk))
    lam = rx.solve().equilibrium_dual
    assert ChainDual(rx).maximize(lam, max_evaluations=30).lower_bound <= three_sample_grid_optimum(blk)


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
    dual = chain.maximize(lam0, mu0=mu0, max_evaluations=10)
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


def test_the_bundle_climbs_and_finer_cells_raise_the_bound_below_phase2():
    """He block: the bundle's bound is ≥ its start and ≤ Phase II's objective; on cells split to
    1e-4 (the same valid rate bounds) it is higher still and still ≤ Phase II's; the compiled DP
    gives the same value as the sliding minimum written out in numpy on a 3-sample toy."""
    problem = make_problem(8, 30, 2, 60.0, seed=4, reserves=50.0).problem
    blk = PreparedBlock.whole(problem, Settings(activation="he", objective=Objective()))
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True)
    f2 = ph2.report.objective
    rx = Relaxation(exact_program(blk))
    chain = ChainDual(rx)
    lam0, _ = chain.start(rx.solve(references=(ph2.a,)))
    coarse = chain.maximize(lam0, max_evaluations=60)
    fine = ChainDual(rx, width=1e-4).maximize(coarse.lam, max_evaluations=30)
    assert coarse.history[0] <= coarse.lower_bound <= f2 and coarse.lower_bound == max(coarse.history)
    assert coarse.lower_bound < fine.lower_bound <= f2
    assert chain.groups[0][1].size < ChainDual(rx, width=1e-4).groups[0][1].size


def test_compiled_chain_matches_a_brute_force_dp():
    """``_chain_dp`` against the DP written with explicit minima over each predecessor range."""
    from physinv.certify.chain_dual import _chain_dp

    rng = np.random.default_rng(3)
    K, m, n = 5, 3, 40
    g = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, n - 1)]))
    p_lo = np.sort(rng.integers(0, n, n)).astype(np.int64)
    p_hi = np.maximum.accumulate(np.minimum(p_lo + rng.integers(-2, 12, n), n - 1)).astype(np.int64)
    P, Q, R = rng.uniform(0, 2, (K, m)), rng.normal(0, 1, (K, m)), rng.normal(0, 1, (K, m))
    first, last = np.where(rng.uniform(size=(m, n)) < 0.2, np.inf, 0.0), rng.normal(0, 1, m)
    val, traj = _chain_dp(P, Q, R, g, p_lo, p_hi, first, last)
    for j in range(m):
        def cost(k, q):
            qq = Q[k, j] + (last[j] if k == K - 1 else 0.0)
            a = np.clip(-qq / (2 * P[k, j]), g[q], g[q + 1])
            return P[k, j] * a * a + qq * a + R[k, j]
        V = np.array([cost(0, q) + first[j, q] for q in range(n)])
        for k in range(1, K):
            V = np.array([cost(k, q) + (V[p_lo[q]:p_hi[q] + 1].min() if p_hi[q] >= p_lo[q] else np.inf)
                          for q in range(n)])
        assert val[j] == pytest.approx(V.min(), rel=1e-12, abs=1e-12)
        x = traj[:, j]
        total = sum(P[k, j] * x[k] ** 2 + (Q[k, j] + (last[j] if k == K - 1 else 0)) * x[k] + R[k, j] for k in range(K))
        assert total == pytest.approx(val[j], rel=1e-9, abs=1e-9)  # the trajectory costs what the DP says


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
