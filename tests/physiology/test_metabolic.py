"""Metabolic energy models: numpy = CasADi, nonnegative, zero at rest, OpenSim's piecewise form."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.physiology.contraction import MuscleParameters
from physinv.physiology.metabolic import (MODELS, MetabolicParameters, Smoothing, basal_rate, fiber_data,
                                          metabolic_rate, muscle_mass)

J = 4
K = 60
PARAMS = MuscleParameters(
    max_isometric_force=np.array([1000.0, 3000.0, 600.0, 1500.0]),
    optimal_fiber_length=np.array([0.10, 0.05, 0.12, 0.08]),
    tendon_slack_length=np.array([0.20, 0.25, 0.10, 0.30]),
    pennation_angle_at_optimal=np.array([0.0, 0.3, 0.1, 0.2]),
    max_contraction_velocity=10.0, fiber_damping=0.01, active_force_width_scale=1.5,
)


def _kinematics(rng):
    t = np.linspace(0, 1, K)[:, None]
    lopt = PARAMS.optimal_fiber_length
    lmt = PARAMS.tendon_slack_length + lopt * (1.0 + 0.45 * np.sin(2 * np.pi * t + np.arange(J)))
    vmt = np.gradient(lmt, t[:, 0], axis=0)
    return lmt, vmt


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(3)
    lmt, vmt = _kinematics(rng)
    fd = fiber_data(PARAMS, lmt, vmt)
    mp = MetabolicParameters.from_muscles(PARAMS, slow_twitch_ratio=[0.3, 0.5, 0.7, 0.5])
    u = rng.uniform(0, 1, (K, J))
    a = rng.uniform(0, 1, (K, J))
    return fd, mp, u, a


VARIANTS = [("bhargava", {}), ("umberger", {}), ("umberger", dict(version=2003, recruitment=True))]


@pytest.mark.parametrize("model,kw", VARIANTS)
@pytest.mark.parametrize("smooth", [True, False])
@pytest.mark.parametrize("minimum", [True, False])
def test_numpy_equals_casadi(data, model, kw, smooth, minimum):
    fd, mp, u, a = data
    sm = Smoothing() if smooth else None
    num = metabolic_rate(model, u, a, fd, mp, smoothing=sm, minimum_heat_rate=minimum, **kw)
    U, A = ca.SX.sym("u", K, J), ca.SX.sym("a", K, J)
    sym = metabolic_rate(model, U, A, fd, mp, smoothing=sm, minimum_heat_rate=minimum, **kw)
    f = ca.Function("f", [U, A], [sym.total, sym.activation_maintenance, sym.shortening, sym.work])
    for got, want in zip(f(u, a), (num.total, num.activation_maintenance, num.shortening, num.work)):
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("model,kw", VARIANTS)
@pytest.mark.parametrize("smooth", [True, False])
def test_nonnegative_and_zero_at_rest(data, model, kw, smooth):
    fd, mp, u, a = data
    sm = Smoothing() if smooth else None
    r = metabolic_rate(model, u, a, fd, mp, smoothing=sm, minimum_heat_rate=False, **kw)
    assert np.all(r.total >= -1e-9)
    # Active muscles spend energy; Bhargava counts negative work, so a lengthening muscle may reach the floor 0.
    spends = r.total > 0
    assert spends.all() if not (model == "bhargava" or kw) else spends[fd.velocity <= 0].all()
    rest = fiber_data(PARAMS, fd.norm_length * 0 + PARAMS.tendon_slack_length + PARAMS.optimal_fiber_length, np.zeros((K, J)))
    z = metabolic_rate(model, np.zeros((K, J)), np.zeros((K, J)), rest, mp, smoothing=sm, minimum_heat_rate=False, **kw)
    assert np.max(np.abs(z.total)) < 1e-12
    # With OpenSim's minimum heat rate an idle muscle costs exactly 1 W/kg.
    zmin = metabolic_rate(model, np.zeros((K, J)), np.zeros((K, J)), rest, mp, smoothing=sm, minimum_heat_rate=True, **kw)
    np.testing.assert_allclose(zmin.total, np.broadcast_to(mp.mass, (K, J)), rtol=1e-12)
    # More excitation at rest length and zero speed costs more.
    lo = metabolic_rate(model, np.full((K, J), 0.2), np.full((K, J), 0.2), rest, mp, smoothing=sm, **kw)
    hi = metabolic_rate(model, np.full((K, J), 0.6), np.full((K, J), 0.6), rest, mp, smoothing=sm, **kw)
    assert np.all(hi.total > lo.total)


@pytest.mark.parametrize("model", MODELS)
def test_smoothing_close_to_exact(data, model):
    fd, mp, u, a = data
    ex = metabolic_rate(model, u, a, fd, mp, smoothing=None).total.sum()
    sm = metabolic_rate(model, u, a, fd, mp, smoothing=Smoothing()).total.sum()
    assert abs(sm - ex) / ex < 1e-2


def test_umberger_hand_value():
    """One isometric sample at optimal length, u = a = 0.5, r = 0.5: only the activation-maintenance heat."""
    p = MuscleParameters(max_isometric_force=[1000.0], optimal_fiber_length=[0.1], tendon_slack_length=[0.2],
                         pennation_angle_at_optimal=[0.0], max_contraction_velocity=10.0)
    fd = fiber_data(p, np.array([[0.3]]), np.array([[0.0]]))
    mp = MetabolicParameters.from_muscles(p)
    r = metabolic_rate("umberger", np.array([[0.5]]), np.array([[0.5]]), fd, mp, smoothing=None)
    mass = 1000.0 / 0.25e6 * 1059.7 * 0.1
    np.testing.assert_allclose(mp.mass, [mass])
    np.testing.assert_allclose(r.total, [[1.5 * 0.5**0.6 * (128 * 0.5 + 25) * mass]], rtol=1e-12)
    b = metabolic_rate("bhargava", np.array([[0.5]]), np.array([[0.5]]), fd, mp, smoothing=None)
    st, ft = 0.5 * np.sin(np.pi / 4), 0.5 * (1 - np.cos(np.pi / 4))
    np.testing.assert_allclose(b.total, [[mass * (40 * st + 133 * ft + 74 * st + 111 * ft)]], rtol=1e-12)


def test_inputs_checked():
    with pytest.raises(PhysinvInputError, match="slow_twitch_ratio"):
        MetabolicParameters.from_muscles(PARAMS, slow_twitch_ratio=1.5)
    fd = fiber_data(PARAMS, *_kinematics(None))
    with pytest.raises(PhysinvInputError, match="umberger"):
        metabolic_rate("margaria", np.zeros((K, J)), np.zeros((K, J)), fd, MetabolicParameters.from_muscles(PARAMS))
    compliant = MuscleParameters(**{**PARAMS.to_arrays(), "ignore_tendon_compliance": False})
    with pytest.raises(PhysinvInputError, match="compliant"):
        fiber_data(compliant, *_kinematics(None))
    assert basal_rate(70.0) == pytest.approx(84.0)
    assert muscle_mass(PARAMS).shape == (J,)


@pytest.mark.parametrize("model", MODELS)
def test_concave_part_tangents_majorize_and_match_casadi(model):
    import casadi as ca

    from physinv.physiology.metabolic import concave_part

    x = np.linspace(0.0, 1.0, 201)
    value, slope = concave_part(model, x)
    X = ca.SX.sym("x")
    v_sym, s_sym = concave_part(model, X)
    f = ca.Function("f", [X], [v_sym, s_sym, ca.jacobian(v_sym, X)])
    for xi, vi, si in zip(x[::20], value[::20], slope[::20]):
        v_ca, s_ca, d_ca = (float(z) for z in f(xi))
        assert v_ca == pytest.approx(vi, abs=1e-12) and s_ca == pytest.approx(si, rel=1e-12)
        if xi > 0:  # (at 0 CasADi differentiates max(x, 0) as 1/2)
            assert s_ca == pytest.approx(d_ca, rel=1e-12)  # the slope is the value's derivative
    # Concave: every tangent lies on or above the curve over [0, 1].
    for x0, v0, s0 in zip(x[::25], value[::25], slope[::25]):
        assert np.all(v0 + s0 * (x - x0) >= value - 1e-12)
