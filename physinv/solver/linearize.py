"""Global linearization of the muscle physiology for Phase I [P08 §4–5]: physinv glue over
``identification/``.

* :func:`identify_activation` simulates the exact nonlinear activation dynamics (with the
  discretization Phase II uses) on excitation signals that resemble real ones (measured EMG
  envelopes when given, else ``identification.design.burst_signals``), and fits output-error
  models of order 1 and 2 with unit DC gain, validated on held-out signals.
* :func:`linearize_contraction` gives the affine model F = v + w·a per muscle and sample: exact for
  rigid tendons; for compliant tendons the least-squares line over equidistant a ∈ [0, 1] of the
  static fiber–tendon equilibrium force, with its R².
* :func:`identify_tendon` gives the contraction *dynamics* of compliant tendons for Phase I (their
  normalized tendon force F~T as a state): a linear time-varying first-order model with unit DC gain
  to that static line, F~T(k) = p_k F~T(k−1) + (1 − p_k)(v_k + w_k a(k))/Fmax, identified along the
  trial's musculotendon lengths and speeds from the exact compliant dynamics simulated on
  excitation-like activations ([P08 eq. 25], ``identification.fit_ltv_first_order``).
"""
from __future__ import annotations

import functools
import os
import threading
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from identification import LinearModel, fit_lines, fit_ltv_first_order
from identification.errors import IdentificationError
from identification.design import burst_signals, from_envelopes
from identification.validation import select_order
from physinv.errors import PhysinvInputError, naming
from physinv.plausibility import SAMPLE_RATE_RANGE_HZ, sample_rate_in_range
from physinv.physiology import discretization
from physinv.physiology.activation import ActivationModel, HeActivation
from physinv.physiology.contraction import (compliant_static_force_curve, rigid_tendon_force_model,
                                            short_musculotendons, simulate_compliant, tendon_scheme)
from physinv.physiology.curve_variants import DEFAULT_CURVES, check_curves
from physinv.problem import Problem
from physinv.solver.transcription import AffineContraction

DEFAULT_SIGNALS = 40
DEFAULT_DURATION_S = 5.0
GAIT_BURSTS: dict[str, Any] = {"burst_rate": 2.0, "duration_range": (0.15, 0.6), "amplitude_range": (0.0, 1.0),
                               "rest_range": (0.02, 0.15), "step_probability": 0.0}
"""Burst design that resembles processed gait EMG envelopes: rest levels 0.02–0.15 (the walking
trial's envelopes have 5th percentile 0.03, median 0.18), 2 bursts/s of 0.15–0.6 s with peaks
uniform in [0, 1], no full-range steps (mean level 0.26 vs 0.28 for the trial's EMG). The best
linear approximation depends on the input: with rest near 0 and frequent 0→1 steps — where the
asymmetric He dynamics is least linear — the order-1 validation RMS at 60 Hz rises from 0.019 to
0.03–0.04. The model identified on this design validates at RMS 0.024 on the trial's 10 measured
envelopes (``python benchmarks/identification_paper.py``)."""


def numerator_order(order: int, scheme: str) -> int:
    """Numerator degree matching the discretization: with trapezoidal or backward Euler, a(i+1)
    depends on u(i+1) (direct feedthrough, m = n); with a held excitation (midpoint, exact
    zero-order hold) only on u(i) (one-sample delay, m = n − 1, the form of [P08]'s
    R1 = 0.557/(q − 0.443))."""
    return order - 1 if scheme in discretization.HELD_SCHEMES else order


