"""The curve families (physinv.physiology.curve_variants): Audu's Model 3 and Hatze's fiber and tendon
curves against hand-computed values, numpy == CasADi, and the compliant contraction written on them
(static equilibrium, simulation, the rigid limit)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.physiology import curve_variants as cv
from physinv.physiology import hatze
from physinv.physiology.contraction import (MuscleParameters, compliant_dynamics_residual, compliant_state,
                                            compliant_static_force, rigid_tendon_force_model, simulate_compliant,
                                            tendon_force_bounds)
from tests.physiology.helpers import assert_num_sym_equal

FAMILIES = ("degroote_fregly", "audu", "hatze")
OTHERS = ("audu", "hatze")
X = np.array([[0.0, 0.1, 0.25], [0.5, 0.75, 1.0]])
PARAMS = MuscleParameters(max_isometric_force=[1000.0, 800.0, 1500.0], optimal_fiber_length=[0.1, 0.08, 0.05],
                          tendon_slack_length=[0.25, 0.3, 0.35], pennation_angle_at_optimal=[0.1, 0.2, 0.3],
                          max_contraction_velocity=10.0, ignore_tendon_compliance=False)
LMT = np.array([[0.36, 0.39, 0.40], [0.355, 0.38, 0.41], [0.37, 0.40, 0.395]])
VMT = np.array([[0.0, 0.1, -0.05], [-0.2, 0.05, 0.1], [0.3, -0.4, 0.0]])


# --- the exponential series element -------------------------------------------------------------
@pytest.mark.parametrize("family", OTHERS)
def test_series_element_hand_values(family):
    eps = 0.049
    # b16/F0 = 1/(e^1.531 - 1) = 1/(4.622797 - 1) = 0.2760298
    assert cv.SERIES_ELASTIC_SCALE == pytest.approx(0.2760298, abs=1e-7)
    assert cv.tendon_force_length(family, 1.0, eps) == pytest.approx(0.0, abs=1e-15)  # slack
    assert cv.tendon_force_length(family, 1.0 + eps, eps) == pytest.approx(1.0, abs=1e-12)  # F0 at eps_T
    # half the strain: (e^0.7655 - 1)/(e^1.531 - 1) = 1.150069/3.622797 = 0.3174533
    assert cv.tendon_force_length(family, 1.0 + eps / 2, eps) == pytest.approx(0.3174533, abs=1e-7)
    assert cv.tendon_force_length_inverse(family, 0.3174533, eps) == pytest.approx(1.0 + eps / 2, abs=1e-8)
    # stiffness at F0: (1.531/0.049)(1 + 0.2760298) = 31.244898 * 1.2760298 = 39.86942
    assert cv.tendon_stiffness_at_force(family, 1.0, eps) == pytest.approx(39.86942, abs=1e-4)
    lt = np.linspace(0.99, 1.08, 50)
    h = 1e-7
    slope = (cv.tendon_force_length(family, lt + h, eps) - cv.tendon_force_length(family, lt - h, eps)) / (2 * h)
    f = cv.tendon_force_length(family, lt, eps)
    assert np.allclose(cv.tendon_stiffness_at_force(family, f, eps), slope, rtol=1e-6)
    assert np.allclose(cv.tendon_force_length_inverse(family, f, eps), lt, atol=1e-12)
    # below the pole -0.2760 the inverse is guarded (finite), as De Groote et al.'s
    assert np.isfinite(cv.tendon_force_length_inverse(family, -0.5, eps))


def test_hatze_series_element_in_metres_is_the_normalized_curve():
    """Hatze's eq. 34 with hatze_series_elastic_parameters (c6 = 1, c7 = -l_TS) over F0 is the family's
    curve at l~T = (l - l_CE)/l_TS, and Audu's is the same curve (module docstring)."""
    f0, lts, eps = 800.0, 0.25, 0.049
    c = hatze.hatze_series_elastic_parameters(f0, lts, eps)
    l_ce = 0.1
    l = l_ce + lts * np.linspace(0.995, 1.06, 9)
    newtons = hatze.hatze_series_elastic_force(l, l_ce + 0 * l, **c)
    assert np.allclose(newtons / f0, cv.tendon_force_length("hatze", (l - l_ce) / lts, eps), rtol=1e-12, atol=1e-12)
    assert np.allclose(cv.tendon_force_length("audu", (l - l_ce) / lts, eps),
                       cv.tendon_force_length("hatze", (l - l_ce) / lts, eps), rtol=1e-12, atol=1e-14)


