"""The activation variants with a calcium state (Audu, Hatze, Hatze's two controls), H2 and the contraction
curve variants solve through prepare -> Phase I -> Phase II (physinv.solver.excitation_state,
physinv.physiology.curve_variants)."""
from __future__ import annotations

import numpy as np
import pytest

from physinv import solve
from physinv.errors import PhysinvDataWarning, PhysinvInputError
from physinv.experiments.synthetic import make_problem
from physinv.objective import Objective
from physinv.settings import Settings
from physinv.solver.excitation_state import ExcitationState
from physinv.solver.prepare import prepare

CALCIUM = (1 / 11.25, 1 / 11.25)  # s: Audu's b3 = Hatze's m = 11.25 1/s


@pytest.fixture(scope="module")
def small():
    return make_problem(6, 30, 2, 60.0, seed=1, peak_excitation=0.5).problem


@pytest.mark.parametrize("activation, curves", [
    ("h2", "degroote_fregly"), ("audu", "degroote_fregly"), ("hatze", "degroote_fregly"),
    ("hatze2", "degroote_fregly"), ("degroote_fregly", "audu"), ("degroote_fregly", "hatze"), ("audu", "audu"),
])
def test_each_variant_solves_a_small_problem(small, activation, curves):
    tc = CALCIUM if activation in ("audu", "hatze", "hatze2") else None
    # Hatze's two controls under a cost on activations only have no unique split into recruitment and
    # rate (test below): the excitation (= rate) cost makes them unique
    objective = Objective.preset("excitation" if activation == "hatze2" else "activation")
    result = solve(small, Settings(activation=activation, curves=curves, time_constants=tc, objective=objective))
    assert result.status.value == "optimal", result.blocks[0].phases
    blk = result.blocks[0]
    assert blk.max_equilibrium_residual < 1e-6 and blk.max_dynamics_residual < 1e-6
    assert np.all((result.excitation >= -1e-9) & (result.excitation <= 1 + 1e-9))
    if activation in ("audu", "hatze", "hatze2"):  # the activation is the map's: never below q0 = f1(0)
        assert result.activation.min() > 0.005 - 1e-7


def test_output_map_phase2_carries_the_state_and_its_map(small):
    settings = Settings(activation="hatze2", time_constants=CALCIUM, objective=Objective.preset("excitation"))
    blk = prepare(small, settings).blocks[0]
    ph2 = blk.phase2()
    assert {"g", "r"} <= set(ph2.layout.names) and ph2.excitation_state.two_controls
    K, J = blk.problem.n_samples, blk.problem.n_muscles
    ph1 = blk.phase1().solve()
    # Phase I's excitation variable is the steady activation, bounded by the map's range at each l~
    lo, hi = blk.excitation_state.steady_bounds()
    assert lo.shape == (K * J,) and np.all(hi > lo) and np.ptp(hi) > 0  # Hatze's upper bound moves with l~
    assert ph1.report.success and "steady_activation_range" in ph1.report.details
    sol = ph2.solve(ph1.a, ph1.u, ph1.c)
    assert sol.report.success
    res = ph2.dynamics_residual(sol.a, sol.u, sol.x)
    assert res.shape == (2 * K - 1, J) and np.abs(res).max() < 1e-7
    g, r = sol["g"].reshape(K, J), sol["r"].reshape(K, J)
    state = blk.excitation_state
    q = state.model.active_state(g, state.rel_length)
    assert np.allclose(sol.a.reshape(K, J), state.model.q0 + r * (q - state.model.q0), atol=1e-7)
    # minimum rate (Σu², u = the stimulation rate) recruits every motor unit of an active muscle at
    # most samples; partial recruitment lets the calcium build up ahead of a rising force (or decay
    # behind a falling one) at a lower peak rate
    active = sol.a.reshape(K, J) > 0.05
    assert active.sum() > 5 and np.median(r[active]) > 0.99


def test_two_controls_under_an_activation_cost_have_no_unique_split(small):
    """Σa² sees only a = q0 + r (q(gamma) - q0): the objective is optimal, the split is not unique
    (IPOPT stops at its acceptable level, or at optimal on another split)."""
    with pytest.warns(PhysinvDataWarning, match="does not determine how the two share"):  # and says what to do
        result = solve(small, Settings(activation="hatze2", time_constants=CALCIUM))
    assert result.status.success
    hatze = solve(small, Settings(activation="hatze", time_constants=CALCIUM))
    assert result.objective <= hatze.objective * (1 + 1e-6)  # the second control can only help


def test_state_of_activation_inverts_the_map():
    p = make_problem(4, 10, 2, 60.0, seed=2).problem
    from physinv.physiology.activation import HeActivation
    from physinv.physiology.audu import AuduActivation
    from physinv.physiology.hatze import HatzeActivation

    for model in (AuduActivation(), HatzeActivation()):
        st = ExcitationState.of(model, p)
        g = np.random.default_rng(0).uniform(0.05, 0.95, (p.n_samples, p.n_muscles))
        a = np.asarray(model.response(g, g, st.rel_length))
        assert np.allclose(st.state_of_activation(a), g, atol=1e-9)
    assert ExcitationState.of(HeActivation(), p) is None  # its state is the activation


@pytest.mark.parametrize("activation, curves", [("degroote_fregly", "audu"), ("degroote_fregly", "hatze"),
                                                ("audu", "audu"), ("hatze", "hatze")])
