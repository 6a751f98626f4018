"""Discretizations: residual numpy == CasADi, steps solve the residuals, convergence orders,
exact ZOH == ODE, no overshoot of the implicit schemes at 60 Hz."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.physiology import (
    DEFAULT_SCHEME,
    SCHEMES,
    DeGrooteFreglyActivation,
    HeActivation,
    LinearActivation,
    residual,
    simulate,
    simulate_reference,
    step,
)
from tests.physiology.helpers import assert_num_sym_equal

RNG = np.random.default_rng(11)
J = 3
MODELS = [
    HeActivation(),
    HeActivation(RNG.uniform(0.008, 0.02, J), RNG.uniform(0.04, 0.08, J)),
    DeGrooteFreglyActivation(),
    DeGrooteFreglyActivation(smoothing=10.0),
    LinearActivation(RNG.uniform(0.02, 0.05, J)),
]
IDS = [f"{m.name}-{i}" for i, m in enumerate(MODELS)]


def _cases(model):
    return [s for s in SCHEMES if not (s == "exact_zoh" and isinstance(model, DeGrooteFreglyActivation))]


def test_default_scheme():
    assert DEFAULT_SCHEME == "backward_euler" and DEFAULT_SCHEME in SCHEMES


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@pytest.mark.parametrize("kind", ["SX", "MX"])
def test_residual_numpy_equals_casadi(model, kind):
    K = 8
    a = RNG.uniform(0, 1, (K, J))
    u = RNG.uniform(0, 1, (K, J))
    for scheme in _cases(model):
        def f(a0, a1, u0, u1):
            return residual(model, scheme, a0, a1, u0, u1, 1 / 60)

        assert_num_sym_equal(f, [a[:-1], a[1:], u[:-1], u[1:]], kind=kind)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@pytest.mark.parametrize("ts", [1 / 60, 1 / 100, 0.1])
def test_step_solves_residual(model, ts):
    a0, u0, u1 = (RNG.uniform(0, 1, (50, J)) for _ in range(3))
    for scheme in _cases(model):
        a1 = step(model, scheme, a0, u0, u1, ts)
        # 1e-14 relative to the size of the terms (the residual's own round-off at ts = 0.1)
        scale = 1.0 + ts * (np.abs(model.rate(a0, u0)) + np.abs(model.rate(a1, u1)))
        assert np.max(np.abs(residual(model, scheme, a0, a1, u0, u1, ts)) / scale) <= 1e-14
        assert np.all((a1 >= 0) & (a1 <= 1)) or scheme in ("trapezoidal", "midpoint")  # A- but not L-stable


def test_backward_euler_he_closed_form():
    m = HeActivation()
    a0, u0, u1 = (RNG.uniform(0, 1, 100) for _ in range(3))
    ts = 1 / 60
    c = m.rate_constant(u1)
    np.testing.assert_allclose(step(m, "backward_euler", a0, u0, u1, ts), (a0 + ts * c * u1) / (1 + ts * c), rtol=1e-14)


def test_dgf_has_no_exact_zoh():
    with pytest.raises(PhysinvInputError, match="trapezoidal"):
        residual(DeGrooteFreglyActivation(), "exact_zoh", 0.1, 0.2, 0.3, 0.3, 0.01)
    with pytest.raises(PhysinvInputError, match="trapezoidal"):
        simulate(DeGrooteFreglyActivation(), np.ones(3), 0.01, scheme="exact_zoh")


def _excitation(t):
    """Smooth, gait-like excitations in [0, 1] for three muscles."""
    return np.stack(
        [
            0.5 + 0.4 * np.sin(2 * np.pi * 1.1 * t),
            0.35 + 0.2 * np.sin(2 * np.pi * 2.3 * t + 1.0) + 0.1 * np.cos(2 * np.pi * 5.0 * t),
            0.6 - 0.35 * np.cos(2 * np.pi * 3.1 * t),
        ],
        axis=-1,
    )


@pytest.mark.parametrize("model", [HeActivation(), DeGrooteFreglyActivation(smoothing=10.0)], ids=["he", "dgf"])
def test_convergence_orders(model):
    """Backward Euler order 1, trapezoidal order 2 against the ODE with linearly held input."""
    duration = 0.4
    errs = {"backward_euler": [], "trapezoidal": []}
    steps = [0.01 / 2**i for i in range(4)]
    for ts in steps:
        t = np.arange(0, duration + ts / 2, ts)
        u = _excitation(t)
        ref = simulate_reference(model, u, ts, hold="linear")
        for scheme in errs:
            errs[scheme].append(np.max(np.abs(simulate(model, u, ts, scheme=scheme) - ref)))
    orders = {s: np.log2(np.array(e[:-1]) / np.array(e[1:])) for s, e in errs.items()}
    assert np.all(np.abs(orders["backward_euler"] - 1.0) < 0.15), orders
    assert np.all(np.abs(orders["trapezoidal"] - 2.0) < 0.15), orders
    assert errs["trapezoidal"][0] < errs["backward_euler"][0] / 5


@pytest.mark.parametrize("model", [HeActivation(), HeActivation(RNG.uniform(0.008, 0.02, J), 0.05), LinearActivation()])
def test_exact_zoh_matches_ode(model):
    ts = 1 / 60
    t = np.arange(0, 0.5, ts)
    u = np.clip(_excitation(t) + 0.2 * RNG.standard_normal((t.size, J)), 0, 1)  # rough, ZOH-like
    a_zoh = simulate(model, u, ts, scheme="exact_zoh", a0=0.05)
    a_ref = simulate_reference(model, u, ts, hold="zoh", a0=0.05)
    assert np.max(np.abs(a_zoh - a_ref)) < 1e-9


def test_explicit_euler_overshoots_implicit_schemes_do_not():
    model = HeActivation(0.011, 0.068)
    ts = 1 / 60  # ts / tau_act = 1.5
    u = np.r_[np.zeros(3), np.ones(10), np.zeros(10), np.ones(3)]
    a = np.zeros_like(u)
    for k in range(u.size - 1):  # explicit (forward) Euler, written here only
        a[k + 1] = a[k] + ts * model.rate(a[k], u[k])
    assert a.max() > 1.2  # 0 -> 1.5 on the step
    for scheme in SCHEMES:
        ai = simulate(model, u, ts, scheme=scheme)
        assert ai.min() >= 0.0 and ai.max() <= 1.0, scheme
    for dgf in (DeGrooteFreglyActivation(smoothing=10.0), DeGrooteFreglyActivation(0.01, 0.04, smoothing=10.0)):
        for scheme in ("backward_euler", "trapezoidal"):
            for a0 in (0.0, 1.0):
                ai = simulate(dgf, u if a0 == 0.0 else 1.0 - u, ts, scheme=scheme, a0=a0)
                assert ai.min() >= 0.0 and ai.max() <= 1.0, (dgf, scheme)


def test_simulate_shapes_and_defaults():
    m = HeActivation(RNG.uniform(0.008, 0.02, J), 0.06)
    T = 20
    u3 = RNG.uniform(0, 1, (T, 5, J))
    a3 = simulate(m, u3, 0.01)
    assert a3.shape == u3.shape and np.array_equal(a3[0], u3[0])
    for s in range(5):  # vectorized over signals == one by one
        np.testing.assert_allclose(simulate(m, u3[:, s], 0.01), a3[:, s], rtol=0, atol=1e-15)
    a1 = simulate(HeActivation(), np.full(7, 0.3), 0.01)
    np.testing.assert_allclose(a1, 0.3, rtol=0, atol=1e-15)  # steady at rest
    a0 = simulate(HeActivation(), np.full(7, 0.3), 0.01, a0=0.0)
    assert a0[0] == 0.0 and np.all(np.diff(a0) > 0)
    ref = simulate_reference(m, u3[:6], 0.01)
    assert ref.shape == (6, 5, J)
    assert simulate(m, u3[:1], 0.01).shape == (1, 5, J)


def test_input_errors():
    m = HeActivation()
    with pytest.raises(PhysinvInputError, match="unknown discretization scheme"):
        simulate(m, np.ones(3), 0.01, scheme="euler")
    with pytest.raises(PhysinvInputError, match="positive"):
        simulate(m, np.ones(3), 0.0)
    with pytest.raises(PhysinvInputError, match="number"):
        step(m, "trapezoidal", 0.1, 0.1, 0.2, "fast")
    with pytest.raises(PhysinvInputError, match=r"\[0, 1\]"):
        simulate(m, np.array([0.1, 1.2]), 0.01)
    with pytest.raises(PhysinvInputError, match="NaN"):
        simulate(m, np.array([0.1, np.nan]), 0.01)
    with pytest.raises(PhysinvInputError, match="time axis"):
        simulate(m, 0.5, 0.01)
    with pytest.raises(PhysinvInputError, match="activation model"):
        simulate("he", np.ones(3), 0.01)
    with pytest.raises(PhysinvInputError, match="hold"):
        simulate_reference(m, np.ones(3), 0.01, hold="cubic")
    # tiny solver-tolerance violations are clipped, not refused
    assert simulate(m, np.array([-1e-9, 1 + 1e-9]), 0.01).shape == (2,)


def test_residual_casadi_shape_guard_and_dm():
    import casadi as ca

    m = HeActivation(np.full(J, 0.011), 0.068)
    a = ca.SX.sym("a", 6, J)
    u = ca.SX.sym("u", 6, J)
    r = residual(m, "trapezoidal", a[:-1, :], a[1:, :], u[:-1, :], u[1:, :], 1 / 60)
    assert r.shape == (5, J)
    with pytest.raises(PhysinvInputError, match="same shape"):  # a[:-1] is linear indexing in CasADi
        residual(m, "trapezoidal", a[:-1], a[1:, :], u[:-1, :], u[1:, :], 1 / 60)
    x = RNG.uniform(0, 1, (6, J))
    y = RNG.uniform(0, 1, (6, J))
    dm = residual(m, "backward_euler", ca.DM(x[:-1]), ca.DM(x[1:]), ca.DM(y[:-1]), ca.DM(y[1:]), 0.01)
    np.testing.assert_allclose(np.array(dm), residual(m, "backward_euler", x[:-1], x[1:], y[:-1], y[1:], 0.01), rtol=1e-14)


def test_midpoint_is_second_order_with_held_excitation():
    from physinv.physiology.activation import DeGrooteFreglyActivation as DGF

    m = DGF(0.01, 0.04, 0.1)
    errs = []
    for ts in (0.02, 0.01, 0.005):
        t = np.arange(0, 1, ts)
        u = 0.5 + 0.4 * np.sin(2 * np.pi * 2 * t)
        ref = simulate_reference(m, u, ts, hold="zoh")
        errs.append(np.abs(simulate(m, u, ts, scheme="midpoint") - ref).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.9), orders
