"""The coefficient vector shared by the ARX and output-error estimators (private).

``theta = [c1, ..., cn, d0, ..., dm]`` for ``C(q) = q^n + c1 q^(n-1) + ... + cn`` and
``D(q) = d0 q^m + ... + dm``. The DC gain constraint ``D(1) / C(1) = g`` is the linear equation
``sum(d) - g * sum(c) = g``.
"""

from __future__ import annotations

import numpy as np

from .models import LinearModel


def theta_to_model(theta: np.ndarray, n: int, m: int, ts: float) -> LinearModel:
    """Build the model of coefficient vector ``theta`` (length ``n + m + 1``)."""
    return LinearModel(np.asarray(theta[n:]), np.concatenate([[1.0], theta[:n]]), ts=ts)


def model_to_theta(model: LinearModel) -> np.ndarray:
    """Inverse of :func:`theta_to_model`."""
    return np.concatenate([model.denominator[1:], model.numerator])


def dc_gain_row(n: int, m: int, gain: float) -> tuple[np.ndarray, float]:
    """Row ``r`` and right-hand side ``s`` with ``r @ theta = s`` iff ``dc_gain == gain``."""
    return np.concatenate([np.full(n, -gain), np.ones(m + 1)]), gain
