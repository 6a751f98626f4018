"""DeGrooteFregly2016 curves: numpy == CasADi, derivatives == AD, key points, OpenSim bundle values."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.physiology import curves as C
from tests.conftest import shared_path
from tests.physiology.helpers import assert_num_sym_equal, jacobian_diag

RNG = np.random.default_rng(3)
K, J = 5, 4
WIDTH = RNG.uniform(1.0, 2.0, J)
E0 = RNG.uniform(0.4, 0.8, J)
ET = RNG.uniform(0.02, 0.1, J)

L = RNG.uniform(0.3, 1.7, (K, J))  # normalized fiber length
V = RNG.uniform(-1.0, 1.0, (K, J))  # normalized fiber velocity
FV = RNG.uniform(0.05, 1.7, (K, J))  # force-velocity multiplier
LT = RNG.uniform(0.99, 1.08, (K, J))  # normalized tendon length
FT = RNG.uniform(0.0, 2.0, (K, J))  # normalized tendon force

CASES = {
    "active_force_length": (lambda x: C.active_force_length(x, WIDTH), L),
    "active_force_length_w1": (lambda x: C.active_force_length(x), L),
    "active_force_length_derivative": (lambda x: C.active_force_length_derivative(x, WIDTH), L),
    "force_velocity": (C.force_velocity, V),
    "force_velocity_derivative": (C.force_velocity_derivative, V),
    "force_velocity_inverse": (C.force_velocity_inverse, FV),
    "passive_force_length": (lambda x: C.passive_force_length(x, E0), L),
    "passive_force_length_derivative": (lambda x: C.passive_force_length_derivative(x, E0), L),
    "tendon_force_length": (lambda x: C.tendon_force_length(x, ET), LT),
    "tendon_force_length_derivative": (lambda x: C.tendon_force_length_derivative(x, ET), LT),
    "tendon_force_length_inverse": (lambda x: C.tendon_force_length_inverse(x, ET), FT),
}


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("kind", ["SX", "MX"])
def test_numpy_equals_casadi(name, kind):
    fn, x = CASES[name]
    assert_num_sym_equal(fn, [x], kind=kind)


def test_symbolic_parameters():
    """Curve parameters may themselves be CasADi symbols (e.g. for parameter identification)."""
    e = np.broadcast_to(ET, (K, J)).copy()
    assert_num_sym_equal(C.tendon_force_length, [LT, e])
    assert_num_sym_equal(C.passive_force_length, [L, np.broadcast_to(E0, (K, J)).copy()])
    assert_num_sym_equal(C.active_force_length, [L, np.broadcast_to(WIDTH, (K, J)).copy()])


@pytest.mark.parametrize(
    "fn, deriv, x",
    [
        (lambda x: C.active_force_length(x, WIDTH), lambda x: C.active_force_length_derivative(x, WIDTH), L),
        (C.force_velocity, C.force_velocity_derivative, V),
        (lambda x: C.passive_force_length(x, E0), lambda x: C.passive_force_length_derivative(x, E0), L),
        (lambda x: C.tendon_force_length(x, ET), lambda x: C.tendon_force_length_derivative(x, ET), LT),
    ],
    ids=["fl", "fv", "fp", "ft"],
)
def test_derivatives_equal_ad(fn, deriv, x):
    np.testing.assert_allclose(deriv(x), jacobian_diag(fn, [x], 0), rtol=1e-12, atol=1e-12)


def test_key_points():
    assert abs(C.active_force_length(1.0) - 1.0) < 1e-15
    assert abs(C.active_force_length(1.0, 1.5) - 1.0) < 1e-15
    assert abs(C.active_force_length(1.0 + 0.3 * 1.5, 1.5) - C.active_force_length(1.3)) < 1e-15
    assert abs(C.force_velocity(-1.0)) < 1e-15 and abs(C.force_velocity(0.0) - 1.0) < 1e-15
    assert abs(C.force_velocity(1.0) - 1.794) < 1e-3
    assert abs(C.passive_force_length(0.2)) < 1e-15
    np.testing.assert_allclose(C.passive_force_length(1 + E0, E0), 1.0, rtol=1e-14)
    assert abs(C.tendon_force_length(1.0)) < 1e-15
    np.testing.assert_allclose(C.tendon_force_length(1 + ET, ET), 1.0, rtol=1e-14)
    assert abs(C.tendon_stiffness_parameter(0.049) - 36.566519780164434) < 1e-12


def test_inverses():
    np.testing.assert_allclose(C.force_velocity(C.force_velocity_inverse(FV)), FV, rtol=1e-13)
    np.testing.assert_allclose(C.force_velocity_inverse(C.force_velocity(V)), V, atol=1e-13)
    np.testing.assert_allclose(C.tendon_force_length(C.tendon_force_length_inverse(FT, ET), ET), FT, atol=1e-14)
    np.testing.assert_allclose(C.tendon_force_length_inverse(C.tendon_force_length(LT, ET), ET), LT, rtol=1e-14)


@pytest.mark.parametrize("case", ["3dwalking_dt0.01", "3dwalking_mocogrid", "gait10dof_dt0.01"])
def test_curves_match_opensim_bundle(case):
    b = np.load(shared_path("reference", "export", case, "bundle.npz"))
    width = b["param_active_force_width_scale"]
    fl = C.active_force_length(b["norm_fiber_length"], width)
    fv = C.force_velocity(b["norm_fiber_velocity"])
    for name, ours, ref in (("fl_active", fl, b["fl_active"]), ("fv", fv, b["fv"])):
        rel = np.max(np.abs(ours - ref) / np.abs(ref))
        assert rel <= 1e-12, f"{name}: max relative difference to OpenSim {rel:.3e}"
    # The bundles ignore passive fiber force (OpenSim returns 0 then); check the flag agrees.
    assert np.all(b["flag_ignore_passive_fiber_force"]) and np.all(b["f_passive"] == 0)
