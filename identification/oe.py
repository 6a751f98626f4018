"""Output-error estimation: minimize the *simulation* error of ``C(q) y = D(q) u``.

The cost is ``sum_i (y(i) - yhat(i, theta))^2`` over all signals, where ``yhat`` is the free
simulation of the model from the input alone (not a one-step-ahead prediction). It is minimized
with :func:`scipy.optimize.least_squares` (analytic Jacobian from filtered sensitivities),
started from the :class:`~identification.arx.ARX` fit of the same structure.

The DC gain constraint ``D(1) / C(1) = dc_gain`` holds exactly by parametrization: the last
numerator coefficient is eliminated, ``dm = g * C(1) - (d0 + ... + d_{m-1})``.
Stability is checked, not enforced: an unstable ARX start is reflected into the unit circle,
and an unstable optimum is reported (``stable_ = False``, ``success_ = False``, a warning).
"""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np

from ._batch import group_by_length
from ._checks import SignalInput, as_signal_pairs, check_gain, check_orders, check_ts
from ._parametrization import model_to_theta, theta_to_model
from .arx import ARX
from .errors import IdentificationError
from .models import InitialCondition, LinearModel

__all__ = ["OutputError", "fit_output_error"]


class _Parametrization:
    """Affine map ``theta_full = M @ x + v`` that builds the DC gain constraint in."""

    def __init__(self, n: int, m: int, gain: float | None) -> None:
        p = n + m + 1
        if gain is None:
            self.M, self.v = np.eye(p), np.zeros(p)
        else:
            last = np.concatenate([np.full(n, gain), -np.ones(m)])
            self.M = np.vstack([np.eye(p - 1), last[None, :]])
            self.v = np.zeros(p)
            self.v[-1] = gain

    def full(self, x: np.ndarray) -> np.ndarray:
        return self.M @ x + self.v

    def free(self, theta: np.ndarray) -> np.ndarray:
        return theta[: self.M.shape[1]].copy()


def _shift(x: np.ndarray, lag: int) -> np.ndarray:
    """``out[..., i] = x[..., i - lag]`` with zeros for ``i < lag``."""
    if lag == 0:
        return x
    out = np.zeros_like(x)
    out[..., lag:] = x[..., :-lag]
    return out


