from __future__ import annotations

import numpy as np
import pytest

from identification import ARX, IdentificationError, LinearModel, fit_arx
from identification.arx import regression_matrix

TS = 0.01
SYSTEMS = [
    LinearModel([0.557], [1, -0.443], ts=TS),
    LinearModel([0.2, 0.3], [1, -0.5], ts=TS),
    LinearModel([0.623, -0.339], [1, -0.844, 0.129], ts=TS),
    LinearModel([0.1, 0.25, 0.05], [1, -0.9, 0.3], ts=TS),
]


@pytest.mark.parametrize("true", SYSTEMS)
def test_recovers_linear_system_exactly(true: LinearModel, white_input: np.ndarray) -> None:
    y = true.simulate(white_input)
    est = ARX(order=true.order, numerator_order=true.numerator_order, ts=TS).fit(white_input, y)
    np.testing.assert_allclose(est.model_.numerator, true.numerator, atol=1e-10)
    np.testing.assert_allclose(est.model_.denominator, true.denominator, atol=1e-10)
    assert est.residual_rms_ < 1e-12
    assert est.model_.ts == TS


def test_regression_matrix_rows() -> None:
    u, y = np.arange(6.0), np.arange(6.0) ** 2
    phi, target = regression_matrix(u, y, 2, 1)
    # row for i = 2: [-y(1), -y(0), u(1), u(0)]
    np.testing.assert_array_equal(phi[0], [-1.0, -0.0, 1.0, 0.0])
    np.testing.assert_array_equal(target, y[2:])


@pytest.mark.parametrize(("order", "numerator_order"), [(1, 0), (1, 1), (2, 1), (2, 2), (3, 2)])
@pytest.mark.parametrize("gain", [1.0, 0.7])
def test_dc_gain_constraint_exact(
    order: int, numerator_order: int, gain: float, white_input: np.ndarray
) -> None:
    rng = np.random.default_rng(5)
    y = SYSTEMS[2].simulate(white_input) + 0.05 * rng.standard_normal(white_input.shape)
    model = fit_arx(white_input, y, order=order, numerator_order=numerator_order, dc_gain=gain, ts=TS)
    assert model.dc_gain == pytest.approx(gain, abs=1e-12)
    assert abs(model.numerator.sum() - gain * model.denominator.sum()) < 1e-12


def test_general_equality_constraint(white_input: np.ndarray) -> None:
    y = SYSTEMS[1].simulate(white_input) + 0.01 * np.random.default_rng(0).standard_normal(
        white_input.shape
    )
    # theta = [c1, d0, d1]; force d0 = 0 (no feedthrough) and DC gain 1
    est = ARX(order=1, numerator_order=1, dc_gain=1.0, A_eq=[[0.0, 1.0, 0.0]], b_eq=[0.0], ts=TS).fit(
        white_input, y
    )
    assert abs(est.theta_[1]) < 1e-12
    assert est.model_.dc_gain == pytest.approx(1.0, abs=1e-12)
    same = fit_arx(white_input, y, order=1, numerator_order=0, dc_gain=1.0, ts=TS)
    np.testing.assert_allclose(est.model_.numerator[1:], same.numerator, atol=1e-10)


def test_signals_of_different_lengths() -> None:
    true = SYSTEMS[2]
    rng = np.random.default_rng(3)
    us = [rng.uniform(size=n) for n in (50, 120, 80)]
    ys = [true.simulate(u) for u in us]
    model = fit_arx(us, ys, order=2, numerator_order=1, ts=TS)
    np.testing.assert_allclose(model.denominator, true.denominator, atol=1e-10)


def test_overparametrized_noise_free_returns_min_norm(white_input: np.ndarray) -> None:
    true = SYSTEMS[0]
    est = ARX(order=2, numerator_order=1, ts=TS).fit(white_input, true.simulate(white_input))
    assert est.rank_ < 4
    assert est.residual_rms_ < 1e-12


def test_inconsistent_constraints(white_input: np.ndarray) -> None:
    y = SYSTEMS[0].simulate(white_input)
    with pytest.raises(IdentificationError, match="inconsistent"):
        ARX(
            order=1,
            numerator_order=0,
            dc_gain=1.0,
            A_eq=[[1.0, 1.0], [1.0, 1.0]],
            b_eq=[0.0, 1.0],
            ts=TS,
        ).fit(white_input, y)
    with pytest.raises(IdentificationError, match="A_eq must have shape"):
        ARX(order=1, A_eq=[[1.0]], b_eq=[0.0], ts=TS).fit(white_input, y)
    with pytest.raises(IdentificationError, match="b_eq"):
        ARX(order=1, A_eq=[[1.0, 0.0, 0.0]], b_eq=[0.0, 1.0], ts=TS).fit(white_input, y)
    with pytest.raises(IdentificationError, match="together"):
        ARX(order=1, A_eq=[[1.0, 0.0, 0.0]], ts=TS).fit(white_input, y)
