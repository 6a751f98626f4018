"""Phase II warm-started with Phase I's multipliers (``Phase2.warm_start``, ``WARM_START_OPTIONS``)."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.datasets import default_trial_path
from physinv.objective import Objective
from physinv.problem import Problem
from physinv.settings import Settings
from physinv.solver.phase2 import Phase2
from physinv.solver.prepare import prepare


@pytest.fixture(scope="module")
def walking_right_leg():
    """The embedded default trial's right leg (40 muscles, 114 samples; Σa², the default cost),
    its Phase I optimum and Phase II program."""
    settings = Settings()
    blk = prepare(Problem.load(default_trial_path()), settings).block("right")
    ph1 = blk.phase1().solve()
    return blk, ph1, Phase2(blk.transcription, blk.activation, scheme=settings.scheme, initial=settings.initial)


def _optimal_multipliers(ph2: Phase2, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """IPOPT's (lam_g, lam_x) at a Phase II optimum x (re-solved from it)."""
    sol = ph2._solver({})(x0=x, lbx=ph2.lbx, ubx=ph2.ubx, lbg=ph2.lbg, ubg=ph2.ubg)
    return np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel()


def test_phase1_multipliers_are_phase2s_with_ipopts_signs(walking_right_leg):
    """Mapped onto Phase II's rows, Phase I's multipliers are within ~10 % of the ones IPOPT reports
    at Phase II's optimum (measured 5–10 %), row group by row group; with the opposite sign (cvxpy's
    convention unconverted) or the dynamics rows unmapped they would be ~200 % off."""
    blk, ph1, ph2 = walking_right_leg
    assert ph1.multipliers is not None
    cold = ph2.solve(ph1.a, ph1.u, ph1.c)
    assert cold.report.success
    lam_g, lam_x = _optimal_multipliers(ph2, cold.x)
    _, mg, mx = ph2.warm_start(ph1.a, ph1.u, ph1.multipliers)
    K, J, N = ph2.tr.K, ph2.tr.J, ph2.tr.N
    groups = {"dynamics": slice(0, (K - 1) * J), "equilibrium": slice((K - 1) * J, (K - 1) * J + K * N)}
    for name, rows in groups.items():
        err = np.linalg.norm(mg[rows] - lam_g[rows]) / np.linalg.norm(lam_g[rows])
        assert err < 0.2, f"{name} multipliers {err:.2f} off"
    u = slice(K * J, 2 * K * J)  # the excitations' bound multipliers (the active bounds here)
    assert np.linalg.norm(mx[u] - lam_x[u]) / np.linalg.norm(lam_x[u]) < 0.2


def test_warm_start_saves_iterations_and_keeps_the_optimum(walking_right_leg):
    """From Phase I's multipliers Phase II needs fewer IPOPT iterations (measured 13–14 instead of
    18) and reaches the same optimum; without them (or with them negated) it does not."""
    blk, ph1, ph2 = walking_right_leg
    cold = ph2.solve(ph1.a, ph1.u, ph1.c)
    warm = ph2.solve(ph1.a, ph1.u, ph1.c, multipliers=ph1.multipliers)
    assert cold.report.success and warm.report.success
    assert warm.report.details["warm_start"] and not cold.report.details["warm_start"]
    assert warm.report.iterations <= cold.report.iterations - 3
    assert warm.report.objective == pytest.approx(cold.report.objective, rel=1e-8)
    flipped = {k: -v for k, v in ph1.multipliers.items()}
    wrong = ph2.solve(ph1.a, ph1.u, ph1.c, multipliers=flipped)
    assert wrong.report.iterations > warm.report.iterations


def test_warm_start_only_where_it_was_measured(walking_right_leg):
    """Metabolic costs, other schemes, EMG terms: the primal hot start as before (no warm start)."""
    blk, ph1, _ = walking_right_leg
    tr = blk.transcription
    assert not Phase2(tr, blk.activation, scheme="trapezoidal").warm_startable
    met = prepare(blk.problem, Settings(objective=Objective.preset("metabolic"))).blocks[0]
    assert not Phase2(met.transcription, met.activation).warm_startable
    ph2 = Phase2(tr, blk.activation)
    assert ph2.warm_start(ph1.a, ph1.u, {k: v for k, v in ph1.multipliers.items() if k != "initial"}) is None
    sol = ph2.solve(ph1.a, ph1.u, ph1.c, multipliers={"a": ph1.multipliers["a"]})  # not Phase II's layout
    assert sol.report.success and not sol.report.details["warm_start"]


