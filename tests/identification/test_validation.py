from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from identification import (
    IdentificationError,
    LinearModel,
    ValidationReport,
    fit_percent,
    select_order,
    simulation_error,
    split_fit_validation,
    validate,
)

TS = 1 / 60
R1 = LinearModel([0.557], [1, -0.443], ts=TS)


def test_measures_perfect_and_known(bursts: np.ndarray) -> None:
    y = R1.simulate(bursts)
    assert simulation_error(R1, bursts, y) == 0.0
    assert fit_percent(R1, bursts, y) == pytest.approx(100.0)
    shifted = y + 0.1
    rep = validate(R1, bursts, shifted)
    assert isinstance(rep, ValidationReport)
    assert rep.rms == pytest.approx(0.1) and rep.max_abs == pytest.approx(0.1)
    expected = 100 * (
        1 - np.linalg.norm(np.full(y.size, 0.1)) / np.linalg.norm(shifted - shifted.mean())
    )
    assert rep.fit_percent == pytest.approx(expected)


def test_lists_of_signals(bursts: np.ndarray) -> None:
    us = [bursts[0, :100], bursts[1]]
    ys = [R1.simulate(u) for u in us]
    assert simulation_error(R1, us, ys) == 0.0


def test_constant_output_fit_percent_undefined() -> None:
    with pytest.raises(IdentificationError, match="y is constant"):
        fit_percent(R1, np.full(10, 0.5), np.full(10, 0.5))


def test_select_order_prefers_order_one_for_order_one_data(bursts: np.ndarray) -> None:
    rng = np.random.default_rng(7)
    y = R1.simulate(bursts) + 0.01 * rng.standard_normal(bursts.shape)
    fit, val = split_fit_validation(np.stack([bursts, y], axis=1), 0.5, rng=1)
    sel = select_order(
        fit[:, 0], fit[:, 1], val[:, 0], val[:, 1], orders=(1, 2), ts=TS, feedthrough=False
    )
    assert [c.order for c in sel.candidates] == [1, 2]
    assert sel.preferred.order == 1 and sel.model is sel.candidates[0].model
    np.testing.assert_allclose(sel.model.denominator, R1.denominator, atol=0.01)
    assert all(c.model.dc_gain == pytest.approx(1.0, abs=1e-12) for c in sel.candidates)
    assert all(c.validation_rms > 0 and c.fit_rms > 0 for c in sel.candidates)


def test_select_order_takes_clearly_better_higher_order(bursts: np.ndarray) -> None:
    r2 = LinearModel([0.05, 0.03], [1, -1.6, 0.68], ts=TS)  # oscillating order-2 system
    y = r2.simulate(bursts) / r2.dc_gain
    sel = select_order(bursts[:10], y[:10], bursts[10:], y[10:], orders=(2, 1), ts=TS, feedthrough=False)
    assert sel.preferred.order == 2
    assert sel.candidates[1].validation_rms < 0.9 * sel.candidates[0].validation_rms


def test_select_order_rule_on_nonlinear_system(
    bursts: np.ndarray, nonlinear_system: Callable[[np.ndarray], np.ndarray]
) -> None:
    y = nonlinear_system(bursts)
    sel = select_order(bursts[:10], y[:10], bursts[10:], y[10:], ts=TS, tolerance=0.10)
    first, second = sel.candidates
    clearly_better = second.stable and second.validation_rms < 0.9 * first.validation_rms
    assert sel.preferred_index == (1 if clearly_better else 0)


def test_select_order_bad_arguments(bursts: np.ndarray) -> None:
    y = R1.simulate(bursts)
    with pytest.raises(IdentificationError, match="orders"):
        select_order(bursts, y, bursts, y, orders=(), ts=TS)
    with pytest.raises(IdentificationError, match="orders"):
        select_order(bursts, y, bursts, y, orders=(1, 5), ts=TS)
    with pytest.raises(IdentificationError, match="tolerance"):
        select_order(bursts, y, bursts, y, ts=TS, tolerance=1.5)
