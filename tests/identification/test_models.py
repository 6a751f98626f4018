from __future__ import annotations

import json

import numpy as np
import pytest

from identification import IdentificationError, LinearModel

TS = 1 / 60
R1 = LinearModel([0.557], [1, -0.443], ts=TS)
R2 = LinearModel([0.623, -0.339], [1, -0.844, 0.129], ts=TS)


def recursion(model: LinearModel, u: np.ndarray, u_past: float, y_past: float) -> np.ndarray:
    """Hand-written difference equation with constant past inputs/outputs."""
    a, b = model.difference_equation()
    n = model.order
    up = np.concatenate([np.full(n, u_past), u])
    yp = np.concatenate([np.full(n, y_past), np.zeros(u.size)])
    for i in range(u.size):
        k = i + n
        yp[k] = sum(b[j] * up[k - j] for j in range(n + 1)) - sum(
            a[j] * yp[k - j] for j in range(1, n + 1)
        )
    return yp[n:]


def test_r1_structure() -> None:
    assert R1.order == 1 and R1.numerator_order == 0 and R1.delay == 1
    assert R1.poles == pytest.approx([0.443])
    assert R1.dc_gain == pytest.approx(1.0, abs=1e-12)
    assert R1.time_constants == pytest.approx([-TS / np.log(0.443)])
    assert R1.is_stable
    assert repr(R1) == "LinearModel(0.557 / (q - 0.443), ts=0.01667 s)"
    assert repr(R2) == "LinearModel((0.623 q - 0.339) / (q^2 - 0.844 q + 0.129), ts=0.01667 s)"


def test_r1_meaning() -> None:
    u = np.random.default_rng(0).uniform(size=50)
    y = R1.simulate(u, initial="zero")
    assert y[0] == 0.0
    np.testing.assert_allclose(y[1:], 0.443 * y[:-1] + 0.557 * u[:-1], atol=1e-15)


@pytest.mark.parametrize(
    "model",
    [
        R1,
        R2,
        LinearModel([0.2, 0.3], [1, -0.5], ts=0.01),
        LinearModel([0.1, 0.2, 0.1], [1, -1.0, 0.4], ts=0.01),
    ],
)
@pytest.mark.parametrize("initial", ["steady", "zero"])
def test_simulate_matches_recursion(model: LinearModel, initial: str) -> None:
    u = np.random.default_rng(1).uniform(size=80)
    u_past = u[0] if initial == "steady" else 0.0
    expected = recursion(model, u, u_past, model.dc_gain * u_past)
    np.testing.assert_allclose(model.simulate(u, initial=initial), expected, atol=1e-12)


def test_simulate_vectorized_over_signals() -> None:
    u = np.random.default_rng(2).uniform(size=(3, 40))
    y = R2.simulate(u)
    assert y.shape == u.shape
    for k in range(3):
        np.testing.assert_allclose(y[k], R2.simulate(u[k]), atol=1e-15)


@pytest.mark.parametrize("model", [R1, R2, LinearModel([0.2, 0.3], [1, -0.5], ts=0.01)])
def test_steady_constant_input_gives_constant_output(model: LinearModel) -> None:
    u = np.full((2, 30), [[0.3], [0.8]])
    y = model.simulate(u)
    np.testing.assert_allclose(y, model.dc_gain * u, atol=1e-13)


def test_y0_is_rest_level() -> None:
    u = np.random.default_rng(3).uniform(size=(2, 20))
    y = R1.simulate(u, y0=[0.2, 0.7])
    np.testing.assert_allclose(y[:, 0], [0.2, 0.7], atol=1e-15)
    np.testing.assert_allclose(y[:, 1], 0.443 * y[:, 0] + 0.557 * u[:, 0], atol=1e-15)
    # y0 = dc * u0 reproduces the steady initial condition
    np.testing.assert_allclose(R2.simulate(u, y0=R2.dc_gain * u[:, 0]), R2.simulate(u), atol=1e-14)


def test_step_response_and_difference_equation() -> None:
    s = R1.step_response(200)
    assert s[0] == 0.0
    assert s[-1] == pytest.approx(R1.dc_gain, abs=1e-12)
    a, b = R2.difference_equation()
    np.testing.assert_array_equal(a, [1, -0.844, 0.129])
    np.testing.assert_array_equal(b, [0, 0.623, -0.339])


def test_time_constants_complex_and_negative() -> None:
    osc = LinearModel([0.5], [1, -1.0, 0.5], ts=0.1)  # poles 0.5 +- 0.5j, |p| = 0.707
    assert np.iscomplexobj(osc.poles)
    np.testing.assert_allclose(osc.time_constants, -0.1 / np.log(np.sqrt(0.5)))
    neg = LinearModel([1.0], [1, 0.5], ts=0.1)
    assert neg.time_constants == pytest.approx([-0.1 / np.log(0.5)])
    assert LinearModel([1.0], [1, -1.0], ts=0.1).time_constants[0] == np.inf
    assert not LinearModel([1.0], [1, -1.5], ts=0.1).is_stable


def test_dict_round_trip() -> None:
    for model in (R1, R2, LinearModel([0.5], [1, -1.0, 0.5], ts=0.1)):
        d = json.loads(json.dumps(model.to_dict()))
        assert set(d) == {"order", "numerator", "denominator", "poles", "dc_gain", "ts"}
        assert LinearModel.from_dict(d) == model
    assert LinearModel([0.5], [1, -1.0, 0.5], ts=0.1).to_dict()["poles"]["imag"] == pytest.approx(
        [0.5, -0.5]
    )


def test_model_is_immutable_and_monic() -> None:
    m = LinearModel([1.0], [2.0, -1.0], ts=1.0)
    np.testing.assert_array_equal(m.denominator, [1.0, -0.5])
    np.testing.assert_array_equal(m.numerator, [0.5])
    with pytest.raises(ValueError):
        m.numerator[0] = 3.0
    with pytest.raises(AttributeError):
        m.ts = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (([1.0, 2.0, 3.0], [1, 0.5], 1.0), "numerator"),
        (([1.0], [0.0, 1.0], 1.0), "denominator"),
        (([np.nan], [1, 0.5], 1.0), "numerator"),
        (([1.0], [1, 0.5], -1.0), "ts"),
        (([], [1, 0.5], 1.0), "numerator"),
    ],
)
def test_bad_models(args: tuple, word: str) -> None:
    with pytest.raises(IdentificationError, match=word):
        LinearModel(*args)


def test_bad_simulate_inputs() -> None:
    with pytest.raises(IdentificationError, match="u must be finite"):
        R1.simulate([0.0, np.nan])
    with pytest.raises(IdentificationError, match="u is empty"):
        R1.simulate([])
    with pytest.raises(IdentificationError, match="initial"):
        R1.simulate([0.0, 1.0], initial="rest")  # type: ignore[arg-type]
    with pytest.raises(IdentificationError, match="y0"):
        R1.simulate(np.zeros((2, 5)), y0=[1.0, 2.0, 3.0])
    with pytest.raises(IdentificationError, match="q = 1"):
        LinearModel([1.0], [1, -1.0], ts=1.0).simulate([1.0, 2.0])