def test_pipeline_warm_starts_phase2():
    """`solve` hands Phase I's multipliers to Phase II (its report says so)."""
    from physinv.solver.pipeline import solve

    p = Problem.load(default_trial_path())
    res = solve(p.time_slice(float(p.time[0]), float(p.time[40])), Settings(parallel=False))
    assert res.status == "optimal"
    assert all(b.phases["phase2"].details["warm_start"] for b in res.blocks)


def test_windowed_phase1_stitches_the_windows_multipliers(walking_right_leg):
    """A windowed Phase I (long blocks) hands Phase II the whole block's multipliers too, each sample's
    from the window that keeps it: within 2 % of the one-program Phase I's (measured ≤ 0.1 %), and
    Phase II warm-starts from them (13 instead of 18 iterations, measured)."""
    from physinv.solver.windows import WindowedPhase1

    blk, ph1, ph2 = walking_right_leg
    win = WindowedPhase1(blk.transcription, blk.identified()[0], window_samples=50, overlap=10).solve()
    assert win.report.details["windows"] == 3 and win.multipliers is not None
    for k in ("equilibrium", "u", "dynamics_u", "initial"):
        ref = ph1.multipliers[k]
        assert np.linalg.norm(win.multipliers[k] - ref) <= 0.02 * np.linalg.norm(ref), k
    cold = ph2.solve(win.a, win.u, win.c)
    warm = ph2.solve(win.a, win.u, win.c, multipliers=win.multipliers)
    assert warm.report.details["warm_start"] and warm.report.iterations <= cold.report.iterations - 3
    assert warm.report.objective == pytest.approx(cold.report.objective, rel=1e-8)


def test_no_warm_start_with_a_zero_excitation_floor(walking_right_leg):
    """With excitations allowed down to 0 Phase I's multipliers start Phase II worse (module
    docstring): the primal hot start then."""
    import dataclasses

    blk, ph1, _ = walking_right_leg
    p = blk.problem
    floor0 = dataclasses.replace(p, min_excitation=np.zeros_like(np.asarray(p.min_excitation, float)))
    b0 = prepare(floor0, Settings()).block("right")
    assert not Phase2(b0.transcription, b0.activation).warm_startable
    assert Phase2(blk.transcription, blk.activation).warm_startable


def test_implied_activation_bound_relaxed_only_with_a_zero_floor(walking_right_leg):
    """a ≥ 0 is implied by u ≥ 0 under backward Euler: with a zero excitation floor Phase II bounds
    a(k ≥ 1) at IMPLIED_ACTIVATION_FLOOR instead (fewer iterations, module docstring), and the
    solution still has a ≥ 0 (to IPOPT's tolerance) and meets the exact dynamics; a(0) and the
    demo's 0.01-floor legs keep a ≥ 0; metabolic costs keep it too."""
    import dataclasses

    from physinv.solver.phase2 import IMPLIED_ACTIVATION_FLOOR

    blk, ph1, ph2 = walking_right_leg
    K, J = blk.transcription.K, blk.transcription.J
    assert np.all(ph2.lbx[: K * J] == 0.0)
    p = blk.problem
    floor0 = dataclasses.replace(p, min_excitation=np.zeros_like(np.asarray(p.min_excitation, float)))
    b0 = prepare(floor0, Settings()).block("right")
    relaxed = Phase2(b0.transcription, b0.activation)
    assert np.all(relaxed.lbx[:J] == 0.0) and np.all(relaxed.lbx[J: K * J] == IMPLIED_ACTIVATION_FLOOR)
    p1 = b0.phase1().solve()
    sol = relaxed.solve(p1.a, p1.u, p1.c)
    assert sol.report.success and sol.a.min() > -1e-8 and sol.u.min() > -1e-8
    assert np.max(np.abs(relaxed.dynamics_residual(sol.a, sol.u))) < 1e-8
    met = prepare(floor0, Settings(objective=Objective.preset("metabolic"))).block("right")
    assert np.all(Phase2(met.transcription, met.activation).lbx[: K * J] == 0.0)