def _simulate_with_jacobian(
    theta: np.ndarray, n: int, m: int, u: np.ndarray, steady: bool, want_jac: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """Simulate ``(S, T)`` inputs; optionally return ``d yhat / d theta_full`` of shape (S, T, p).

    The model at rest at ``u_r`` (``u[:, 0]`` if steady, else 0) responds as
    ``yhat = dc * u_r + G(q) (u - u_r)`` with zero initial state, so the sensitivities follow from
    filtering by ``1 / C``: ``d/dc_k = -q^-k z / C`` and ``d/dd_j = q^-(d+j) w / C``.
    """
    from scipy import signal  # here: importing scipy.signal costs ~0.5 s (it loads scipy.stats)

    a = np.concatenate([[1.0], theta[:n]])
    b = np.concatenate([np.zeros(n - m), theta[n:]])
    c1 = a.sum()
    u_r = u[:, :1] if steady else np.zeros((u.shape[0], 1))
    w = u - u_r
    z = signal.lfilter(b, a, w, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        dc = theta[n:].sum() / c1
    yhat = z + dc * u_r if steady else z
    if not want_jac:
        return yhat, None
    zf = signal.lfilter([1.0], a, z, axis=-1)
    wf = signal.lfilter([1.0], a, w, axis=-1)
    cols = [-_shift(zf, k) - (dc / c1) * u_r for k in range(1, n + 1)]
    cols += [_shift(wf, n - m + j) + u_r / c1 for j in range(m + 1)]
    return yhat, np.stack(cols, axis=-1)


def _stabilized(model: LinearModel, gain: float | None) -> LinearModel:
    """Reflect poles outside the unit circle inside (|p| -> 1/|p|, capped at 0.99); keep the DC gain."""
    if model.is_stable:
        return model
    p = np.atleast_1d(model.poles).astype(complex)
    mag = np.abs(p)
    p = np.where(mag >= 1.0, p / mag * np.minimum(1.0 / np.maximum(mag, 1e-300), 0.99), p)
    den = np.real(np.poly(p))
    num = model.numerator.copy()
    if gain is not None:
        num[-1] += gain * den.sum() - num.sum()
    return LinearModel(num, den, ts=model.ts)


class OutputError:
    """Output-error (simulation-error) estimator of ``C(q) y = D(q) u``.

    Parameters (keyword-only)
    -------------------------
    order
        Model order ``n`` (1 to 4).
    numerator_order
        Numerator degree ``m`` (0 to ``order``); ``None`` means ``m = order`` (feedthrough).
    dc_gain
        Exact DC gain constraint (default 1.0); ``None`` leaves the gain free.
    ts
        Sample period (s), required.
    initial
        Initial condition of the simulation (see :meth:`LinearModel.simulate`), default "steady".
    max_nfev
        Maximum number of cost evaluations of ``least_squares``.
    method
        ``"trf"`` (default; robust to steps into unstable regions) or ``"lm"``.
    tol
        ``ftol``, ``xtol`` and ``gtol`` of ``least_squares``.

    Attributes (after :meth:`fit`)
    ------------------------------
    model_ : LinearModel, the optimum
    init_model_ : LinearModel, the starting model (ARX fit, stabilized if needed, or the given one)
    rms_ : float, RMS simulation error on the fit data
    nfev_, njev_ : int, evaluations used
    success_ : bool, optimizer converged and the optimum is stable
    stable_ : bool, the optimum is stable
    message_ : str, the optimizer message (plus a note when the optimum is unstable)
    """

    def __init__(
        self,
        *,
        order: int = 1,
        numerator_order: int | None = None,
        dc_gain: float | None = 1.0,
        ts: float,
        initial: InitialCondition = "steady",
        max_nfev: int = 200,
        method: Literal["trf", "lm"] = "trf",
        tol: float = 1e-10,
    ) -> None:
        self.order = order
        self.numerator_order = numerator_order
        self.dc_gain = dc_gain
        self.ts = ts
        self.initial = initial
        self.max_nfev = max_nfev
        self.method = method
        self.tol = tol

    def _check_settings(self) -> None:
        if self.initial not in ("steady", "zero"):
            raise IdentificationError(f"initial must be 'steady' or 'zero'; got {self.initial!r}.")
        if self.method not in ("trf", "lm"):
            raise IdentificationError(f"method must be 'trf' or 'lm'; got {self.method!r}.")
        if not isinstance(self.max_nfev, (int, np.integer)) or self.max_nfev < 1:
            raise IdentificationError(f"max_nfev must be a positive integer; got {self.max_nfev!r}.")
        if not (isinstance(self.tol, (int, float)) and 0.0 < self.tol < 1.0):
            raise IdentificationError(f"tol must be a number in (0, 1); got {self.tol!r}.")

    def fit(
        self, u: SignalInput, y: SignalInput, *, init_model: LinearModel | None = None
    ) -> OutputError:
        """Fit to one or many signal pairs (shapes as in :meth:`ARX.fit`); returns ``self``.

        ``init_model`` (same order and numerator order) replaces the ARX starting point; with a
        DC gain constraint its last numerator coefficient is recomputed to satisfy it.
        """
        n, m = check_orders(self.order, self.numerator_order)
        ts = check_ts(self.ts)
        gain = check_gain(self.dc_gain)
        self._check_settings()
        us, ys = as_signal_pairs(u, y, min_length=n + 1)
        if init_model is None:
            start = ARX(order=n, numerator_order=m, dc_gain=gain, ts=ts).fit(us, ys).model_
        elif not isinstance(init_model, LinearModel) or (
            init_model.order,
            init_model.numerator_order,
        ) != (n, m):
            raise IdentificationError(
                f"init_model must be a LinearModel of order {n} and numerator_order {m}; got "
                f"{init_model!r}."
            )
        else:
            start = init_model
        start = _stabilized(start, gain)
        par = _Parametrization(n, m, gain)
        groups = group_by_length(us, ys)
        steady = self.initial == "steady"
        n_total = sum(yk.size for yk in ys)

        def residuals(x: np.ndarray) -> np.ndarray:
            theta = par.full(x)
            return np.concatenate(
                [
                    (_simulate_with_jacobian(theta, n, m, ug, steady, False)[0] - yg).ravel()
                    for ug, yg in groups
                ]
            )

        def jacobian(x: np.ndarray) -> np.ndarray:
            theta = par.full(x)
            jac = [_simulate_with_jacobian(theta, n, m, ug, steady, True)[1] for ug, _ in groups]
            return np.concatenate([j.reshape(-1, j.shape[-1]) for j in jac]) @ par.M

        x0 = par.free(model_to_theta(start))
        if n_total < x0.size:
            raise IdentificationError(
                f"y holds {n_total} samples in total, fewer than the {x0.size} free parameters; "
                "pass more data or a lower order."
            )
        from scipy import optimize

        result = optimize.least_squares(
            residuals,
            x0,
            jac=jacobian,
            method=self.method,
            max_nfev=int(self.max_nfev),
            ftol=self.tol,
            xtol=self.tol,
            gtol=self.tol,
        )
        theta = par.full(result.x)
        self.init_model_ = start
        self.model_ = theta_to_model(theta, n, m, ts)
        self.theta_ = theta
        self.rms_ = float(np.sqrt(np.mean(result.fun**2)))
        self.nfev_ = int(result.nfev)
        self.njev_ = int(result.njev) if result.njev is not None else 0
        self.stable_ = self.model_.is_stable
        self.success_ = bool(result.success) and self.stable_
        self.message_ = str(result.message)
        if not self.stable_:
            max_pole = float(np.max(np.abs(self.model_.poles)))
            self.message_ += f" The optimum is unstable (max |pole| = {max_pole:.4g})."
            warnings.warn(
                f"OutputError: the optimum is unstable (max |pole| = {max_pole:.4g}); try a lower "
                "order, a different numerator_order or more exciting data.",
                RuntimeWarning,
                stacklevel=2,
            )
        return self

    def __repr__(self) -> str:
        return (
            f"OutputError(order={self.order!r}, numerator_order={self.numerator_order!r}, "
            f"dc_gain={self.dc_gain!r}, ts={self.ts!r}, initial={self.initial!r})"
        )


def fit_output_error(
    u: SignalInput,
    y: SignalInput,
    *,
    order: int = 1,
    numerator_order: int | None = None,
    dc_gain: float | None = 1.0,
    ts: float,
    initial: InitialCondition = "steady",
    max_nfev: int = 200,
) -> LinearModel:
    """One-shot :class:`OutputError` fit; returns the fitted :class:`LinearModel`.

    Use the class when you need ``rms_``, ``success_`` or ``message_``.
    """
    est = OutputError(
        order=order,
        numerator_order=numerator_order,
        dc_gain=dc_gain,
        ts=ts,
        initial=initial,
        max_nfev=max_nfev,
    )
    return est.fit(u, y).model_
