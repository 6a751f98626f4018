from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from identification import ARX, LinearModel, OutputError, fit_output_error, simulation_error

TS = 0.01
CASES = [
    # (true system, perturbed start of the same structure)
    (LinearModel([0.557], [1, -0.443], ts=TS), LinearModel([0.3], [1, -0.7], ts=TS)),
    (LinearModel([0.2, 0.3], [1, -0.5], ts=TS), LinearModel([0.1, 0.5], [1, -0.4], ts=TS)),
    (
        LinearModel([0.623, -0.339], [1, -0.844, 0.129], ts=TS),
        LinearModel([0.5, -0.2], [1, -0.6, 0.1], ts=TS),
    ),
    (
        LinearModel([0.1, 0.25, -0.05], [1, -0.9, 0.2], ts=TS),
        LinearModel([0.2, 0.2, -0.1], [1, -0.7, 0.1], ts=TS),
    ),
]


@pytest.mark.parametrize(("true", "start"), CASES)
@pytest.mark.parametrize("gain", [None, "true"])
def test_recovers_known_system(
    true: LinearModel, start: LinearModel, gain: object, white_input: np.ndarray
) -> None:
    y = true.simulate(white_input)
    dc = true.dc_gain if gain == "true" else None
    est = OutputError(order=true.order, numerator_order=true.numerator_order, dc_gain=dc, ts=TS)
    est.fit(white_input, y, init_model=start)
    assert est.success_ and est.stable_
    np.testing.assert_allclose(est.model_.numerator, true.numerator, atol=1e-8)
    np.testing.assert_allclose(est.model_.denominator, true.denominator, atol=1e-8)
    assert est.rms_ < 1e-9
    if dc is not None:
        assert est.model_.dc_gain == pytest.approx(dc, abs=1e-12)


def test_default_start_is_arx(white_input: np.ndarray) -> None:
    true = CASES[2][0]
    noisy = true.simulate(white_input) + 0.02 * np.random.default_rng(1).standard_normal(
        white_input.shape
    )
    est = OutputError(order=2, numerator_order=1, dc_gain=None, ts=TS).fit(white_input, noisy)
    arx = ARX(order=2, numerator_order=1, ts=TS).fit(white_input, noisy).model_
    assert est.init_model_ == arx
    assert est.rms_ <= simulation_error(arx, white_input, noisy) + 1e-15
    assert est.nfev_ >= 1 and isinstance(est.message_, str)


@pytest.mark.parametrize("numerator_order", [0, 1])
def test_improves_over_arx_on_nonlinear_system(
    numerator_order: int, bursts: np.ndarray, nonlinear_system: Callable[[np.ndarray], np.ndarray]
) -> None:
    y = nonlinear_system(bursts)
    arx = ARX(order=1, numerator_order=numerator_order, dc_gain=1.0, ts=TS).fit(bursts, y).model_
    est = OutputError(order=1, numerator_order=numerator_order, dc_gain=1.0, ts=TS).fit(bursts, y)
    assert est.success_
    arx_rms = simulation_error(arx, bursts, y)
    assert est.rms_ < arx_rms - 1e-6
    assert est.rms_ == pytest.approx(simulation_error(est.model_, bursts, y), rel=1e-12)
    assert est.model_.dc_gain == pytest.approx(1.0, abs=1e-12)
    assert 0.3 < est.model_.poles[0] < 0.7  # between the slowest (0.7) and fastest (0.2) local poles


def test_unstable_arx_start_is_stabilized() -> None:
    rng = np.random.default_rng(0)
    u = rng.uniform(size=400)
    y = LinearModel([0.05], [1, -0.95], ts=TS).simulate(u) + 0.3 * rng.standard_normal(400)
    est = OutputError(order=2, numerator_order=1, dc_gain=1.0, ts=TS).fit(
        u, y, init_model=LinearModel([0.5, 0.1], [1, -2.2, 1.5], ts=TS)
    )
    assert est.init_model_.is_stable
    assert est.model_.dc_gain == pytest.approx(1.0, abs=1e-12)


def test_one_shot_and_zero_initial(white_input: np.ndarray) -> None:
    true = CASES[0][0]
    y = true.simulate(white_input, initial="zero")
    model = fit_output_error(white_input, y, order=1, numerator_order=0, ts=TS, initial="zero")
    np.testing.assert_allclose(model.denominator, true.denominator, atol=1e-8)
