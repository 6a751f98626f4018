"""Correctness of Phase I, Phase II and the classical inverse on synthetic problems."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.experiments.synthetic import make_problem
from physinv.objective import Objective
from physinv.physiology import discretization
from physinv.physiology.activation import HeActivation, LinearActivation
from physinv.settings import Settings
from physinv.solver.blocks import decompose
from physinv.solver.classical import solve_classical
from physinv.solver.phase1 import Phase1
from physinv.solver.phase2 import Phase2
from physinv.solver.pipeline import solve
from physinv.solver.prepare import PreparedBlock, prepare


#: Σ(F/Fmax)², the objective these tests were written for (the default is Σa² since docs/knee_loads.md)
HE = Settings(objective=Objective.preset("stress2"), activation="he", phases=("phase1", "phase2", "classical"),
              parallel=False)


@pytest.fixture(scope="module")
def redundant():
    return make_problem(12, 65, 4, 60.0, seed=3)


@pytest.fixture(scope="module")
def redundant_result(redundant):
    return solve(redundant.problem, HE)


def test_phase2_meets_dynamics_equilibrium_and_bounds(redundant, redundant_result):
    r = redundant_result
    assert r.status == "optimal"
    p = redundant.problem
    model = HeActivation(p.activation_time_constant, p.deactivation_time_constant)
    dyn = discretization.residual(model, HE.scheme, r.activation[:-1], r.activation[1:],
                                  r.excitation[:-1], r.excitation[1:], p.sample_period)
    assert np.max(np.abs(dyn)) < 1e-6
    assert np.max(np.abs(r.equilibrium_residual)) < 1e-6  # N·m
    assert np.all(r.excitation >= -1e-9) and np.all(r.excitation <= 1 + 1e-9)
    assert np.all(r.activation >= -1e-9) and np.all(r.activation <= 1 + 1e-9)
    # steady initial condition a(t0) = u(t0)
    np.testing.assert_allclose(r.activation[0], r.excitation[0], atol=1e-7)
    b = r.blocks[0]
    assert b.max_dynamics_residual < 1e-6 and b.max_equilibrium_residual < 1e-6


def test_objective_terms_agree_between_solvers_and_numpy(redundant_result):
    b = redundant_result.blocks[0]
    for phase in ("phase1", "phase2", "classical"):
        rep = b.phases[phase]
        assert rep.success
        assert sum(rep.details["terms"].values()) == pytest.approx(rep.objective, rel=1e-6)


def test_classical_is_a_relaxation(redundant_result):
    b = redundant_result.blocks[0]
    # No dynamics: the static optimum can only be lower than both physiological programs.
    assert b.phases["classical"].objective <= b.phases["phase1"].objective + 1e-9
    assert b.phases["classical"].objective <= b.phases["phase2"].objective + 1e-9


def test_classical_equals_separate_per_sample_solves(redundant):
    """The batched program equals K independent per-frame QPs written out here with cvxpy."""
    import cvxpy as cp

    p = redundant.problem
    tr = PreparedBlock.whole(p, HE).transcription
    together = solve_classical(tr)
    assert together.report.status == "optimal"
    C = np.asarray(p.muscles.max_isometric_force)
    v, w = tr.contraction.offset, tr.contraction.slope
    a_sep = np.empty((p.n_samples, p.n_muscles))
    f_sep = 0.0
    for k in range(p.n_samples):
        a = cp.Variable(p.n_muscles)
        F = v[k] + cp.multiply(w[k], a)
        cons = [p.moment_arms[k] @ F == p.joint_moments[k], a >= p.min_excitation, a <= p.max_excitation]
        f_sep += cp.Problem(cp.Minimize(cp.sum_squares(cp.multiply(1 / C, F))), cons).solve(solver=cp.CLARABEL)
        a_sep[k] = a.value
    assert together.report.objective == pytest.approx(f_sep, rel=1e-7)
    # Same optimum up to the interior-point tolerance (frames with near-degenerate muscles differ ~1e-5).
    np.testing.assert_allclose(together.a.reshape(p.n_samples, -1), a_sep, atol=1e-4)


@pytest.mark.parametrize("activation", ["linear", "degroote_fregly", "he"])
def test_square_case_recovers_the_generating_solution(activation):
    """J = N: forces and activations are unique, and so are the excitations whenever the
    activation rate is monotone in u (linear, DeGrooteFregly). He's rate is not (deactivation is
    fastest at intermediate u, METHOD §5), so two excitations give the same step: there the test
    asks only that Phase II's excitations reproduce the generating activations exactly."""
    from physinv.physiology.activation import DeGrooteFreglyActivation

    model = {"he": HeActivation(0.011, 0.068), "linear": LinearActivation(0.03),
             "degroote_fregly": DeGrooteFreglyActivation(0.015, 0.060, 0.1)}[activation]
    sp = make_problem(n_dofs=4, n_samples=61, sample_rate=60.0, square=True, activation_model=model, seed=5)
    r = solve(sp.problem, Settings(activation=activation, parallel=False))
    assert r.status == "optimal"
    np.testing.assert_allclose(r.force, sp.truth.force, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(r.activation, sp.truth.activation, atol=1e-6)
    if activation == "he":
        a_sim = discretization.simulate(model, np.clip(r.excitation, 0, 1), sp.problem.sample_period,
                                        a0=r.activation[0])
        np.testing.assert_allclose(a_sim, sp.truth.activation, atol=1e-6)
        return
    np.testing.assert_allclose(r.excitation, sp.truth.excitation, atol=1e-5)
    if activation == "linear":
        # The identified model of linear dynamics is exact, so Phase I recovers everything too.
        # (For nonlinear dynamics the pinned activations can ask the linear model for excitations
        # outside [0, 1]: that Phase I is infeasible and the elastic hot start is used.)
        np.testing.assert_allclose(r.phase1["activation"], sp.truth.activation, atol=1e-6)
        np.testing.assert_allclose(r.phase1["excitation"], sp.truth.excitation, atol=1e-5)


def test_infeasible_moments_without_reserves_are_reported():
    sp = make_problem(8, 40, 4, 60.0, seed=2)
    p = sp.problem
    tau = np.array(p.joint_moments)
    tau[10:13, 1] = 1e5  # no muscle can produce 100 kN·m
    bad = p.replace(joint_moments=tau)
    r = solve(bad, Settings(activation="he", parallel=False))
    assert r.status == "infeasible"
    blk = r.blocks[0]
    assert blk.phases["phase1"].status == "infeasible"
    assert "dof1" in blk.infeasible
    times = blk.infeasible["dof1"]
    assert set(np.round(p.time[10:13], 6)) <= set(np.round(times, 6))
    assert not np.isfinite(r.objective)


def test_reserves_make_infeasible_moments_feasible():
    sp = make_problem(8, 40, 4, 60.0, seed=2)
    p = sp.problem
    tau = np.array(p.joint_moments)
    tau[10:13, 1] += 500.0
    r = solve(p.replace(joint_moments=tau), Settings(activation="he", reserves=1.0, parallel=False))
    assert r.status == "optimal"
    assert r.blocks[0].max_reserve > 1.0
    assert np.max(np.abs(r.equilibrium_residual)) < 1e-6


def test_invalid_ipopt_option_is_refused_when_phase2_is_built(redundant):
    blk = PreparedBlock.whole(redundant.problem, HE)
    with pytest.raises(PhysinvInputError, match="linear_solver"):
        Phase2(blk.transcription, blk.activation, ipopt_options={"linear_solver": "no_such_solver"})
    with pytest.raises(PhysinvInputError, match="tol_typo"):
        prepare(redundant.problem, HE.replace(ipopt_options={"tol_typo": 1e-6}))


def test_hot_start_options_yield_to_user_ipopt_options(redundant, monkeypatch):
    """The hot start's IPOPT options (and the effort-cost shortcuts) never override the user's."""
    blk = PreparedBlock.whole(redundant.problem, HE)
    ph1 = blk.phase1().solve()
    seen = []
    for user in ({}, {"mu_init": 0.1, "constr_mult_init_max": 1000.0}):
        ph2 = Phase2(blk.transcription, blk.activation, ipopt_options=user)
        real = ph2._solver
        monkeypatch.setattr(ph2, "_solver", lambda extra, real=real: seen.append(extra) or real(extra))
        sol = ph2.solve(ph1.a, ph1.u, ph1.c, hot=True)
        assert sol.report.success
        assert ph2.ipopt_options["min_refinement_steps"] == 0  # an effort cost
    assert seen[0] == {"mu_init": 1e-3, "constr_mult_init_max": 0}
    assert seen[1] == {}  # the user's mu_init and multiplier estimate apply


def test_effort_mumps_setup_changes_no_optimum(redundant):
    """Phase II factors without MUMPS' matching and scaling, AMD-ordered (MUMPS_OPTIONS):
    the same iterations and optimum as with IPOPT's own MUMPS setup (matching, automatic ordering
    and scaling)."""
    blk = PreparedBlock.whole(redundant.problem, HE)
    ph1 = blk.phase1().solve()
    new = Phase2(blk.transcription, blk.activation)
    assert {k: new.ipopt_options[k] for k in ("mumps_permuting_scaling", "mumps_pivot_order", "mumps_scaling")} \
        == {"mumps_permuting_scaling": 0, "mumps_pivot_order": 0, "mumps_scaling": 0}
    ipopts = Phase2(blk.transcription, blk.activation,
                    ipopt_options={"mumps_permuting_scaling": 7, "mumps_pivot_order": 7, "mumps_scaling": 77})
    a, b = (ph.solve(ph1.a, ph1.u, ph1.c) for ph in (new, ipopts))
    assert a.report.success and b.report.success
    assert a.report.iterations == b.report.iterations
    assert a.report.objective == pytest.approx(b.report.objective, rel=1e-12)
    assert np.max(np.abs(a.x - b.x)) < 1e-8


def test_solver_exception_becomes_error_status(redundant, monkeypatch):
    blk = PreparedBlock.whole(redundant.problem, HE)
    ph2 = blk.phase2()
    ph1 = blk.phase1().solve()

    def crash(extra):
        raise RuntimeError("simulated solver crash")
    monkeypatch.setattr(ph2, "_solver", crash)
    sol = ph2.solve(ph1.a, ph1.u, ph1.c)
    assert sol.report.status == "error"
    assert sol.report.solver_status
    assert not np.isfinite(sol.report.objective)


def test_phase1_reuses_compiled_program_for_new_moments(redundant):
    blk = PreparedBlock.whole(redundant.problem, HE)
    tr, lin = blk.transcription, blk.identified()[0]
    ph1 = Phase1(tr, lin)
    s1 = ph1.solve()
    s2 = ph1.solve(joint_moments=np.asarray(redundant.problem.joint_moments) * 0.8)
    assert s1.report.success and s2.report.success
    assert s2.report.objective < s1.report.objective
    fresh = Phase1(tr, lin).solve()
    assert fresh.report.objective == pytest.approx(s1.report.objective, rel=1e-6)


def test_cubic_and_excitation_objectives_solve(redundant):
    for obj in (Objective(force_power=3), Objective(force=0.0, excitation=1.0), Objective.mocoinverse()):
        r = solve(redundant.problem, Settings(activation="he", objective=obj, parallel=False))
        assert r.status in ("optimal", "acceptable"), obj
        assert np.max(np.abs(r.equilibrium_residual)) < 1e-6


def test_blocks_solved_in_parallel_equal_serial():
    a = make_problem(10, 40, 3, 60.0, seed=7)
    b = make_problem(10, 40, 3, 60.0, seed=8)
    # two independent legs in one problem
    from tests.core.helpers import stack_problems

    p = stack_problems(a.problem, b.problem)
    blocks, only = decompose(p)
    assert len(blocks) == 2 and only.dof_index.size == 0
    serial = solve(p, Settings(activation="he", parallel=False))
    par = solve(p, Settings(activation="he", parallel=True))
    np.testing.assert_allclose(serial.activation, par.activation, atol=1e-9)
    assert serial.objective == pytest.approx(par.objective, rel=1e-12)
    assert serial.objective == pytest.approx(
        solve(a.problem, Settings(activation="he")).objective + solve(b.problem, Settings(activation="he")).objective,
        rel=1e-9)


@pytest.mark.slow
def test_exact_compliant_contraction_in_phase2():
    """Compliant plantarflexors on the real walking trial: Phase II with the implicit
    normalized-tendon-force model satisfies it, equilibrium and dynamics to tight tolerances."""
    import dataclasses

    from physinv.problem import Problem
    from tests.conftest import shared_path

    p = Problem.load(shared_path("reference", "export", "3dwalking_dt0.01", "bundle.npz"))
    right = decompose(p)[0][0].problem
    flags = np.array(right.muscles.ignore_tendon_compliance)
    for j, name in enumerate(right.muscle_names):
        if name.startswith(("soleus", "gasmed", "gaslat")):
            flags[j] = False
    right = right.replace(muscles=dataclasses.replace(right.muscles, ignore_tendon_compliance=flags))
    r = solve(right, Settings(contraction="exact", parallel=False))
    assert r.status == "optimal"
    b = r.blocks[0]
    assert b.phases["phase2"].details["contraction"] == "exact"
    assert b.max_dynamics_residual < 1e-6 and b.max_equilibrium_residual < 1e-6
    affine = solve(right, Settings(contraction="affine", parallel=False))
    j = right.muscle_index("soleus_r")
    # the exact and linearized compliant models give close but different soleus forces
    assert 0 < np.max(np.abs(r.force[:, j] - affine.force[:, j])) < 0.5 * np.max(affine.force[:, j])


def test_default_scheme_gives_unique_smooth_excitations():
    """Why backward Euler is the default: with a force cost, trapezoidal dynamics leave a
    zig-zag excitation pattern almost free and the optimizer uses it."""
    from physinv.experiments.random_starts import nervousness

    sp = make_problem(12, 65, 4, 60.0, seed=3)
    K, J = sp.truth.excitation.shape
    truth = nervousness(sp.truth.excitation, K, J)
    be = solve(sp.problem, Settings(parallel=False))
    trap = solve(sp.problem, Settings(scheme="trapezoidal", parallel=False))
    assert be.settings["scheme"] == "backward_euler"
    assert nervousness(be.excitation, K, J) < 2 * truth
    assert nervousness(trap.excitation, K, J) > 5 * nervousness(be.excitation, K, J)
