"""Raw EMG → normalized envelopes: band-pass, rectification, low-pass envelope, normalization.

The usual clinical chain (PEERS.md, "Ecosystem conventions"), every step adjustable:

1. band-pass (default 20–450 Hz, 4th-order Butterworth, zero-phase ``sosfiltfilt``): removes
   movement artefact and high-frequency noise; ``bandpass_hz=None`` skips it (e.g. for data that
   are already band-passed or sampled too slowly for a 450 Hz edge);
2. full-wave rectification (absolute value);
3. low-pass envelope (default 6 Hz, 4th-order Butterworth, zero-phase); ``envelope_hz=None``
   skips it;
4. normalization: ``"max"`` (each channel's peak = 1, the embedded trial's convention),
   ``"reference"`` (divide by a given per-channel value, e.g. from an MVC trial) or ``"none"``.

Zero-phase filtering (forward–backward) doubles the effective filter order and does not shift
onsets in time, which matters for the onset/offset comparison with computed excitations.

>>> import numpy as np
>>> from physinv.io.emg import EmgData
>>> fs = 1000.0
>>> t = np.arange(0, 2, 1 / fs)
>>> burst = (np.abs(t - 1.0) < 0.25).astype(float)             # on between 0.75 and 1.25 s
>>> raw = np.random.default_rng(0).normal(size=t.size) * (0.05 + burst)
>>> env = process_emg(EmgData(t, raw[:, None], ["soleus"]))
>>> round(float(env.data.max()), 6), bool(env.data[1000, 0] > 0.8), bool(env.data[200, 0] < 0.2)
(1.0, True, True)
"""
from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, replace
from typing import Literal, Mapping, Sequence

import numpy as np

from physinv.errors import PhysinvInputError
from physinv.io.emg import EmgData, read_emg

__all__ = ["EmgProcessing", "process_emg", "process_emg_file", "bandpass", "rectify", "lowpass_envelope",
           "normalize", "sample_rate"]

Normalization = Literal["max", "reference", "none"]
UNIFORM_RTOL = 1e-3
"""Sample intervals may differ from their median by this fraction (filters need a uniform grid)."""


@dataclass(frozen=True)
class EmgProcessing:
    """Settings of the EMG chain (see the module docstring).

    Attributes:
        bandpass_hz: (low, high) edges in Hz, or None to skip the band-pass.
        bandpass_order: Butterworth order of the band-pass (per pass; zero-phase doubles it).
        envelope_hz: low-pass cut-off of the envelope in Hz, or None to skip it.
        envelope_order: Butterworth order of the envelope low-pass.
        normalization: "max", "reference" (needs ``reference``) or "none".
        reference: per-channel reference values (channel name → value, same units as the
            envelope), used when ``normalization == "reference"``.
    """

    bandpass_hz: tuple[float, float] | None = (20.0, 450.0)
    bandpass_order: int = 4
    envelope_hz: float | None = 6.0
    envelope_order: int = 4
    normalization: Normalization = "max"
    reference: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        if self.bandpass_hz is not None:
            lo, hi = self.bandpass_hz
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
                raise PhysinvInputError(f"EMG bandpass_hz must be (low, high) with 0 < low < high Hz, got {self.bandpass_hz}")
        if self.envelope_hz is not None and not (np.isfinite(self.envelope_hz) and self.envelope_hz > 0):
            raise PhysinvInputError(f"EMG envelope_hz must be a positive frequency (Hz) or None, got {self.envelope_hz}")
        for name in ("bandpass_order", "envelope_order"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and 1 <= v <= 10):
                raise PhysinvInputError(f"EMG {name} must be an integer in 1..10, got {v!r}")
        if self.normalization not in ("max", "reference", "none"):
            raise PhysinvInputError(f"EMG normalization must be 'max', 'reference' or 'none', got {self.normalization!r}")
        if self.normalization == "reference" and not self.reference:
            raise PhysinvInputError("EMG normalization 'reference' needs reference={channel: value, ...} "
                                    "(e.g. each channel's peak envelope in an MVC trial)")


def sample_rate(time: np.ndarray, *, where: str = "EMG") -> float:
    """The uniform sample rate (Hz) of ``time``; an error names ``where`` when it is not uniform."""
    t = np.asarray(time, float).reshape(-1)
    if t.size < 2:
        raise PhysinvInputError(f"{where}: at least two samples are needed, got {t.size}")
    dt = np.diff(t)
    med = float(np.median(dt))
    if not med > 0 or np.max(np.abs(dt - med)) > UNIFORM_RTOL * med:
        k = int(np.argmax(np.abs(dt - med)))
        raise PhysinvInputError(
            f"{where}: the time grid is not uniform (interval {dt[k]:.6g} s at t = {t[k]:.6g} s vs median {med:.6g} s); "
            "resample it first (physinv.io.emg.resample_emg)")
    return 1.0 / med


