"""Excitation signals for identification experiments.

* :func:`burst_signals` designs random signals in [0, 1] that look like the envelopes of
  muscle-like bursts (smooth bursts on a low rest level, with occasional full-range steps).
* :func:`from_envelopes` turns measured envelopes (e.g. EMG) into identification inputs:
  resampled to the identification sample period and normalized to [0, 1].
* :func:`split_fit_validation` splits signals at random into a fit set and a validation set.

All durations and sample periods are in seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from ._checks import as_array, check_ts
from .errors import IdentificationError

__all__ = ["burst_signals", "from_envelopes", "split_fit_validation"]

RandomLike = np.random.Generator | int | None
T = TypeVar("T")


def _positive_int(value: object, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise IdentificationError(f"{name} must be an integer >= {minimum}; got {value!r}.")
    return int(value)


def _interval(value: tuple[float, float], name: str, lo: float, hi: float) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise IdentificationError(f"{name} must be a pair (low, high); got {value!r}.") from None
    if not (lo <= a <= b <= hi):
        raise IdentificationError(
            f"{name} must satisfy {lo:g} <= low <= high <= {hi:g}; got ({a:g}, {b:g})."
        )
    return a, b


def _concatenated_ranges(lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For lengths ``L_k`` return ``(owner, offset)`` per sample: burst index and position 0..L_k-1."""
    owner = np.repeat(np.arange(lengths.size), lengths)
    starts = np.cumsum(lengths) - lengths
    offset = np.arange(owner.size) - starts[owner]
    return owner, offset


def burst_signals(
    n_signals: int,
    n_samples: int,
    ts: float,
    *,
    rng: RandomLike = None,
    burst_rate: float = 2.0,
    duration_range: tuple[float, float] = (0.05, 0.4),
    amplitude_range: tuple[float, float] = (0.0, 1.0),
    rest_range: tuple[float, float] = (0.0, 0.05),
    step_probability: float = 0.3,
    step_duration_range: tuple[float, float] = (0.1, 0.5),
) -> np.ndarray:
    """Random gait-like burst signals in [0, 1], shape ``(n_signals, n_samples)``.

    Each signal is built as follows (all durations in s):

    1. A rest level drawn uniformly from ``rest_range`` (near 0).
    2. Bursts: their number is Poisson with mean ``burst_rate * n_samples * ts`` (at least one);
       each has a uniform random onset in the signal, a duration uniform in ``duration_range``
       and a peak amplitude uniform in ``amplitude_range``, with the smooth raised-cosine shape
       ``amplitude * sin(pi * s)^2`` (``s`` from 0 to 1 over the burst). Overlapping bursts add.
    3. With probability ``step_probability`` a full-range step pair: the signal is held at 0 and
       then at 1, each for a duration uniform in ``step_duration_range`` (a 0 -> 1 step followed
       by a 1 -> rest step), at a random position.
    4. Clipping to [0, 1].

    Parameters
    ----------
    n_signals, n_samples
        Output shape.
    ts
        Sample period (s).
    rng
        A :class:`numpy.random.Generator` or a seed for :func:`numpy.random.default_rng`.
    burst_rate
        Mean number of bursts per second (>= 0).
    duration_range, amplitude_range, rest_range, step_duration_range
        ``(low, high)`` of the uniform distributions above (durations in s, levels in [0, 1]).
    step_probability
        Probability that a signal contains a full-range step pair.
    """
    s_count = _positive_int(n_signals, "n_signals")
    t_count = _positive_int(n_samples, "n_samples", 2)
    ts = check_ts(ts)
    if not (np.isfinite(burst_rate) and burst_rate >= 0):
        raise IdentificationError(
            f"burst_rate must be a finite number >= 0 (bursts per s); got {burst_rate!r}."
        )
    if not 0.0 <= step_probability <= 1.0:
        raise IdentificationError(f"step_probability must lie in [0, 1]; got {step_probability!r}.")
    dur_lo, dur_hi = _interval(duration_range, "duration_range", ts, np.inf)
    amp_lo, amp_hi = _interval(amplitude_range, "amplitude_range", 0.0, 1.0)
    rest_lo, rest_hi = _interval(rest_range, "rest_range", 0.0, 1.0)
    step_lo, step_hi = _interval(step_duration_range, "step_duration_range", ts, np.inf)
    gen = np.random.default_rng(rng)
    duration = t_count * ts

    out = np.repeat(gen.uniform(rest_lo, rest_hi, size=(s_count, 1)), t_count, axis=1)

    counts = np.maximum(gen.poisson(burst_rate * duration, size=s_count), 1)
    row = np.repeat(np.arange(s_count), counts)
    n_bursts = row.size
    start = gen.integers(0, t_count, size=n_bursts)
    length = np.maximum(np.rint(gen.uniform(dur_lo, dur_hi, size=n_bursts) / ts).astype(int), 1)
    amp = gen.uniform(amp_lo, amp_hi, size=n_bursts)
    owner, offset = _concatenated_ranges(length)
    col = start[owner] + offset
    keep = col < t_count
    shape = np.sin(np.pi * (offset + 0.5) / length[owner]) ** 2
    np.add.at(out, (row[owner][keep], col[keep]), (amp[owner] * shape)[keep])

    has_step = gen.uniform(size=s_count) < step_probability
    low_len = np.rint(gen.uniform(step_lo, step_hi, size=s_count) / ts).astype(int)
    high_len = np.rint(gen.uniform(step_lo, step_hi, size=s_count) / ts).astype(int)
    step_start = np.floor(
        gen.uniform(size=s_count) * np.maximum(t_count - low_len - high_len, 1)
    ).astype(int)
    i = np.arange(t_count)[None, :]
    low = has_step[:, None] & (i >= step_start[:, None]) & (i < (step_start + low_len)[:, None])
    high = (
        has_step[:, None]
        & (i >= (step_start + low_len)[:, None])
        & (i < (step_start + low_len + high_len)[:, None])
    )
    out[low] = 0.0
    out[high] = 1.0
    return np.clip(out, 0.0, 1.0)