def test_curve_families_solve_with_compliant_tendons(small, activation, curves):
    """Audu's and Hatze's fiber curves and exponential series element in the exact contraction of Phase I's
    tendon identification, Phase II and the outputs (the tendon states lie on the family's tendon curve)."""
    from dataclasses import replace

    from physinv.physiology.curve_variants import tendon_force_length

    compliant = small.replace(muscles=replace(small.muscles, ignore_tendon_compliance=np.zeros(6, bool)))
    tc = CALCIUM if activation in ("audu", "hatze") else None
    settings = Settings(activation=activation, curves=curves, time_constants=tc, tendon_compliance="all")
    result = solve(compliant, settings)
    assert result.status.value == "optimal", result.blocks[0].phases
    blk = prepare(compliant, settings).blocks[0]
    assert blk.transcription.curves == curves and blk.tendon.rms_model.max() < 0.05
    ph2 = blk.phase2()
    ph1 = blk.phase1().solve()
    sol = ph2.solve(ph1.a, ph1.u, ph1.c, ft0=ph1["ft"])
    assert sol.report.success and np.abs(ph2.contraction_residual(sol.x)).max() < 1e-7
    st = result.tendon_states
    eps = np.asarray(compliant.muscles.tendon_strain_at_one_norm_force)
    assert np.allclose(tendon_force_length(curves, 1 + st["tendon_strain"], eps), st["normalized_tendon_force"],
                       atol=1e-9)
    dgf = solve(compliant, Settings(activation=activation, time_constants=tc, tendon_compliance="all"))
    assert abs(result.objective - dgf.objective) > 1e-3 * dgf.objective  # another muscle model, another optimum


@pytest.mark.slow
@pytest.mark.parametrize("activation", ["audu", "hatze"])
def test_wiener_and_hatze_inverse_recover_their_self_consistency_truth(activation):
    """A forward problem with physinv's objective and the calcium model (physinv.experiments.ground_truth
    .self_consistency): the inverse gives its forces and activations back to solver tolerance. The
    stimulation is less determined: u(k+1) = g(k+1) + (g(k+1) - g(k))/(ts b3) multiplies the state's
    error by ~10 (measured: u 2e-3 relative at IPOPT tol 1e-8, 2e-4 at 1e-10)."""
    pytest.importorskip("casadi")
    from physinv.experiments.ground_truth import leg, self_consistency
    from physinv.experiments.ground_truth.common import errors

    if not (leg.shared_root() / leg.GAIT_BUNDLE).exists():
        pytest.skip("../shared (the gait10dof bundle the leg's paths are fitted to) is absent")
    truth = self_consistency.generate(duration_s=0.3, activation=activation)
    assert truth.info["status"] == "Solve_Succeeded"
    result = solve(truth.problem, Settings(activation=activation))
    err = errors(truth, result.excitation, result.activation, result.force)
    assert err["F_max_rel_err"] <= 1e-4 and np.abs(result.activation - truth.activation).max() <= 1e-4
    assert err["u_max_rel_err"] <= 2e-2
    assert result.objective == pytest.approx(truth.info["objective"], rel=1e-5)


def test_calcium_models_take_their_own_rate_not_the_problems_activation_time_constants(small):
    blk = prepare(small, Settings(activation="audu")).blocks[0]
    assert np.allclose(blk.time_constants()[0], 1 / 11.25) and np.allclose(blk.activation.b3, 11.25)
    blk = prepare(small, Settings(activation="hatze", time_constants=(0.05, 0.05))).blocks[0]
    assert np.allclose(blk.activation.m, 20.0)  # given: 1/tau_act
    blk = prepare(small, Settings(activation="h2")).blocks[0]
    assert np.allclose(blk.time_constants()[0], small.activation_time_constant[0])


def test_two_controls_with_a_rate_cost_solve_without_the_undetermined_split_warning(small):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", PhysinvDataWarning)
        prepare(small, Settings(activation="hatze2", time_constants=CALCIUM, objective=Objective.preset("excitation")))
        prepare(small, Settings(activation="hatze", time_constants=CALCIUM))  # one control: nothing to split


def test_length_dependent_state_with_a_compliant_tendon_shorter_than_its_slack_length(small):
    """A compliant musculotendon may be shorter than its tendon slack length (a slack tendon: no force),
    where the rigid-tendon fiber length the output-map models take is undefined: there the length is
    floored (the rigid model refused it: the running trial's semimembranosus); elsewhere it is the rigid one."""
    from dataclasses import replace

    from physinv.solver.excitation_state import rel_fiber_length

    lmt = np.array(small.lmt, float)
    lts = np.asarray(small.muscles.tendon_slack_length)
    lmt[3:6, 0] = 0.98 * lts[0]
    flags = np.ones(6, bool)
    flags[0] = False  # muscle 0 compliant
    short = small.replace(lmt=lmt, muscles=replace(small.muscles, ignore_tendon_compliance=flags))
    rel = rel_fiber_length(short)
    assert np.all(np.isfinite(rel)) and np.all(rel > 0)
    keep = np.ones(lmt.shape, bool)
    keep[3:6, 0] = False
    np.testing.assert_array_equal(rel[keep], rel_fiber_length(small)[keep])
    result = solve(short, Settings(activation="hatze", time_constants=CALCIUM, tendon_compliance=None))
    assert result.status.success