def _filtfilt(x: np.ndarray, sos: np.ndarray, where: str) -> np.ndarray:
    from scipy.signal import sosfiltfilt

    pad = 3 * (2 * sos.shape[0] + 1)
    if x.shape[0] <= pad:
        raise PhysinvInputError(f"{where}: {x.shape[0]} samples are too few for zero-phase filtering "
                                f"(more than {pad} needed); use a longer recording or a lower filter order")
    return sosfiltfilt(sos, x, axis=0)


def bandpass(x: np.ndarray, fs: float, low_hz: float, high_hz: float, order: int = 4, *, where: str = "EMG") -> np.ndarray:
    """Zero-phase Butterworth band-pass of ``x`` [T] or [T, C] sampled at ``fs`` Hz."""
    from scipy.signal import butter

    nyq = 0.5 * fs
    if high_hz >= nyq:
        raise PhysinvInputError(
            f"{where}: the band-pass upper edge {high_hz:g} Hz must be below the Nyquist frequency {nyq:g} Hz "
            f"(sample rate {fs:g} Hz); lower it (e.g. bandpass_hz=({low_hz:g}, {0.9 * nyq:.0f})) or skip the "
            "band-pass (bandpass_hz=None) for data that are already envelopes")
    sos = butter(order, [low_hz, high_hz], btype="bandpass", fs=fs, output="sos")
    return _filtfilt(np.asarray(x, float), sos, where)


def rectify(x: np.ndarray) -> np.ndarray:
    """Full-wave rectification |x|."""
    return np.abs(np.asarray(x, float))


def lowpass_envelope(x: np.ndarray, fs: float, cutoff_hz: float = 6.0, order: int = 4, *, where: str = "EMG") -> np.ndarray:
    """Zero-phase Butterworth low-pass (the linear envelope); negative ripples are clipped to 0."""
    from scipy.signal import butter

    nyq = 0.5 * fs
    if cutoff_hz >= nyq:
        raise PhysinvInputError(f"{where}: the envelope cut-off {cutoff_hz:g} Hz must be below the Nyquist "
                                f"frequency {nyq:g} Hz (sample rate {fs:g} Hz)")
    sos = butter(order, cutoff_hz, btype="lowpass", fs=fs, output="sos")
    return np.maximum(_filtfilt(np.asarray(x, float), sos, where), 0.0)


def normalize(x: np.ndarray, reference: Sequence[float] | np.ndarray, channel_names: Sequence[str] | None = None,
              *, where: str = "EMG") -> np.ndarray:
    """``x`` [T, C] divided by the per-channel ``reference`` [C] (all > 0)."""
    X = np.asarray(x, float)
    ref = np.asarray(reference, float).reshape(-1)
    if ref.size != X.shape[1]:
        raise PhysinvInputError(f"{where}: {ref.size} reference values for {X.shape[1]} channels")
    bad = np.flatnonzero(~(np.isfinite(ref) & (ref > 0)))
    if bad.size:
        name = channel_names[bad[0]] if channel_names is not None else f"#{bad[0]}"
        raise PhysinvInputError(f"{where}: channel {name!r} has reference {float(ref[bad[0]])!r} for normalization; it must be "
                                "> 0 (a flat or missing channel: drop it or give its reference value)")
    return X / ref[None, :]


def process_emg(emg: EmgData, settings: EmgProcessing | None = None) -> EmgData:
    """Band-pass, rectify, low-pass and normalize every channel of ``emg`` (a new ``EmgData``)."""
    s = settings or EmgProcessing()
    where = str(emg.path) if emg.path else "EMG"
    X = np.asarray(emg.data, float)
    if X.ndim != 2 or X.shape[0] != np.asarray(emg.time).size:
        raise PhysinvInputError(f"{where}: EMG data shape {X.shape} does not match {np.asarray(emg.time).size} times")
    fs = sample_rate(emg.time, where=where)
    if s.bandpass_hz is not None:
        X = bandpass(X, fs, s.bandpass_hz[0], s.bandpass_hz[1], s.bandpass_order, where=where)
    X = rectify(X)
    if s.envelope_hz is not None:
        X = lowpass_envelope(X, fs, s.envelope_hz, s.envelope_order, where=where)
    names = list(emg.channel_names)
    if s.normalization == "max":
        X = normalize(X, X.max(axis=0), names, where=where)
    elif s.normalization == "reference":
        missing = [c for c in names if c not in s.reference]
        if missing:
            raise PhysinvInputError(f"{where}: no reference value for channel(s) {missing}; give one per channel "
                                    f"(channels: {names})")
        X = normalize(X, [s.reference[c] for c in names], names, where=where)
    return replace(emg, data=X, rate=fs, warnings=[w for w in emg.warnings if "looks like raw EMG" not in w])


def process_emg_file(path: str | os.PathLike, settings: EmgProcessing | None = None) -> EmgData:
    """Read raw EMG (``.sto``/``.mot``, ``.c3d`` or ``.csv``, via `physinv.io.emg.read_emg`) and
    process it with :func:`process_emg`. The reader's "looks like raw EMG" warning is expected
    here and not repeated."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*looks like raw EMG.*")
        emg = read_emg(path)
    return process_emg(emg, settings)