def from_envelopes(
    envelopes: ArrayLike,
    ts_in: float,
    ts_out: float,
    *,
    normalize: Literal["minmax", "max", "none"] = "minmax",
    antialias: bool = True,
) -> np.ndarray:
    """Resample measured envelopes to the identification sample period and normalize them.

    Parameters
    ----------
    envelopes
        Shape ``(T,)`` or ``(S, T)`` (rows = signals, e.g. EMG envelopes), sampled every ``ts_in`` s.
        NaN or inf raise :class:`IdentificationError` (interpolate gaps first).
    ts_in, ts_out
        Sample periods (s) of the input and of the result.
    normalize
        Per signal: ``"minmax"`` maps [min, max] to [0, 1]; ``"max"`` clips negative values to 0
        and divides by the maximum (keeps 0 at rest); ``"none"`` leaves the scale unchanged.
    antialias
        When downsampling (``ts_out > ts_in``), low-pass first with a zero-phase 4th-order
        Butterworth filter at 80 % of the new Nyquist frequency.

    Returns
    -------
    numpy.ndarray
        Shape ``(..., T_out)`` with ``T_out = floor((T - 1) * ts_in / ts_out) + 1``: the samples at
        ``0, ts_out, 2 ts_out, ...`` within the input's time span, by linear interpolation.
    """
    x = as_array(envelopes, "envelopes")
    if x.ndim > 2:
        raise IdentificationError(f"envelopes must have shape (T,) or (S, T); got shape {x.shape}.")
    if x.shape[-1] < 2:
        raise IdentificationError(
            "envelopes must have at least 2 samples per signal (time on the last axis); "
            f"got shape {x.shape}."
        )
    ts_in, ts_out = check_ts(ts_in), check_ts(ts_out)
    if normalize not in ("minmax", "max", "none"):
        raise IdentificationError(f"normalize must be 'minmax', 'max' or 'none'; got {normalize!r}.")
    t_in = x.shape[-1]
    if antialias and ts_out > ts_in:
        from scipy import signal  # here: importing scipy.signal costs ~0.5 s

        sos = signal.butter(4, 0.8 * ts_in / ts_out, output="sos")
        x = signal.sosfiltfilt(sos, x, axis=-1, padlen=min(3 * (2 * len(sos) + 1), t_in - 1))
    n_out = int(np.floor((t_in - 1) * ts_in / ts_out + 1e-9)) + 1
    pos = np.arange(n_out) * (ts_out / ts_in)
    i0 = np.clip(np.floor(pos).astype(int), 0, t_in - 2)
    frac = pos - i0
    y = x[..., i0] * (1.0 - frac) + x[..., i0 + 1] * frac
    if normalize == "none":
        return y
    if normalize == "max":
        y = np.maximum(y, 0.0)
        lo = np.zeros((*y.shape[:-1], 1))
    else:
        lo = y.min(axis=-1, keepdims=True)
    span = y.max(axis=-1, keepdims=True) - lo
    bad = np.flatnonzero(span.ravel() <= 0.0)
    if bad.size:
        raise IdentificationError(
            f"envelopes row {int(bad[0])} is constant (or never positive with normalize='max') and "
            "cannot be normalized to [0, 1] nor excite a model; drop it or use normalize='none'."
        )
    return (y - lo) / span


def split_fit_validation(
    signals: np.ndarray | Sequence[T], fraction: float = 0.7, rng: RandomLike = None
) -> tuple[np.ndarray, np.ndarray] | tuple[list[T], list[T]]:
    """Randomly split signals into a fit set and a validation set.

    ``signals`` is an array split along axis 0 (e.g. ``(S, T)``, or ``(S, 2, T)`` for stacked
    ``(u, y)`` pairs) or a list of anything (e.g. ``(u, y)`` tuples of different lengths).
    ``round(fraction * S)`` items (at least 1, at most S - 1) go to the fit set, in random order;
    the rest form the validation set. Returns ``(fit, validation)`` of the input's kind.
    """
    count = len(signals)
    if count < 2:
        raise IdentificationError(f"signals must hold at least 2 items to split; got {count}.")
    if not (isinstance(fraction, (int, float)) and 0.0 < fraction < 1.0):
        raise IdentificationError(
            f"fraction must be a number in (0, 1) (the fit share); got {fraction!r}."
        )
    n_fit = int(min(max(round(fraction * count), 1), count - 1))
    order = np.random.default_rng(rng).permutation(count)
    fit_idx, val_idx = order[:n_fit], order[n_fit:]
    if isinstance(signals, np.ndarray):
        return signals[fit_idx], signals[val_idx]
    items = list(signals)
    return [items[k] for k in fit_idx], [items[k] for k in val_idx]
