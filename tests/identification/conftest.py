"""Shared test systems for the identification tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from identification import burst_signals

TS = 1 / 60


def activation_like(u: np.ndarray) -> np.ndarray:
    """Activation-like system y(i+1) = y(i) + (u(i) - y(i)) (0.3 + 0.5 u(i)), at rest at u[..., 0]."""
    y = np.empty_like(u)
    y[..., 0] = u[..., 0]
    for i in range(u.shape[-1] - 1):  # the recursion is sequential; vectorized over signals
        y[..., i + 1] = y[..., i] + (u[..., i] - y[..., i]) * (0.3 + 0.5 * u[..., i])
    return y


@pytest.fixture
def nonlinear_system() -> Callable[[np.ndarray], np.ndarray]:
    return activation_like


@pytest.fixture
def bursts() -> np.ndarray:
    """Twenty 10-s burst signals at 60 Hz."""
    return burst_signals(20, 600, TS, rng=0)


@pytest.fixture
def white_input() -> np.ndarray:
    return np.random.default_rng(42).uniform(size=(4, 300))
