from __future__ import annotations

import numpy as np
import pytest

from identification import IdentificationError, LineFit, fit_lines, linearize


def test_affine_functions_exact() -> None:
    x = np.linspace(0, 1, 21)
    rng = np.random.default_rng(0)
    v, w = rng.normal(size=(3, 4)), rng.normal(size=(3, 4)) * 100
    fit = fit_lines(x, v[..., None] + w[..., None] * x)
    assert isinstance(fit, LineFit) and fit.v.shape == (3, 4)
    np.testing.assert_allclose(fit.v, v, atol=1e-12)
    np.testing.assert_allclose(fit.w, w, atol=1e-12)
    np.testing.assert_allclose(fit.r2, 1.0, atol=1e-12)


def test_matches_polyfit_and_r2() -> None:
    x = np.linspace(0, 1, 11)
    y = np.random.default_rng(1).normal(size=(5, 11)) + 3 * x
    fit = fit_lines(x, y)
    for k in range(5):
        w, v = np.polyfit(x, y[k], 1)
        assert fit.v[k] == pytest.approx(v, abs=1e-12) and fit.w[k] == pytest.approx(w, abs=1e-12)
        res = y[k] - (v + w * x)
        assert fit.r2[k] == pytest.approx(1 - res @ res / np.sum((y[k] - y[k].mean()) ** 2), abs=1e-12)


def test_constant_function_has_r2_one() -> None:
    x = np.linspace(0, 1, 21)
    fit = fit_lines(x, np.array([np.full(21, 0.3), np.zeros(21)]))
    np.testing.assert_array_equal(fit.r2, [1.0, 1.0])
    np.testing.assert_allclose(fit.v, [0.3, 0.0], atol=1e-15)
    np.testing.assert_allclose(fit.w, 0.0, atol=1e-14)


def test_linearize() -> None:
    scale = np.arange(1.0, 7.0).reshape(2, 3)
    fit = linearize(lambda a: scale * a + 1.0)
    np.testing.assert_allclose(fit.w, scale, atol=1e-12)
    np.testing.assert_allclose(fit.v, 1.0, atol=1e-12)
    quad = linearize(lambda a: np.array([a**2]), 0.0, 1.0, 5)
    assert quad.r2[0] == pytest.approx(0.92, abs=0.001)


def test_bad_inputs() -> None:
    x = np.linspace(0, 1, 5)
    with pytest.raises(IdentificationError, match=r"y must have shape \(\.\.\., P\)"):
        fit_lines(x, np.zeros((3, 4)))
    with pytest.raises(IdentificationError, match="x must have shape"):
        fit_lines(np.zeros((2, 5)), np.zeros(5))
    with pytest.raises(IdentificationError, match="distinct"):
        fit_lines(np.ones(5), np.zeros(5))
    with pytest.raises(IdentificationError, match="y must be finite"):
        fit_lines(x, [0, 1, np.inf, 2, 3])
    with pytest.raises(IdentificationError, match="n_points"):
        linearize(lambda a: a, n_points=1)
    with pytest.raises(IdentificationError, match="one shape"):
        linearize(lambda a: np.zeros(1 + int(a > 0.5)))
