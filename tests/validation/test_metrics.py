"""The knee-load metrics on synthetic curves with known RMSE, r, R² and peak errors (no OpenSim)."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.validation.metrics import curve_metrics, to_gait_cycle

PCT = np.linspace(0.0, 100.0, 101)


def _gait_like() -> np.ndarray:
    """Two peaks (20 % and 50 %) on a 0.3 BW floor, like a walking knee contact force."""
    return 0.3 + 2.0 * np.exp(-((PCT - 20) / 6) ** 2) + 2.4 * np.exp(-((PCT - 50) / 6) ** 2)


def test_constant_offset_gives_known_rmse_r_and_r2():
    meas = _gait_like()
    sim = meas + 0.25
    m = curve_metrics(sim, meas)
    assert m["rmse_bw"] == pytest.approx(0.25, abs=1e-12)
    assert m["r"] == pytest.approx(1.0, abs=1e-12)
    # R² = 1 − n·c² / Σ(meas − mean)²
    assert m["r2"] == pytest.approx(1.0 - 101 * 0.25 ** 2 / np.sum((meas - meas.mean()) ** 2), abs=1e-12)
    assert m["peak1_err_bw"] == pytest.approx(0.25, abs=1e-12)
    assert m["peak2_err_bw"] == pytest.approx(0.25, abs=1e-12)


def test_scaled_curve_r2_below_r_squared_and_peak_errors():
    meas = _gait_like()
    sim = 1.5 * meas  # perfectly correlated but 50 % too large
    m = curve_metrics(sim, meas)
    assert m["r"] == pytest.approx(1.0, abs=1e-12)
    dev = meas - meas.mean()
    err = 0.5 * meas
    assert m["rmse_bw"] == pytest.approx(np.sqrt(np.mean(err ** 2)), rel=1e-12)
    assert m["r2"] == pytest.approx(1.0 - np.sum(err ** 2) / np.sum(dev ** 2), rel=1e-12)
    assert m["r2"] < m["r"] ** 2
    assert m["peak1_err_bw"] == pytest.approx(0.5 * meas[PCT <= 35].max(), rel=1e-12)
    assert m["peak2_err_bw"] == pytest.approx(0.5 * meas[(PCT >= 35) & (PCT <= 65)].max(), rel=1e-12)


def test_anticorrelated_and_mean_predictor():
    meas = _gait_like()
    m = curve_metrics(np.full(101, meas.mean()) + 1e-9 * (meas - meas.mean()), meas)
    assert m["r2"] == pytest.approx(0.0, abs=1e-6)
    m = curve_metrics(2 * meas.mean() - meas, meas)
    assert m["r"] == pytest.approx(-1.0, abs=1e-12)
    assert m["r2"] == pytest.approx(1.0 - 4.0, abs=1e-9)  # error = 2·dev -> 1 − 4


def test_bad_input():
    with pytest.raises(PhysinvInputError, match="same length"):
        curve_metrics(np.ones(101), np.ones(100))
    with pytest.raises(PhysinvInputError, match="NaN"):
        curve_metrics(np.r_[np.nan, np.ones(100)], np.ones(101))


def test_to_gait_cycle_interpolates_over_the_range():
    t = np.linspace(0.0, 1.2, 145)
    y = 3.0 * t + 1.0
    out = to_gait_cycle(t, y, 0.1, 1.1)
    assert out.shape == (101,)
    np.testing.assert_allclose(out, 3.0 * np.linspace(0.1, 1.1, 101) + 1.0, atol=1e-12)
    with pytest.raises(PhysinvInputError, match="do not cover"):
        to_gait_cycle(t, y, 0.0, 1.5)


def test_best_lag_finds_a_known_shift_and_is_zero_without_one():
    from physinv.validation.metrics import best_lag

    meas = _gait_like()
    later = 0.3 + 2.0 * np.exp(-((PCT - 23) / 6) ** 2) + 2.4 * np.exp(-((PCT - 53) / 6) ** 2)
    d = best_lag(meas, later)  # the "measurement" 3 % later than the "simulation"
    assert d["lag_pct"] == pytest.approx(3.0, abs=0.05)
    assert d["r_at_lag"] > 0.9999 > d["r_at_zero"]
    assert best_lag(meas, meas)["lag_pct"] == 0.0
    assert best_lag(later, meas)["lag_pct"] == pytest.approx(-3.0, abs=0.05)
