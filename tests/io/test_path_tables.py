"""Look-up tables of path lengths and moment arms (physinv.io.opensim.path_tables, the ``path_tables``
import option) on an analytic two-coordinate path: the interpolation error stays inside the
multilinear bound h²/8 Σ_i max|∂²f/∂q_i²| at 5° and 10°, a path linear in each coordinate is exact,
and the lengthening speed is −Σ r q̇ of the interpolated moment arms."""
from __future__ import annotations

import math

import numpy as np
import pytest

from physinv.io.opensim.path_tables import SUGGESTED_STEPS_DEG, interpolate, lattice, plan_cost, table_plan, tabulated

# muscle 0 spans coordinate 0 (a one-joint muscle), muscle 1 spans coordinates 0 and 1 (two-joint)
A0, A1, W = 0.05, 0.03, 1.3  # m, m, 1/rad


def lengths(P: np.ndarray) -> np.ndarray:
    """[P, 2] lengths (m) of the analytic path at poses P [P, 3] (coordinate 2 spanned by none)."""
    q0, q1 = P[:, 0], P[:, 1]
    return np.stack([0.3 + A0 * np.sin(W * q0), 0.4 + A1 * np.cos(q0) * np.sin(W * q1) + 0.01 * q1], axis=1)


def moment_arms(P: np.ndarray) -> np.ndarray:
    """[P, 2, 3] moment arms r = −∂L/∂q (m)."""
    q0, q1 = P[:, 0], P[:, 1]
    R = np.zeros((P.shape[0], 2, 3))
    R[:, 0, 0] = -A0 * W * np.cos(W * q0)
    R[:, 1, 0] = A1 * np.sin(q0) * np.sin(W * q1)
    R[:, 1, 1] = -(A1 * W * np.cos(q0) * np.cos(W * q1) + 0.01)
    return R


def evaluate(P: np.ndarray, muscles: list[int]) -> tuple[np.ndarray, np.ndarray]:
    return lengths(P), moment_arms(P)


@pytest.fixture(scope="module")
def trial() -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, 301)
    Q = np.stack([0.9 * np.sin(2 * np.pi * t), -0.4 + 0.7 * np.cos(2 * np.pi * t + 0.3), 0.1 * t], axis=1)
    return Q, np.gradient(Q, t, axis=0)


@pytest.mark.parametrize("step_deg", [5.0, 10.0])
def test_table_error_within_the_multilinear_bound(trial, step_deg):
    Q, QD = trial
    h = math.radians(step_deg)
    L, V, R, rec = tabulated(evaluate, Q, QD, [[0], [0, 1]], [0, 1, 2], h)
    # h²/8 Σ_i max|∂²f/∂q_i²| with the second derivatives' maxima of the analytic path
    bound_L = h ** 2 / 8 * np.array([A0 * W ** 2, A1 + A1 * W ** 2])
    err_L = np.abs(L - lengths(Q)).max(axis=0)
    assert np.all(err_L <= bound_L), (err_L, bound_L)
    assert err_L.max() > 1e-3 * bound_L.max()  # an interpolation, not the exact path
    # the moment arms' second derivatives: r0 = −A0 W cos(W q0) → A0 W³; r1 of both coordinates
    bound_R0 = h ** 2 / 8 * A0 * W ** 3
    assert np.abs(R[:, 0, 0] - moment_arms(Q)[:, 0, 0]).max() <= bound_R0
    assert np.all(R[:, 0, 1:] == 0.0) and np.all(R[:, 1, 2] == 0.0)  # coordinates a muscle does not span
    np.testing.assert_allclose(V, -np.einsum("tmj,tj->tm", R, QD), rtol=0, atol=1e-15)
    # the record: one table per spanned set, nodes on the lattice k·h covering the trial
    assert rec["step"] == h and [t["coordinates"] for t in rec["tables"]] == [[0], [0, 1]]
    assert rec["bytes"] == 8 * sum(int(np.prod(t["nodes"])) * t["muscles"] * (1 + len(t["coordinates"]))
                                   for t in rec["tables"])


def test_coarser_table_is_less_accurate(trial):
    Q, QD = trial
    err = [np.abs(tabulated(evaluate, Q, QD, [[0], [0, 1]], [0, 1, 2], math.radians(s))[0] - lengths(Q)).max()
           for s in (5.0, 10.0)]
    assert err[0] < err[1]


def test_multilinear_function_is_interpolated_exactly():
    axes = [lattice(np.array([-0.3, 0.8]), 0.1), lattice(np.array([0.0, 0.5]), 0.2)]
    g0, g1 = np.meshgrid(*axes, indexing="ij")
    f = lambda x, y: 1.0 + 2.0 * x - 3.0 * y + 0.5 * x * y  # noqa: E731  (bilinear)
    X = np.random.default_rng(0).uniform([-0.3, 0.0], [0.8, 0.5], size=(200, 2))
    np.testing.assert_allclose(interpolate(axes, f(g0, g1), X), f(X[:, 0], X[:, 1]), rtol=0, atol=1e-12)


def test_lattice_covers_the_range_on_multiples_of_the_step():
    ax = lattice(np.array([0.23, -0.41, 0.05]), 0.1)
    assert ax[0] <= -0.41 and ax[-1] >= 0.23
    np.testing.assert_allclose(ax / 0.1, np.round(ax / 0.1), atol=1e-12)
    assert lattice(np.array([0.3, 0.3]), 0.1).size >= 2


def test_tables_over_budget_are_refused_before_any_evaluation_naming_muscles_coordinates_and_a_step(trial):
    Q, QD = trial
    calls = []

    def counted(P, muscles):
        calls.append(P.shape[0])
        return evaluate(P, muscles)

    with pytest.raises(ValueError) as err:
        tabulated(counted, Q, QD, [[0], [0, 1]], [0, 1, 2], math.radians(1.0), budget=500, per_coordinate=True,
                  coordinate_names=["hip", "knee", "ankle"], muscle_names=["glmax", "recfem"])
    msg = str(err.value)
    assert not calls  # refused before evaluating a single pose
    assert "recfem" in msg and "hip" in msg and "knee" in msg and "more than 500" in msg
    fits = float(msg.rsplit("--path-tables ", 1)[1].split()[0])
    # the suggested step really fits the budget, and it is the first suggested step that does
    reports = []
    tabulated(counted, Q, QD, [[0], [0, 1]], [0, 1, 2], math.radians(fits), budget=500, per_coordinate=True,
              report=lambda done, total: reports.append((done, total)))
    assert sum(c * n for c, n in zip(calls, (1, 2))) <= 500
    finer = [d for d in SUGGESTED_STEPS_DEG if 1.0 < d < fits]
    assert all(plan_cost(table_plan(Q, [[0], [0, 1]], [0, 1, 2], math.radians(d)), True) > 500 for d in finer)
    assert reports[-1][0] == reports[-1][1] == sum(calls)


def test_no_step_fits_says_to_evaluate_the_paths_at_every_frame(trial):
    Q, QD = trial
    with pytest.raises(ValueError, match="no step up to 45 degrees fits"):
        tabulated(evaluate, Q, QD, [[0], [0, 1]], [0, 1, 2], math.radians(5.0), budget=3)
