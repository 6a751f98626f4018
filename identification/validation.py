"""Validation of identified models by free simulation, and model order selection.

All measures compare the measured output ``y`` with the simulation ``yhat`` of the model driven
by ``u`` alone (initial condition "steady" by default), pooled over all samples of all signals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._batch import group_by_length
from ._checks import MAX_ORDER, SignalInput, as_signal_pairs, check_orders, check_ts
from .errors import IdentificationError
from .models import InitialCondition, LinearModel
from .oe import OutputError

__all__ = [
    "Candidate",
    "OrderSelection",
    "ValidationReport",
    "fit_percent",
    "select_order",
    "simulation_error",
    "validate",
]


def _errors(
    model: LinearModel, u: SignalInput, y: SignalInput, initial: InitialCondition
) -> tuple[np.ndarray, np.ndarray]:
    """Return the pooled ``(y, y - yhat)`` over all signals."""
    if not isinstance(model, LinearModel):
        raise IdentificationError(f"model must be a LinearModel; got {type(model).__name__}.")
    us, ys = as_signal_pairs(u, y, min_length=1, require_excitation=False)
    groups = group_by_length(us, ys)
    y_all = np.concatenate([yg.ravel() for _, yg in groups])
    err = np.concatenate([(yg - model.simulate(ug, initial=initial)).ravel() for ug, yg in groups])
    return y_all, err


def simulation_error(
    model: LinearModel, u: SignalInput, y: SignalInput, *, initial: InitialCondition = "steady"
) -> float:
    """RMS simulation error ``sqrt(mean((y - yhat)^2))`` over all samples of all signals."""
    _, err = _errors(model, u, y, initial)
    return float(np.sqrt(np.mean(err**2)))


def _fit_percent(y_all: np.ndarray, err: np.ndarray) -> float:
    spread = np.linalg.norm(y_all - y_all.mean())
    if spread == 0.0:
        raise IdentificationError(
            f"y is constant (value {y_all[0]:g}); the fit percentage 100 (1 - ||y - yhat|| / "
            "||y - mean(y)||) is undefined. Validate on data where the output varies."
        )
    return float(100.0 * (1.0 - np.linalg.norm(err) / spread))


def fit_percent(
    model: LinearModel, u: SignalInput, y: SignalInput, *, initial: InitialCondition = "steady"
) -> float:
    """Normalized fit ``100 (1 - ||y - yhat|| / ||y - mean(y)||)`` in percent (100 = perfect).

    Norms and the mean are taken over all samples of all signals pooled. Raises for a constant ``y``.
    """
    y_all, err = _errors(model, u, y, initial)
    return _fit_percent(y_all, err)


@dataclass(frozen=True)
class ValidationReport:
    """Simulation-error summary of a model on one data set.

    rms: RMS error; fit_percent: normalized fit (%); max_abs: largest absolute error.
    """

    rms: float
    fit_percent: float
    max_abs: float


def validate(
    model: LinearModel, u: SignalInput, y: SignalInput, *, initial: InitialCondition = "steady"
) -> ValidationReport:
    """Compute the :class:`ValidationReport` of ``model`` on ``(u, y)`` in one simulation."""
    y_all, err = _errors(model, u, y, initial)
    return ValidationReport(
        rms=float(np.sqrt(np.mean(err**2))),
        fit_percent=_fit_percent(y_all, err),
        max_abs=float(np.max(np.abs(err))),
    )


@dataclass(frozen=True)
class Candidate:
    """One fitted candidate of :func:`select_order`."""

    order: int
    numerator_order: int
    model: LinearModel
    fit_rms: float
    validation_rms: float
    stable: bool
    success: bool
    message: str


@dataclass(frozen=True)
class OrderSelection:
    """Result of :func:`select_order`: all candidates (by increasing order) and the preferred one."""

    candidates: tuple[Candidate, ...]
    preferred_index: int
    tolerance: float

    @property
    def preferred(self) -> Candidate:
        """The preferred candidate."""
        return self.candidates[self.preferred_index]

    @property
    def model(self) -> LinearModel:
        """The preferred model."""
        return self.preferred.model


def _check_orders(orders: Sequence[int]) -> list[int]:
    try:
        values = sorted({int(o) for o in orders})
    except (TypeError, ValueError):
        raise IdentificationError(f"orders must be a sequence of integers; got {orders!r}.") from None
    if not values:
        raise IdentificationError("orders is empty; pass e.g. orders=(1, 2).")
    for o in values:
        if not 1 <= o <= MAX_ORDER:
            raise IdentificationError(f"orders must lie in [1, {MAX_ORDER}]; got {list(orders)}.")
    return values


def select_order(
    u_fit: SignalInput,
    y_fit: SignalInput,
    u_val: SignalInput,
    y_val: SignalInput,
    *,
    orders: Sequence[int] = (1, 2),
    ts: float,
    dc_gain: float | None = 1.0,
    tolerance: float = 0.10,
    feedthrough: bool = True,
    initial: InitialCondition = "steady",
    max_nfev: int = 200,
) -> OrderSelection:
    """Fit an output-error model of each order and prefer the lowest one that is good enough.

    Each order ``n`` gets numerator order ``n`` (``feedthrough=True``, the estimators' default)
    or ``n - 1`` (one-sample delay, as in the models of Pipeleers et al. 2008). Models are fitted
    on ``(u_fit, y_fit)`` and simulated on the held-out ``(u_val, y_val)``.

    Rule: go through the orders from low to high, starting with the lowest as the preference. A
    higher order replaces the current preference if it is stable and either the preference is
    unstable or its validation RMS is below ``(1 - tolerance)`` times the validation RMS of the
    preference (default ``tolerance=0.10``: more than 10 % lower). So the lower order wins unless
    the higher one is clearly better; if every candidate is unstable the lowest order is kept.
    Check ``preferred.stable`` and ``preferred.success``.
    """
    values = _check_orders(orders)
    ts = check_ts(ts)
    if not (isinstance(tolerance, (int, float)) and 0.0 <= tolerance < 1.0):
        raise IdentificationError(f"tolerance must be a number in [0, 1); got {tolerance!r}.")
    candidates: list[Candidate] = []
    for n in values:
        n, m = check_orders(n, n if feedthrough else n - 1)
        est = OutputError(
            order=n, numerator_order=m, dc_gain=dc_gain, ts=ts, initial=initial, max_nfev=max_nfev
        ).fit(u_fit, y_fit)
        val_rms = simulation_error(est.model_, u_val, y_val, initial=initial)
        candidates.append(
            Candidate(n, m, est.model_, est.rms_, val_rms, est.stable_, est.success_, est.message_)
        )
    best = 0
    for k, cand in enumerate(candidates[1:], start=1):
        current = candidates[best]
        if cand.stable and (
            not current.stable or cand.validation_rms < (1.0 - tolerance) * current.validation_rms
        ):
            best = k
    return OrderSelection(tuple(candidates), best, float(tolerance))
