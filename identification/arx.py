"""ARX estimation: one-step-ahead linear least squares, with exact linear equality constraints.

The model ``C(q) y = D(q) u`` (see :mod:`identification.models`) is written as the linear
regression ``y(i) = phi(i) @ theta`` with the coefficient vector (documented parameter order)

    theta = [c1, ..., cn, d0, ..., dm]
    phi(i) = [-y(i-1), ..., -y(i-n), u(i-d), ..., u(i-n)],   d = n - m,

over the samples ``i = n, ..., T-1`` of every signal. Equality constraints ``A_eq @ theta = b_eq``
(and the DC gain constraint ``D(1) / C(1) = dc_gain``, the row ``[-g]*n + [1]*(m+1)`` with
right-hand side ``g``) are eliminated exactly by the null-space method: ``theta = theta_p + N z``
with ``A theta_p = b`` and ``A N = 0``, so the constraint holds to rounding error (~1e-15).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._checks import SignalInput, as_signal_pairs, check_gain, check_orders, check_ts
from ._parametrization import dc_gain_row, theta_to_model
from .errors import IdentificationError
from .models import LinearModel

__all__ = ["ARX", "fit_arx", "regression_matrix"]


def regression_matrix(
    u: np.ndarray, y: np.ndarray, order: int, numerator_order: int
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(Phi, Y)`` of the one-step-ahead regression for one signal pair (1-D arrays).

    ``Phi`` has shape ``(T - n, n + m + 1)`` with rows ``phi(i)``, ``i = n..T-1`` (module docstring).
    """
    n, m = order, numerator_order
    d, t = n - m, y.shape[-1]
    cols = [-y[n - k : t - k] for k in range(1, n + 1)]
    cols += [u[n - lag : t - lag] for lag in range(d, n + 1)]
    return np.column_stack(cols), y[n:]


def _constraints(
    n: int, m: int, dc_gain: float | None, a_eq: ArrayLike | None, b_eq: ArrayLike | None
) -> tuple[np.ndarray, np.ndarray]:
    p = n + m + 1
    rows: list[np.ndarray] = []
    rhs: list[np.ndarray] = []
    if (a_eq is None) != (b_eq is None):
        raise IdentificationError(
            "A_eq and b_eq must be given together (A_eq @ theta = b_eq); got only "
            f"{'A_eq' if b_eq is None else 'b_eq'}."
        )
    if a_eq is not None:
        a = np.atleast_2d(np.asarray(a_eq, dtype=float))
        b = np.atleast_1d(np.asarray(b_eq, dtype=float))
        if a.ndim != 2 or a.shape[1] != p:
            raise IdentificationError(
                f"A_eq must have shape (r, {p}) for theta = [c1..c{n}, d0..d{m}]; got shape {a.shape}."
            )
        if b.shape != (a.shape[0],):
            raise IdentificationError(
                f"b_eq must have shape ({a.shape[0]},) to match A_eq; got shape {b.shape}."
            )
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise IdentificationError("A_eq and b_eq must be finite; they hold NaN or inf.")
        rows.append(a)
        rhs.append(b)
    if dc_gain is not None:
        row, s = dc_gain_row(n, m, dc_gain)
        rows.append(row[None, :])
        rhs.append(np.array([s]))
    if not rows:
        return np.zeros((0, p)), np.zeros(0)
    return np.vstack(rows), np.concatenate(rhs)


def constrained_lstsq(
    phi: np.ndarray, target: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, int]:
    """Minimize ``||phi @ theta - target||`` subject to ``a @ theta = b`` (null-space method).

    Returns ``(theta, rank)`` where ``rank`` is the numerical rank of the reduced regression;
    a rank-deficient problem gets the minimum-norm solution in the free directions.
    """
    p = phi.shape[1]
    if a.shape[0] == 0:
        theta_p, basis = np.zeros(p), np.eye(p)
    else:
        theta_p = np.linalg.lstsq(a, b, rcond=None)[0]
        if np.linalg.norm(a @ theta_p - b) > 1e-9 * (1.0 + np.linalg.norm(b)):
            raise IdentificationError(
                f"the equality constraints are inconsistent: no theta satisfies A_eq @ theta = b_eq "
                f"(least-squares residual {np.linalg.norm(a @ theta_p - b):.3g}). Remove the "
                "conflicting rows (note dc_gain adds one row)."
            )
        from scipy import linalg

        basis = linalg.null_space(a)
    if basis.shape[1] == 0:
        return theta_p, 0
    z, _, rank, _ = np.linalg.lstsq(phi @ basis, target - phi @ theta_p, rcond=None)
    theta = theta_p + basis @ z
    if a.shape[0]:
        theta -= np.linalg.lstsq(a, a @ theta - b, rcond=None)[0]  # polish onto the constraint
    return theta, int(rank)


