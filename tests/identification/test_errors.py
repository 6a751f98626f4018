"""Bad inputs raise IdentificationError naming the argument, for both estimators."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from identification import ARX, IdentificationError, OutputError, fit_arx, fit_output_error

TS = 0.01
U = np.random.default_rng(0).uniform(size=(2, 50))
Y = 0.5 * U


def arx(**kw: object) -> Callable[..., object]:
    return lambda u, y: ARX(ts=TS, **kw).fit(u, y)


def oe(**kw: object) -> Callable[..., object]:
    return lambda u, y: OutputError(ts=TS, **kw).fit(u, y)


FITTERS = [arx, oe]


def with_nan(x: np.ndarray) -> np.ndarray:
    x = x.copy()
    x[1, 3] = np.nan
    return x


@pytest.mark.parametrize("make", FITTERS)
@pytest.mark.parametrize(
    ("u", "y", "pattern"),
    [
        (with_nan(U), Y, r"u must be finite.*index \(1, 3\)"),
        (U, with_nan(Y) * np.inf, "y must be finite"),
        ([], Y, "u is empty"),
        (U, np.zeros((2, 0)), "y is empty"),
        (np.full((2, 50), 0.3), Y, "u is constant"),
        (U, Y[:, :40], r"signal 0 has len\(u\)=50 and len\(y\)=40"),
        (U, Y[:1], "same number of signals"),
        (U[None], Y[None], r"got shape \(1, 2, 50\)"),
        (3.0, 1.0, "u must have at least 1 dimension"),
        (U[:, :1], Y[:, :1], "at least 2 samples"),
        ([U[0], U[1, :10]], [Y[0], Y[1, :9]], r"signal 1 has len\(u\)=10 and len\(y\)=9"),
    ],
)
def test_bad_data(make: Callable, u: object, y: object, pattern: str) -> None:
    with pytest.raises(IdentificationError, match=pattern):
        make()(u, y)


@pytest.mark.parametrize("make", FITTERS)
@pytest.mark.parametrize(
    ("kw", "pattern"),
    [
        ({"order": 0}, r"order must be an integer in \[1, 4\]; got 0"),
        ({"order": 5}, r"order must be an integer in \[1, 4\]; got 5"),
        ({"order": 1.5}, "order must be an integer"),
        (
            {"order": 1, "numerator_order": 2},
            r"numerator_order must be an integer in \[0, order=1\]; got 2",
        ),
        ({"order": 2, "numerator_order": -1}, "numerator_order"),
        ({"dc_gain": np.nan}, "dc_gain must be a finite number"),
    ],
)
def test_bad_settings(make: Callable, kw: dict, pattern: str) -> None:
    with pytest.raises(IdentificationError, match=pattern):
        make(**kw)(U, Y)


@pytest.mark.parametrize("bad_ts", [0.0, -0.01, np.inf, "fast"])
def test_bad_ts(bad_ts: object) -> None:
    with pytest.raises(IdentificationError, match="ts must be"):
        fit_arx(U, Y, order=1, ts=bad_ts)  # type: ignore[arg-type]
    with pytest.raises(IdentificationError, match="ts must be"):
        fit_output_error(U, Y, ts=bad_ts)  # type: ignore[arg-type]


def test_bad_oe_settings() -> None:
    with pytest.raises(IdentificationError, match="initial"):
        OutputError(ts=TS, initial="rest").fit(U, Y)  # type: ignore[arg-type]
    with pytest.raises(IdentificationError, match="method"):
        OutputError(ts=TS, method="dogbox").fit(U, Y)  # type: ignore[arg-type]
    with pytest.raises(IdentificationError, match="max_nfev"):
        OutputError(ts=TS, max_nfev=0).fit(U, Y)
    with pytest.raises(IdentificationError, match="init_model"):
        OutputError(ts=TS, order=2).fit(U, Y, init_model="arx")  # type: ignore[arg-type]


def test_error_is_value_error() -> None:
    assert issubclass(IdentificationError, ValueError)


def test_keyword_only_constructors() -> None:
    with pytest.raises(TypeError):
        ARX(1, ts=TS)  # type: ignore[misc]
    with pytest.raises(TypeError):
        OutputError(1, ts=TS)  # type: ignore[misc]