@dataclass
class ActivationIdentification:
    """Identified linear activation models (order 1 first) and the data behind them."""

    fs: float
    scheme: str
    activation_model: dict[str, Any]
    candidates: list[dict[str, Any]]
    preferred_order: int
    models: dict[int, LinearModel]
    u_validation: np.ndarray = field(repr=False)
    a_validation: np.ndarray = field(repr=False)
    source: str = "burst_signals"

    @property
    def model(self) -> LinearModel:
        """The preferred model (lower order unless the higher one is clearly better)."""
        return self.models[self.preferred_order]

    def to_dict(self) -> dict[str, Any]:
        """``{"fs", "scheme", "activation_model", "source", "preferred_order", "models": [...],
        "validation": {"excitation", "activation"}}`` (the first validation signal, for figures);
        :meth:`from_dict` reads it back."""
        return {"fs": self.fs, "scheme": self.scheme, "activation_model": self.activation_model,
                "source": self.source, "preferred_order": self.preferred_order, "models": self.candidates,
                "validation": {"excitation": np.round(self.u_validation[:1], 7).tolist(),
                               "activation": np.round(self.a_validation[:1], 7).tolist()}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ActivationIdentification":
        """Inverse of :meth:`to_dict` (an entry of identification.json or ``Result.identification``)."""
        try:
            fs = float(d["fs"])
            cands = [dict(c) for c in d["models"]]
            models = {int(c["order"]): LinearModel(c["numerator"], c["denominator"], 1.0 / fs) for c in cands}
            val = d["validation"]
            u, a = np.asarray(val["excitation"], float), np.asarray(val["activation"], float)
            return cls(fs, str(d["scheme"]), dict(d["activation_model"]), cands,
                       int(d.get("preferred_order", min(models))), models, u, a, str(d.get("source", "?")))
        except (KeyError, TypeError, ValueError) as exc:
            raise PhysinvInputError(f"identification record lacks or garbles {exc}: expected the fields of "
                                    "ActivationIdentification.to_dict (fs, scheme, activation_model, models, "
                                    "validation); write the run again with this physinv") from None

    def plot(self, ax: Any = None, signal: int = 0) -> Any:
        """Nonlinear vs identified linear response on one validation signal (matplotlib Axes)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 3))
        t = np.arange(self.u_validation.shape[1]) / self.fs
        ax.plot(t, self.u_validation[signal], color="0.7", lw=1, label="excitation u")
        ax.plot(t, self.a_validation[signal], color="k", lw=2, label="nonlinear activation")
        for order, m in sorted(self.models.items()):
            ax.plot(t, m.simulate(self.u_validation[signal]), "--", lw=1.5, label=f"identified order {order}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("activation")
        ax.set_title(f"activation identification at {self.fs:g} Hz ({self.scheme})")
        ax.legend(loc="upper right", fontsize=8)
        return ax


def identify_activation(
    fs: float,
    excitations: np.ndarray | None = None,
    model: ActivationModel | None = None,
    *,
    scheme: str = discretization.DEFAULT_SCHEME,
    orders: Sequence[int] = (1, 2),
    excitations_fs: float | None = None,
    n_signals: int = DEFAULT_SIGNALS,
    duration_s: float = DEFAULT_DURATION_S,
    seed: int = 0,
    rel_fiber_length: float | None = None,
) -> ActivationIdentification:
    """Identify discrete-time linear models of ``model``'s activation dynamics at ``fs`` (Hz).

    Args:
        fs: sample rate of the problem (Hz); the identified model depends on it.
        excitations: measured envelopes [S, T] (rows = signals, values ≥ 0) sampled at
            ``excitations_fs`` (default ``fs``); they are resampled and normalized to [0, 1].
            None: designed gait-like bursts (``burst_signals``).
        model: the nonlinear activation dynamics with scalar time constants (default He et al.
            11/68 ms as in [P08]).
        scheme: the discretization, the same one Phase II uses.
        orders: model orders to fit; the preferred one follows ``select_order``'s rule.
        rel_fiber_length: fiber length / optimal fiber length for models whose activation depends
            on it (Hatze's; default 1). Models with an output map (Audu, Hatze) are identified from
            the steady activation to the activation (:func:`_wiener_data`), so every identified
            model has unit DC gain; ``activation_model["activation_range"]`` records that range.
    """
    if not sample_rate_in_range(fs):
        lo, hi = SAMPLE_RATE_RANGE_HZ
        raise PhysinvInputError(f"identification sample rate: expected a number in [{lo:g}, {hi:g}] Hz, got {fs}")
    try:
        return _identify(fs, excitations, model, scheme, orders, excitations_fs, n_signals, duration_s, seed,
                         rel_fiber_length)
    except IdentificationError as exc:  # the general package's error, said in physinv's terms
        raise PhysinvInputError(f"identification of the activation dynamics at {fs:g} Hz failed: {exc}") from None


def _identify(fs: float, excitations: np.ndarray | None, model: ActivationModel | None, scheme: str,
              orders: Sequence[int], excitations_fs: float | None, n_signals: int, duration_s: float,
              seed: int, rel_fiber_length: float | None = None) -> ActivationIdentification:
    model = model if model is not None else HeActivation(0.011, 0.068)
    ts = 1.0 / fs
    rng = np.random.default_rng(seed)
    if excitations is None:
        n = max(int(round(duration_s * fs)), 8)
        signals = burst_signals(2 * n_signals, n, ts, rng=rng, **GAIT_BURSTS)
        source = "burst_signals"
    else:
        env = np.asarray(excitations, float)
        if env.ndim == 1:
            env = env[None, :]
        signals = from_envelopes(env, 1.0 / (excitations_fs or fs), ts)
        if signals.shape[0] < 2:
            raise PhysinvInputError("identification from measured envelopes needs at least 2 signals (fit + validation)")
        source = "measured envelopes"
    idx = rng.permutation(signals.shape[0])
    half = max(1, signals.shape[0] // 2)
    u_fit, u_val = signals[idx[:half]], signals[idx[half:]]
    if model.output_map:
        u_fit, u_val, a_fit, a_val = _wiener_data(model, u_fit, u_val, ts, scheme, excitations is None, rel_fiber_length)
    else:
        # Every signal in one simulation: the time recursion runs once over all of them.
        a_all = discretization.simulate(model, np.concatenate([u_fit, u_val]).T, ts, scheme=scheme).T
        a_fit, a_val = a_all[: len(u_fit)], a_all[len(u_fit):]
    with warnings.catch_warnings():
        # An unstable higher-order optimum is reported per candidate ("stable": false) and never
        # preferred; the estimator's RuntimeWarning would only repeat that.
        warnings.simplefilter("ignore", RuntimeWarning)
        sel = select_order(u_fit, a_fit, u_val, a_val, orders=orders, ts=ts, dc_gain=1.0,
                           feedthrough=numerator_order(1, scheme) == 1)
    cands, models = [], {}
    for c in sel.candidates:
        d = c.model.to_dict()
        cands.append({"order": c.order, "numerator": d["numerator"], "denominator": d["denominator"],
                      "poles": d["poles"], "dc_gain": d["dc_gain"], "rms_fit": c.fit_rms,
                      "rms_validation": c.validation_rms, "stable": c.stable})
        models[c.order] = c.model
    record = model.to_dict()
    if model.output_map:
        record["activation_range"] = [float(v) for v in model.activation_range(rel_fiber_length)]
        record["rel_fiber_length"] = 1.0 if rel_fiber_length is None else float(rel_fiber_length)
    return ActivationIdentification(float(fs), scheme, record, cands, sel.preferred.order, models,
                                    u_val, a_val, source)


def _wiener_data(model: ActivationModel, u_fit: np.ndarray, u_val: np.ndarray, ts: float, scheme: str,
                 designed: bool, rel_fiber_length: float | None) -> tuple[np.ndarray, ...]:
    """Identification data of a model with an output map (state -> activation), in the domain of the
    steady activation: input ``a_ss(t)``, the activation u(t) would hold at rest, output ``a(t)``.

    The identified model then has unit DC gain over the model's whole activation range, and Phase I's
    variable is that steady activation (bounded by ``activation_range``; u follows from
    ``steady_excitation``). Designed signals s in [0, 1] are put on that range
    (``a_ss = lo + (hi - lo) s``); measured envelopes are excitations (``a_ss = steady_output(u)``).
    For Hatze's model the activation depends on the fiber length only through rho(l) * gamma with a
    linear gamma, so for a held length the map a_ss -> a is the same at every length; only the
    range [q0, q(1, l)] moves. One identification (at ``rel_fiber_length``, default 1) serves every
    length, and the length factor ``q(1, l(t))`` is data: Phase I's upper bound."""
    lo, hi = model.activation_range(rel_fiber_length)
    rows = len(u_fit)
    s = np.concatenate([u_fit, u_val])
    if designed:
        target = lo + (hi - lo) * s
        u = model.steady_excitation(target, rel_fiber_length)
    else:
        u = s
        target = np.asarray(model.steady_output(u, rel_fiber_length), float)
    x = discretization.simulate(model, u.T, ts, scheme=scheme, a0=model.steady_state(u[:, 0])).T
    a = np.asarray(model.response(x, u, rel_fiber_length), float)
    return target[:rows], target[rows:], a[:rows], a[rows:]


IDENTIFICATION_CACHE_VERSION = 1
"""Bump when the identification experiment changes without a physinv version change."""


@functools.lru_cache(maxsize=64)
def _identify_cached(kind: str, tau_act: float, tau_deact: float, smoothing: float, fs: float, scheme: str,
                     seed: int) -> ActivationIdentification:
    """Identification for one model, rate, scheme and seed: in memory for the process and on disk
    (``physinv.cache``) across runs, keyed by everything the result depends on."""
    import physinv
    from physinv.cache import cached
    from physinv.settings import activation_model

    key = {"activation": kind, "tau_act_s": tau_act, "tau_deact_s": tau_deact, "smoothing": smoothing, "fs_hz": fs,
           "scheme": scheme, "seed": seed, "signals": DEFAULT_SIGNALS, "duration_s": DEFAULT_DURATION_S,
           "bursts": GAIT_BURSTS, "physinv": physinv.__version__, "version": IDENTIFICATION_CACHE_VERSION}
    return cached("identification", key, lambda: identify_activation(
        fs, model=activation_model(kind, tau_act, tau_deact, smoothing), scheme=scheme, seed=seed))


def identify_for_muscles(kind: str, tau_act: np.ndarray, tau_deact: np.ndarray, smoothing: float, fs: float,
                         scheme: str, order: int, seed: int = 0) -> tuple[list[LinearModel], list[ActivationIdentification]]:
    """One identified model per muscle (identified once per distinct pair of time constants).

    Thread-safe: a call waits for one running in another thread (`physinv.solver.overlap_with_import`)
    and then finds its result in the cache instead of identifying again."""
    models: list[LinearModel] = []
    runs: dict[tuple[float, float], ActivationIdentification] = {}
    with _IDENTIFY_LOCK:
        for ta, td in zip(np.round(tau_act, 12), np.round(tau_deact, 12)):
            key = (float(ta), float(td))
            if key not in runs:
                runs[key] = _identify_cached(kind, key[0], key[1], float(smoothing), round(float(fs), 9), scheme, seed)
            models.append(runs[key].models[order])
    return models, list(runs.values())


_IDENTIFY_LOCK = threading.Lock()
# A fork (the block processes of `physinv.solver.pipeline.solve`) waits for a running identification
# (`physinv.solver.overlap_with_import` may run one in a thread): a lock another thread holds at the
# fork would stay held in the child for ever, so the child's own identification would never start.
# Hooks run for os.fork and multiprocessing's fork, not for subprocess.Popen without preexec_fn.
os.register_at_fork(before=_IDENTIFY_LOCK.acquire, after_in_parent=_IDENTIFY_LOCK.release,
                    after_in_child=_IDENTIFY_LOCK.release)


@dataclass(frozen=True)
class ContractionLinearization:
    """The affine contraction model of a problem and how good the lines are; ``curves``: the curve
    family the lines are of (``physinv.physiology.curve_variants``)."""

    model: AffineContraction
    rigid: np.ndarray  # [J] bool
    problem: Problem = field(repr=False, default=None)  # type: ignore[assignment]
    n_points: int = 11
    curves: str = DEFAULT_CURVES

    def plot(self, muscle: str | int = 0, sample: int | None = None, ax: Any = None) -> Any:
        """Nonlinear force F(a) (compliant static equilibrium) vs the fitted line at one sample,
        and the R² over time of that muscle (matplotlib Axes pair)."""
        import matplotlib.pyplot as plt

        p = self.problem
        j = p.muscle_index(muscle) if isinstance(muscle, str) else int(muscle)
        r2 = self.model.r2[:, j]
        k = int(np.argmin(r2)) if sample is None else int(sample)
        if ax is None:
            _, ax = plt.subplots(1, 2, figsize=(9, 3))
        x = np.linspace(0.0, 1.0, 41)
        sub = p.muscles.subset([j])
        curve = compliant_static_force_curve(sub, p.lmt[k:k + 1, [j]], p.vmt[k:k + 1, [j]], n_points=x.size,
                                             curves=self.curves)
        ax[0].plot(x, curve[0, 0], "k", lw=2, label="compliant equilibrium")
        ax[0].plot(x, self.model.offset[k, j] + self.model.slope[k, j] * x, "--", label=f"line (R² {r2[k]:.4f})")
        ax[0].set_xlabel("activation a")
        ax[0].set_ylabel("tendon force (N)")
        ax[0].set_title(f"{p.muscle_names[j]} at t = {p.time[k]:.3f} s")
        ax[0].legend(fontsize=8)
        ax[1].plot(p.time, r2, "k")
        ax[1].set_xlabel("time (s)")
        ax[1].set_ylabel("R² of the line")
        return ax

    def r2_summary(self) -> dict[str, float]:
        """R² over the compliant muscles' (sample, muscle) lines (rigid ones are exact)."""
        r2 = self.model.r2[:, ~self.rigid]
        if r2.size == 0:
            return {"n_compliant": 0, "min": 1.0, "median": 1.0, "p05": 1.0}
        return {"n_compliant": int((~self.rigid).sum()), "min": float(r2.min()), "median": float(np.median(r2)),
                "p05": float(np.percentile(r2, 5))}


def check_musculotendon_lengths(problem: Problem, rigid: np.ndarray) -> None:
    """Raise a :class:`PhysinvInputError` naming every muscle whose musculotendon cannot be represented
    with its tendon model (``physinv.physiology.contraction.short_musculotendons``): with a rigid
    tendon lmt <= tendon slack length, with a compliant one too short for even a slack tendon. The
    message gives the times (s) and lengths (m) and the option that fixes it."""
    bad = short_musculotendons(problem.muscles, problem.lmt, ~np.asarray(rigid, bool))
    if not bad.any():
        return
    lines = []
    lts = np.asarray(problem.muscles.tendon_slack_length)
    for j in np.flatnonzero(bad.any(axis=0)):
        k = np.flatnonzero(bad[:, j])
        shortest = int(k[np.argmin(problem.lmt[k, j])])
        lines.append(f"{problem.muscle_names[j]} ({'rigid' if rigid[j] else 'compliant'} tendon; {k.size} sample(s) "
                     f"{problem.time[k[0]]:.3f}–{problem.time[k[-1]]:.3f} s; shortest lmt {problem.lmt[shortest, j]:.4f} m "
                     f"at {problem.time[shortest]:.3f} s, tendon slack length {lts[j]:.4f} m)")
    rigid_bad = [problem.muscle_names[j] for j in np.flatnonzero(bad.any(axis=0) & np.asarray(rigid, bool))]
    fix = ("give these muscles compliant tendons: --tendon-compliance auto (or their names, e.g. --tendon-compliance "
           f"{','.join(rigid_bad[:3])}), Settings(tendon_compliance=...)" if rigid_bad else
           "check the model's tendon slack and optimal fiber lengths (m) and the kinematics")
    raise PhysinvInputError(f"{len(lines)} musculotendon(s) are shorter than their tendon model allows: a rigid tendon "
                            "cannot be shorter than its slack length: " + "; ".join(lines) + f" -- {fix}")


def linearize_contraction(problem: Problem, *, n_points: int = 11, compliant: bool | None = None,
                          curves: str = DEFAULT_CURVES) -> ContractionLinearization:
    """F ≈ v + w·a for every muscle and sample of ``problem`` (see module docstring).

    ``compliant`` overrides the muscles' own tendon flag: True treats every tendon as compliant,
    False every tendon as rigid; None follows ``ignore_tendon_compliance``. ``curves``: the curve
    family (``physinv.physiology.curve_variants``: fiber curves, and the tendon curve of compliant
    tendons). Raises :class:`PhysinvInputError` (``check_musculotendon_lengths``) where a
    musculotendon is too short for its tendon model, and for an unknown family.
    """
    params = problem.muscles
    check_curves(curves)
    rigid = np.asarray(params.ignore_tendon_compliance, bool).copy()
    if compliant is not None:
        rigid[:] = not compliant
    check_musculotendon_lengths(problem, rigid)
    v = np.zeros(problem.lmt.shape)
    w = np.zeros(problem.lmt.shape)
    r2 = np.ones_like(v)
    if rigid.any():
        cols = np.flatnonzero(rigid)
        with naming(problem.time, muscle=[problem.muscle_names[j] for j in cols]):
            exact = rigid_tendon_force_model(params.subset(cols), problem.lmt[:, cols], problem.vmt[:, cols], curves)
        v[:, cols], w[:, cols] = exact.offset, exact.slope
    if (~rigid).any():
        cols = np.flatnonzero(~rigid)
        sub = params.subset(cols)
        x = np.linspace(0.0, 1.0, n_points)
        with naming(problem.time, muscle=[problem.muscle_names[j] for j in cols]):
            curve = compliant_static_force_curve(sub, problem.lmt[:, cols], problem.vmt[:, cols], n_points=n_points,
                                                 curves=curves)
        fit = fit_lines(x, curve)
        v[:, cols], w[:, cols], r2[:, cols] = fit.v, fit.w, fit.r2
    return ContractionLinearization(AffineContraction(v, w, r2), rigid, problem, n_points, curves)


def ideal_force_contraction(problem: Problem) -> ContractionLinearization:
    """F = F0·a exactly (offset 0, slope F0 at every sample): the ideal force generator of
    ``physinv.muscle_model`` np and mtg, no force–length–velocity, passive force or tendon."""
    K, J = problem.lmt.shape
    fmax = np.broadcast_to(np.asarray(problem.muscles.max_isometric_force, float), (K, J)).copy()
    return ContractionLinearization(AffineContraction(np.zeros((K, J)), fmax, np.ones((K, J))), np.ones(J, bool),
                                    problem)


TENDON_SIGNALS = 16
"""Activation signals of the tendon identification (each compliant muscle its own): the exact
compliant dynamics is simulated on each along the trial's lmt(t), vmt(t)."""


@dataclass(frozen=True)
class TendonIdentification:
    """Phase I's linear contraction dynamics of compliant tendons (``identify_tendon``):
    F~T(k) = p[k−1] F~T(k−1) + (1 − p[k−1]) s(k), s = (v + w·a)/Fmax the static line, for the muscles
    ``columns`` (block columns), ``pole`` [K−1, Jc]; RMS (normalized force) over the identification
    signals of the static line (``rms_line``) and of the identified model (``rms_model``) against the
    exact dynamics, per muscle."""

    columns: np.ndarray
    pole: np.ndarray
    rms_line: np.ndarray
    rms_model: np.ndarray
    n_signals: int
    scheme: str
    wall_s: float = 0.0

    def summary(self, names: Sequence[str] | None = None) -> dict[str, Any]:
        """JSON-able record: the median and worst muscles' RMS, the poles' range."""
        worst = int(np.argmax(self.rms_model)) if self.rms_model.size else 0
        d = {"n_compliant": int(self.columns.size), "signals": self.n_signals, "scheme": self.scheme,
             "model": "LTV first order, unit DC gain to the static line (RLS over an ensemble, memory 1 sample)",
             "rms_line_median": float(np.median(self.rms_line)), "rms_model_median": float(np.median(self.rms_model)),
             "rms_line_max": float(self.rms_line.max()), "rms_model_max": float(self.rms_model.max()),
             "pole_range": [float(self.pole.min()), float(self.pole.max())], "wall_s": self.wall_s}
        if names is not None and self.columns.size:
            d["worst_muscle"] = str(names[int(self.columns[worst])])
        return d


def identify_tendon(problem: Problem, columns: np.ndarray, lines: AffineContraction, activation: ActivationModel,
                    scheme: str = discretization.DEFAULT_SCHEME, *, n_signals: int = TENDON_SIGNALS,
                    seed: int = 0, curves: str = DEFAULT_CURVES) -> TendonIdentification:
    """Identify Phase I's tendon dynamics of the compliant muscles ``columns`` (module docstring).

    ``lines``: the block's affine contraction model (the static line of each muscle and sample);
    ``activation``: the activation dynamics for these columns (per-column time constants), which
    turn ``identification.burst_signals`` excitations (``GAIT_BURSTS``) into activations; ``scheme``:
    Phase II's activation scheme (the tendon's follows it: ``tendon_scheme``); ``curves``: the curve
    family of the exact dynamics (``physinv.physiology.curve_variants``), the one ``lines`` were fitted on.
    """
    t0 = time.perf_counter()
    cols = np.asarray(columns, int)
    K, Jc, ts = problem.n_samples, cols.size, problem.sample_period
    rng = np.random.default_rng(seed)
    u = burst_signals(n_signals * Jc, K, ts, rng=rng, **GAIT_BURSTS).reshape(n_signals, Jc, K).transpose(2, 0, 1)
    a = discretization.simulate(activation, u, ts, scheme=scheme)  # [K, S, Jc]
    fmax = np.asarray(problem.muscles.max_isometric_force)[cols]
    line = (lines.offset[:, None, cols] + lines.slope[:, None, cols] * a) / fmax
    tscheme = tendon_scheme(scheme)
    names = [problem.muscle_names[j] for j in cols]
    try:
        with naming(problem.time, muscle=names):
            ft, _ = simulate_compliant(problem.muscles.subset(cols), a, problem.lmt[:, cols], problem.vmt[:, cols], ts,
                                       scheme=tscheme, curves=curves)
    except PhysinvInputError as exc:
        raise PhysinvInputError(f"tendon identification of {names}: {exc}") from None
    try:
        model = fit_ltv_first_order(line, ft, ts=ts, memory=1.0)
    except IdentificationError as exc:
        raise PhysinvInputError(f"tendon identification failed: {exc}") from None
    sim = model.simulate(line)
    rms = lambda e: np.sqrt(np.mean(e * e, axis=(0, 1)))  # noqa: E731
    return TendonIdentification(cols, model.p, rms(line - ft), rms(sim - ft), int(n_signals), tscheme,
                                time.perf_counter() - t0)
