"""Discrete-time SISO linear models ``C(q) y = D(q) u`` in the forward shift operator ``q``.

``q`` shifts a signal one sample ahead: ``q y(i) = y(i + 1)``. With the monic denominator
``C(q) = q^n + c1 q^(n-1) + ... + cn`` and the numerator ``D(q) = d0 q^m + ... + dm`` (``m <= n``)
the model is the difference equation

    y(i) + c1 y(i-1) + ... + cn y(i-n) = d0 u(i-d) + d1 u(i-d-1) + ... + dm u(i-n),   d = n - m.

``d = 0`` (``m = n``) means direct feedthrough; ``d = 1`` is a one-sample delay.

>>> r1 = LinearModel([0.557], [1, -0.443], ts=1 / 60)
>>> r1
LinearModel(0.557 / (q - 0.443), ts=0.01667 s)
>>> round(r1.dc_gain, 12)
1.0
>>> r1.simulate([0.0, 1.0, 1.0]).round(4).tolist()
[0.0, 0.0, 0.557]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from ._checks import as_array, check_ts
from .errors import IdentificationError

__all__ = ["LinearModel"]

InitialCondition = Literal["steady", "zero"]


def _coefficients(values: ArrayLike, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise IdentificationError(
            f"{name} must be a non-empty 1-D list of coefficients in descending powers of q; "
            f"got shape {arr.shape}."
        )
    if not np.all(np.isfinite(arr)):
        raise IdentificationError(f"{name} must hold finite coefficients; got {arr.tolist()}.")
    return arr


@dataclass(frozen=True, eq=False, repr=False)
class LinearModel:
    """A discrete-time SISO model ``C(q) y = D(q) u`` (see the module docstring).

    Parameters
    ----------
    numerator
        Coefficients ``[d0, ..., dm]`` of ``D(q)`` in descending powers of ``q``.
        ``m = len(numerator) - 1`` is the structural numerator degree (leading zeros are kept).
    denominator
        Coefficients ``[1, c1, ..., cn]`` of ``C(q)`` in descending powers of ``q``;
        ``n = len(denominator) - 1`` is the model order. A non-monic denominator is made monic
        by dividing both polynomials by its leading coefficient (same model).
    ts
        Sample period in seconds.

    The coefficient arrays are stored read-only; models compare equal when their coefficients
    and ``ts`` are equal.
    """

    numerator: np.ndarray
    denominator: np.ndarray
    ts: float

    def __post_init__(self) -> None:
        num = _coefficients(self.numerator, "numerator")
        den = _coefficients(self.denominator, "denominator")
        if den[0] == 0.0:
            raise IdentificationError(
                f"denominator must have a nonzero leading coefficient (it is made monic); got "
                f"{den.tolist()}. Drop leading zeros: the order is len(denominator) - 1."
            )
        if num.size > den.size:
            raise IdentificationError(
                f"numerator degree must not exceed the denominator degree (a causal model): got "
                f"len(numerator)={num.size} > len(denominator)={den.size}. Pad the denominator "
                "or shorten the numerator."
            )
        num, den = num / den[0], den / den[0]
        num.flags.writeable = False
        den.flags.writeable = False
        object.__setattr__(self, "numerator", num)
        object.__setattr__(self, "denominator", den)
        object.__setattr__(self, "ts", check_ts(self.ts))

    # ----------------------------------------------------------------------------- structure
    @property
    def order(self) -> int:
        """Model order ``n`` (degree of the denominator)."""
        return self.denominator.size - 1

    @property
    def numerator_order(self) -> int:
        """Numerator degree ``m``; ``m == order`` means direct feedthrough."""
        return self.numerator.size - 1

    @property
    def delay(self) -> int:
        """Input delay ``d = order - numerator_order`` in samples."""
        return self.order - self.numerator_order

    def difference_equation(self) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(a, b)`` of the difference equation in the backward shift (scipy ``lfilter`` form).

        ``y(i) + a[1] y(i-1) + ... + a[n] y(i-n) = b[0] u(i) + b[1] u(i-1) + ... + b[n] u(i-n)``
        with ``a[0] = 1`` and ``len(a) == len(b) == n + 1``. The first ``delay`` entries of ``b``
        are zero, so ``b[delay:]`` equals the numerator: ``b[delay] u(i - delay)`` is the first
        input term.
        """
        b = np.concatenate([np.zeros(self.delay), self.numerator])
        return self.denominator.copy(), b

    # ------------------------------------------------------------------------------ analysis
    @property
    def poles(self) -> np.ndarray:
        """Roots of ``C(q)`` (``np.roots``; complex dtype only when a pole is complex)."""
        p = np.roots(self.denominator)
        return np.real_if_close(p, tol=1000) if p.size else p.astype(float)

    @property
    def time_constants(self) -> np.ndarray:
        """Time constants ``-ts / ln|p|`` (s), one per pole, in the order of :attr:`poles`.

        For a real pole in ``(0, 1)`` this is the time constant of the equivalent continuous-time
        first-order decay. For complex or negative poles it is the decay time constant of the
        envelope ``|p|^k`` of the (oscillating) mode. A pole at 0 gives 0 (dead-beat), ``|p| = 1``
        gives ``inf`` and unstable poles (``|p| > 1``) give negative values (growth time constants).
        """
        mag = np.abs(self.poles)
        with np.errstate(divide="ignore"):
            log_mag = np.log(mag)
            tau = np.where(log_mag == 0.0, np.inf, -self.ts / np.where(log_mag == 0.0, 1.0, log_mag))
        return np.asarray(tau, dtype=float)

    @property
    def dc_gain(self) -> float:
        """Static gain ``D(1) / C(1)``; ``inf`` (or ``nan`` if ``D(1) = 0``) for a pole at ``q = 1``."""
        num, den = float(np.sum(self.numerator)), float(np.sum(self.denominator))
        if den == 0.0:
            return float("nan") if num == 0.0 else float(np.copysign(np.inf, num))
        return num / den

    @property
    def is_stable(self) -> bool:
        """True when every pole lies strictly inside the unit circle."""
        return bool(np.all(np.abs(self.poles) < 1.0))

    # ---------------------------------------------------------------------------- simulation
    def simulate(
        self,
        u: ArrayLike,
        y0: ArrayLike | None = None,
        initial: InitialCondition = "steady",
    ) -> np.ndarray:
        """Simulate the model for one or many input signals (vectorized along the last axis).

        Parameters
        ----------
        u
            Input, shape ``(T,)`` or ``(S, T)`` (any leading shape works; time is the last axis).
        y0
            Rest output level before ``i = 0``, a scalar or an array of shape ``u.shape[:-1]``:
            past outputs equal ``y0`` and past inputs equal ``y0 / dc_gain`` (the input that holds
            the output at ``y0``). For a strictly proper model (no feedthrough) ``y[..., 0] == y0``.
            Given ``y0`` overrides ``initial``; it needs a finite nonzero DC gain.
        initial
            ``"steady"`` (default): the system is at rest at the first input value, i.e. past
            inputs equal ``u[..., 0]`` and past outputs equal ``dc_gain * u[..., 0]``, so a
            constant input gives a constant output. ``"zero"``: past inputs and outputs are 0.

        Returns
        -------
        numpy.ndarray
            Output ``y`` with the shape of ``u``.
        """
        u_arr = as_array(u, "u")
        a, b = self.difference_equation()
        if y0 is not None:
            u_rest = self._rest_input(y0, u_arr.shape[:-1])
        elif initial == "steady":
            u_rest = u_arr[..., 0]
        elif initial == "zero":
            u_rest = None
        else:
            raise IdentificationError(
                f"initial must be 'steady' or 'zero' (or pass y0); got {initial!r}."
            )
        if self.order == 0:
            return b[0] * u_arr
        from scipy import signal  # here: importing scipy.signal costs ~0.5 s (it loads scipy.stats)

        if u_rest is None:
            return signal.lfilter(b, a, u_arr, axis=-1)
        if np.sum(self.denominator) == 0.0:
            raise IdentificationError(
                f"initial='steady' (or y0) needs a model without a pole at q = 1; this model has "
                f"poles {np.round(self.poles, 6).tolist()}. Use initial='zero'."
            )
        zi = np.asarray(u_rest, dtype=float)[..., None] * signal.lfilter_zi(b, a)
        y, _ = signal.lfilter(b, a, u_arr, axis=-1, zi=zi)
        return y

    def _rest_input(self, y0: ArrayLike, batch_shape: tuple[int, ...]) -> np.ndarray:
        y0_arr = np.asarray(y0, dtype=float)
        if not np.all(np.isfinite(y0_arr)):
            raise IdentificationError(f"y0 must be finite; got {y0_arr.tolist()}.")
        try:
            y0_arr = np.broadcast_to(y0_arr, batch_shape)
        except ValueError:
            raise IdentificationError(
                f"y0 must be a scalar or have shape u.shape[:-1] = {batch_shape}; got shape "
                f"{y0_arr.shape}."
            ) from None
        g = self.dc_gain
        if not np.isfinite(g) or g == 0.0:
            raise IdentificationError(
                f"y0 needs a model with a finite nonzero DC gain; this model has dc_gain={g}. "
                "Use initial='zero' or initial='steady'."
            )
        return y0_arr / g

    def step_response(self, n_samples: int) -> np.ndarray:
        """Response to a unit step ``u(i) = 1`` for ``i >= 0`` from zero initial conditions."""
        if not isinstance(n_samples, (int, np.integer)) or isinstance(n_samples, bool) or n_samples < 1:
            raise IdentificationError(f"n_samples must be a positive integer; got {n_samples!r}.")
        return self.simulate(np.ones(int(n_samples)), initial="zero")

    # --------------------------------------------------------------------------- conversion
    def to_dict(self) -> dict[str, Any]:
        """Plain-Python description (JSON-serializable).

        Keys: ``order``, ``numerator``, ``denominator``, ``poles``, ``dc_gain``, ``ts``.
        ``poles`` is a list of floats when all poles are real, otherwise a dict
        ``{"real": [...], "imag": [...]}``.
        """
        p = self.poles
        poles: list[float] | dict[str, list[float]]
        if np.iscomplexobj(p):
            poles = {"real": p.real.tolist(), "imag": p.imag.tolist()}
        else:
            poles = p.tolist()
        return {
            "order": self.order,
            "numerator": self.numerator.tolist(),
            "denominator": self.denominator.tolist(),
            "poles": poles,
            "dc_gain": self.dc_gain,
            "ts": self.ts,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LinearModel:
        """Rebuild a model from :meth:`to_dict` output (only numerator, denominator and ts are read)."""
        missing = [k for k in ("numerator", "denominator", "ts") if k not in data]
        if missing:
            raise IdentificationError(
                f"data must contain the keys 'numerator', 'denominator' and 'ts'; missing {missing}."
            )
        return cls(data["numerator"], data["denominator"], ts=data["ts"])

    # ------------------------------------------------------------------------------- dunder
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LinearModel):
            return NotImplemented
        return (
            self.ts == other.ts
            and np.array_equal(self.numerator, other.numerator)
            and np.array_equal(self.denominator, other.denominator)
        )

    def __hash__(self) -> int:
        return hash((self.ts, self.numerator.tobytes(), self.denominator.tobytes()))

    def __repr__(self) -> str:
        num = _poly_str(self.numerator)
        if self.order == 0:
            body = num
        else:
            den = _poly_str(self.denominator)
            num = f"({num})" if _n_terms(self.numerator) > 1 else num
            den = f"({den})" if _n_terms(self.denominator) > 1 else den
            body = f"{num} / {den}"
        return f"LinearModel({body}, ts={self.ts:.4g} s)"


def _n_terms(coeffs: np.ndarray) -> int:
    return max(1, int(np.count_nonzero(coeffs)))


def _poly_str(coeffs: np.ndarray) -> str:
    """Format a polynomial in q, e.g. ``0.623 q - 0.339`` or ``q^2 - 0.844 q + 0.129``."""
    deg = coeffs.size - 1
    terms: list[str] = []
    for k, c in enumerate(coeffs):
        if c == 0.0:
            continue
        power = deg - k
        mag = abs(c)
        mono = "" if power == 0 else ("q" if power == 1 else f"q^{power}")
        text = mono if mono and f"{mag:.4g}" == "1" else f"{mag:.4g} {mono}".strip()
        sign = "-" if c < 0 else "+"
        terms.append(
            text if not terms and sign == "+" else (f"-{text}" if not terms else f"{sign} {text}")
        )
    return " ".join(terms) if terms else "0"