class ARX:
    """One-step-ahead least-squares (ARX) estimator of ``C(q) y = D(q) u``.

    Parameters (keyword-only)
    -------------------------
    order
        Model order ``n`` (1 to 4).
    numerator_order
        Numerator degree ``m`` (0 to ``order``); ``None`` means ``m = order`` (feedthrough allowed).
    dc_gain
        If given, the fitted model satisfies ``D(1) / C(1) = dc_gain`` exactly.
    A_eq, b_eq
        Optional extra linear equality constraints ``A_eq @ theta = b_eq`` on
        ``theta = [c1, ..., cn, d0, ..., dm]`` (``A_eq`` shape ``(r, n + m + 1)``).
    ts
        Sample period (s), required: it is part of the fitted model.

    Attributes (after :meth:`fit`)
    ------------------------------
    model_ : LinearModel
    theta_ : numpy.ndarray, the coefficient vector ``[c1..cn, d0..dm]``
    residual_rms_ : float, RMS one-step-ahead prediction error on the fit data
    rank_ : int, numerical rank of the reduced regression (less than the number of free
        parameters when the data cannot distinguish them; the minimum-norm solution is returned)
    n_samples_ : int, number of regression rows used
    """

    def __init__(
        self,
        *,
        order: int = 1,
        numerator_order: int | None = None,
        dc_gain: float | None = None,
        A_eq: ArrayLike | None = None,  # noqa: N803 - the usual name of the constraint matrix
        b_eq: ArrayLike | None = None,
        ts: float,
    ) -> None:
        self.order = order
        self.numerator_order = numerator_order
        self.dc_gain = dc_gain
        self.A_eq = A_eq
        self.b_eq = b_eq
        self.ts = ts

    def fit(self, u: SignalInput, y: SignalInput) -> ARX:
        """Fit to one or many signal pairs.

        ``u`` and ``y`` are each of shape ``(T,)`` or ``(S, T)``, or lists of 1-D arrays of
        possibly different lengths (paired element by element). Returns ``self``.
        """
        n, m = check_orders(self.order, self.numerator_order)
        ts = check_ts(self.ts)
        gain = check_gain(self.dc_gain)
        a, b = _constraints(n, m, gain, self.A_eq, self.b_eq)
        us, ys = as_signal_pairs(u, y, min_length=n + 1)
        blocks = [regression_matrix(uk, yk, n, m) for uk, yk in zip(us, ys, strict=True)]
        phi = np.vstack([blk[0] for blk in blocks])
        target = np.concatenate([blk[1] for blk in blocks])
        theta, rank = constrained_lstsq(phi, target, a, b)
        self.theta_ = theta
        self.rank_ = rank
        self.model_ = theta_to_model(theta, n, m, ts)
        self.residual_rms_ = float(np.sqrt(np.mean((target - phi @ theta) ** 2)))
        self.n_samples_ = int(target.size)
        return self

    def __repr__(self) -> str:
        return (
            f"ARX(order={self.order!r}, numerator_order={self.numerator_order!r}, "
            f"dc_gain={self.dc_gain!r}, ts={self.ts!r})"
        )


def fit_arx(
    u: SignalInput,
    y: SignalInput,
    *,
    order: int,
    numerator_order: int | None = None,
    dc_gain: float | None = None,
    ts: float,
) -> LinearModel:
    """One-shot :class:`ARX` fit; returns the fitted :class:`LinearModel`.

    >>> import numpy as np
    >>> true = LinearModel([0.557], [1, -0.443], ts=1 / 60)
    >>> u = np.random.default_rng(0).uniform(size=200)
    >>> fit_arx(u, true.simulate(u), order=1, numerator_order=0, dc_gain=1.0, ts=1 / 60)
    LinearModel(0.557 / (q - 0.443), ts=0.01667 s)
    """
    est = ARX(order=order, numerator_order=numerator_order, dc_gain=dc_gain, ts=ts)
    return est.fit(u, y).model_
