"""Input checks shared by the estimators (private).

Every check raises :class:`~identification.errors.IdentificationError` with a message that names
the argument, the expected and the actual value or shape, and what to do.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .errors import IdentificationError

#: Highest model order the estimators accept. Higher orders are badly conditioned in the
#: coefficient parametrization and are not needed for the global linear approximations this
#: package is made for.
MAX_ORDER = 4

SignalInput = ArrayLike | Sequence[ArrayLike]


def check_ts(ts: float) -> float:
    """Return ``ts`` as a float, checking that it is a finite positive sample period (s)."""
    try:
        value = float(ts)
    except (TypeError, ValueError):
        raise IdentificationError(
            f"ts must be a positive sample period in seconds (a number); got {ts!r}."
        ) from None
    if not np.isfinite(value) or value <= 0.0:
        raise IdentificationError(
            f"ts must be a finite positive sample period in seconds; got {value!r}. "
            "Pass e.g. ts=1/60 for 60 Hz data."
        )
    return value


def check_orders(order: int, numerator_order: int | None) -> tuple[int, int]:
    """Return ``(n, m)`` after checking ``1 <= n <= MAX_ORDER`` and ``0 <= m <= n``.

    ``numerator_order=None`` means ``m = n`` (direct feedthrough allowed).
    """
    n = _as_int(order, "order")
    if not 1 <= n <= MAX_ORDER:
        raise IdentificationError(
            f"order must be an integer in [1, {MAX_ORDER}]; got {n}. "
            "Use order=1 or 2 for activation-like dynamics."
        )
    m = n if numerator_order is None else _as_int(numerator_order, "numerator_order")
    if not 0 <= m <= n:
        raise IdentificationError(
            f"numerator_order must be an integer in [0, order={n}]; got {m}. "
            "numerator_order=order allows direct feedthrough, order-1 gives a one-sample delay."
        )
    return n, m


def check_gain(dc_gain: float | None, name: str = "dc_gain") -> float | None:
    """Return ``dc_gain`` as a float (or None), checking that it is finite."""
    if dc_gain is None:
        return None
    try:
        g = float(dc_gain)
    except (TypeError, ValueError):
        raise IdentificationError(f"{name} must be a finite number or None; got {dc_gain!r}.") from None
    if not np.isfinite(g):
        raise IdentificationError(f"{name} must be a finite number or None; got {g!r}.")
    return g


def _as_int(value: object, name: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise IdentificationError(f"{name} must be an integer; got {value!r} ({type(value).__name__}).")
    return int(value)


def check_finite(x: np.ndarray, name: str) -> None:
    """Raise if ``x`` holds NaN or inf, naming the first bad position."""
    bad = ~np.isfinite(x)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise IdentificationError(
            f"{name} must be finite; it holds {int(bad.sum())} NaN/inf value(s), the first at index "
            f"{where if len(where) > 1 else where[0]}. Remove or interpolate them before identification."
        )


def as_array(x: ArrayLike, name: str, *, min_ndim: int = 1) -> np.ndarray:
    """Return ``x`` as a finite float array with at least ``min_ndim`` dimensions and no empty axis."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise IdentificationError(f"{name} must be a numeric array; got {type(x).__name__}.") from None
    if arr.ndim < min_ndim:
        raise IdentificationError(
            f"{name} must have at least {min_ndim} dimension(s) (time on the last axis); "
            f"got shape {arr.shape}."
        )
    if arr.size == 0:
        raise IdentificationError(f"{name} is empty (shape {arr.shape}); pass at least one sample.")
    check_finite(arr, name)
    return arr


def as_signal_list(x: SignalInput, name: str) -> list[np.ndarray]:
    """Normalize one or many signals to a list of finite 1-D float arrays.

    Accepts an array of shape ``(T,)`` (one signal), ``(S, T)`` (S signals, time on axis 1) or a
    list/tuple of 1-D arrays of possibly different lengths.
    """
    if isinstance(x, (list, tuple)) and len(x) > 0 and all(np.ndim(s) == 1 for s in x):
        return [as_array(s, f"{name}[{k}]") for k, s in enumerate(x)]
    arr = as_array(x, name)
    if arr.ndim == 1:
        return [arr]
    if arr.ndim == 2:
        return [arr[k] for k in range(arr.shape[0])]
    raise IdentificationError(
        f"{name} must be one signal of shape (T,), several of shape (S, T) or a list of 1-D arrays; "
        f"got shape {arr.shape}."
    )


def as_signal_pairs(
    u: SignalInput, y: SignalInput, *, min_length: int = 2, require_excitation: bool = True
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Normalize paired input/output signals.

    Checks the signal counts, the per-signal lengths and (optionally) that ``u`` varies in time.
    """
    us = as_signal_list(u, "u")
    ys = as_signal_list(y, "y")
    if len(us) != len(ys):
        raise IdentificationError(
            f"u and y must hold the same number of signals; got {len(us)} input and {len(ys)} output "
            "signal(s). Pass matching (S, T) arrays or lists of equal length."
        )
    for k, (uk, yk) in enumerate(zip(us, ys, strict=True)):
        if uk.shape != yk.shape:
            raise IdentificationError(
                f"u and y must have the same length per signal; signal {k} has len(u)={uk.shape[-1]} "
                f"and len(y)={yk.shape[-1]}. Trim or resample them to a common time grid."
            )
        if uk.shape[-1] < min_length:
            raise IdentificationError(
                f"each signal must have at least {min_length} samples for this model order; signal {k} "
                f"has {uk.shape[-1]}. Use longer signals or a lower order."
            )
    if require_excitation and all(np.ptp(uk) == 0.0 for uk in us):
        raise IdentificationError(
            f"u is constant in time in every signal (first value {us[0][0]:g}) and cannot excite the "
            "model; "
            "use inputs that vary in time, e.g. identification.burst_signals(...)."
        )
    return us, ys