# --- fiber multipliers --------------------------------------------------------------------------
def test_fiber_multipliers_hand_values():
    # Audu: v~ = -0.05 of v_max = 10 -> v = -0.5 l_opt/s: (b14 + b15 v)/(b14 - v) = (2.5 - 0.125)/3 = 0.7916667;
    # v~ = 0.1 -> v = 1: (1.33 v + beta)/(beta + v) = 1.99/1.66 = 1.1987952 (beta = 0.66); faster than v_max: 0
    fl, fv = cv.active_multipliers("audu", np.array([1.0, 1.5, 1.0, 1.0]), np.array([-0.05, 0.1, -1.5, 0.0]), 10.0)
    assert np.allclose(fv, [0.7916667, 1.1987952, 0.0, 1.0], atol=1e-7)
    assert np.allclose(fl, [1.0, 0.3372413, 1.0, 1.0], atol=1e-7)  # exp(-0.25/0.23)
    fl, fv = cv.active_multipliers("hatze", np.array([1.0, 0.5]), np.array([0.0, -1.0]), 10.0)
    assert np.allclose(fv, [1.0, 0.005], atol=1e-12) and fl[1] == pytest.approx(0.3372413, abs=1e-7)
    with pytest.raises(PhysinvInputError, match="curves: expected one of"):
        cv.active_multipliers("millard", 1.0, 0.0, 10.0)


@pytest.mark.parametrize("family", FAMILIES)
def test_numpy_and_casadi_agree(family):
    vmax = np.array([8.0, 10.0, 12.0])
    assert_num_sym_equal(lambda x: cv.active_multipliers(family, 0.4 + x, -1.2 + 2.4 * x, vmax)[0], [X])
    assert_num_sym_equal(lambda x: cv.active_multipliers(family, 0.4 + x, -1.2 + 2.4 * x, vmax)[1], [X])
    assert_num_sym_equal(lambda x: cv.tendon_force_length(family, 0.99 + 0.07 * x, 0.049), [X])
    assert_num_sym_equal(lambda x: cv.tendon_force_length_inverse(family, -0.15 + 2 * x, 0.049), [X])
    assert_num_sym_equal(lambda x: cv.tendon_stiffness_at_force(family, -0.15 + 2 * x, 0.049), [X])
    a, f, d = 0.2 + 0.7 * np.ones((3, 3)), 0.3 + 0.2 * np.eye(3), 0.5 * np.ones((3, 3))
    assert_num_sym_equal(lambda a_, f_, d_: compliant_dynamics_residual(PARAMS, a_, f_, d_, LMT, VMT, family),
                         [a, f, d])


# --- the compliant contraction on each family ------------------------------------------------
@pytest.mark.parametrize("family", OTHERS)
def test_static_equilibrium_and_its_rigid_limit(family):
    F = compliant_static_force(PARAMS, 0.7, LMT, VMT, curves=family)
    fmax = PARAMS.max_isometric_force
    assert np.abs(compliant_dynamics_residual(PARAMS, 0.7, F / fmax, 0 * F, LMT, VMT, family)).max() < 1e-12
    assert not np.allclose(F, compliant_static_force(PARAMS, 0.7, LMT, VMT))  # not De Groote et al.'s curves
    # a nearly rigid tendon (strain 1e-5 at F0) gives the family's rigid-tendon force
    stiff = MuscleParameters(**{**PARAMS.to_arrays(), "tendon_strain_at_one_norm_force": 1e-5})
    rigid = rigid_tendon_force_model(stiff, LMT, VMT, family).force(0.7)
    assert np.allclose(compliant_static_force(stiff, 0.7, LMT, VMT, curves=family), rigid, rtol=2e-3)


@pytest.mark.parametrize("scheme", ["backward_euler", "trapezoidal"])
@pytest.mark.parametrize("family", OTHERS)
def test_simulation_solves_the_family_dynamics(family, scheme):
    ts, K = 0.01, 40
    t = np.arange(K) * ts
    lmt = LMT[0] + 0.01 * np.sin(2 * np.pi * t)[:, None]
    vmt = 0.01 * 2 * np.pi * np.cos(2 * np.pi * t)[:, None] * np.ones(3)
    a = 0.5 + 0.4 * np.sin(3 * t)[:, None] * np.ones(3)
    ft, dft = simulate_compliant(PARAMS, a, lmt, vmt, ts, scheme=scheme, curves=family)
    assert np.abs(compliant_dynamics_residual(PARAMS, a, ft, dft, lmt, vmt, family)).max() < 1e-10
    lo, hi, _ = tendon_force_bounds(PARAMS, lmt, curves=family)
    assert np.all((ft >= lo) & (ft <= hi))
    st = compliant_state(PARAMS, ft, dft, lmt, vmt, curves=family)
    assert np.allclose(cv.tendon_force_length(family, 1 + st.tendon_strain, 0.049), ft, atol=1e-12)
