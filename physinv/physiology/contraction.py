"""Hill-type contraction (DeGroote-Fregly 2016 curves, OpenSim 4.6 conventions).

Geometry (constant-thickness pennation, as OpenSim): fiber width ``h = l_opt sin(alpha_0)``;
for a fiber length along the tendon ``l_MT - l_T``, the fiber length is
``l_M = sqrt(h^2 + (l_MT - l_T)^2)``, ``cos(alpha) = (l_MT - l_T)/l_M``; fiber velocity
``v_M = v_along cos(alpha)`` with ``v_along = v_MT - v_T``; normalized ``l~ = l_M/l_opt``,
``v~ = v_M/(v_max l_opt)`` (v_max in optimal fiber lengths per second).

Fiber force (normalized by F_max): ``a fL(l~) fV(v~) + fP(l~) + beta v~`` (fP omitted when
``ignore_passive_fiber_force``; beta = ``fiber_damping``), projected on the tendon by
``cos(alpha)``. fL, fV and the tendon curve fT are De Groote et al.'s, or another family's: every
function takes ``curves`` (``physinv.physiology.curve_variants``: Audu's Model 3, Hatze's), the
geometry, fP and the damping are the same in all.

* Rigid tendon (l_T = l_TS, v_T = 0): :func:`rigid_tendon_force_model` -- the tendon force is
  exactly affine in activation, ``F = offset + slope * a``
  (slope = F_max fL fV cos(alpha), offset = F_max cos(alpha) (fP + beta v~)); it reproduces
  OpenSim's ``fmax_eff`` and ``f_damping`` of the shared bundle.
* Compliant tendon, static: :func:`compliant_static_force` solves the fiber-tendon force
  equilibrium for the normalized tendon force; :func:`compliant_static_force_curve` evaluates it
  on equidistant activations (for the affine fit of [P08 sec. 5]).
* Compliant tendon, dynamic (implicit, normalized tendon force as state, De Groote et al.
  2016): :func:`compliant_dynamics_residual` (numpy/CasADi), integrated on the grid by
  :func:`tendon_force_integration_residual` (backward Euler or trapezoidal) and simulated by
  :func:`simulate_compliant`; :func:`tendon_force_bounds` bounds the tendon force so that every
  equation stays finite (and marks slack musculotendons, too short for any tension);
  :func:`compliant_state` gives the fiber length, velocity and tendon strain of a tendon state.

Shapes: data ``lmt``/``vmt`` are ``(K, J)`` (samples x muscles; any ``(..., J)`` works with
numpy); per-muscle parameters are ``(J,)``. For CasADi, all variables and data must share one
2-D shape; parameters are expanded automatically.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Mapping, NamedTuple

import numpy as np

from physinv.errors import IndexedInputError, PhysinvInputError, sample_muscle
from physinv.physiology import curve_variants
from physinv.physiology import curves as dgf
from physinv.physiology._roots import bracketed_root
from physinv.physiology.backend import is_symbolic, match_params, ops
from physinv.physiology.curve_variants import DEFAULT_CURVES

__all__ = [
    "MuscleParameters",
    "AffineForce",
    "rigid_tendon_force_model",
    "compliant_static_force",
    "compliant_static_force_curve",
    "static_force_curve",
    "compliant_dynamics_residual",
    "tendon_force_integration_residual",
    "tendon_scheme",
    "tendon_rates",
    "tendon_force_bounds",
    "TendonBounds",
    "evaluable_lengths",
    "short_musculotendons",
    "simulate_compliant",
    "compliant_state",
    "CompliantState",
    "TENDON_SCHEMES",
    "TENDON_FORCE_MIN",
    "PARAMETER_KEYS",
]

PARAMETER_KEYS: tuple[str, ...] = (
    "max_isometric_force",
    "optimal_fiber_length",
    "tendon_slack_length",
    "pennation_angle_at_optimal",
    "max_contraction_velocity",
    "tendon_strain_at_one_norm_force",
    "passive_fiber_strain_at_one_norm_force",
    "active_force_width_scale",
    "fiber_damping",
    "ignore_passive_fiber_force",
    "ignore_tendon_compliance",
)
_REQUIRED = PARAMETER_KEYS[:5]
_BOOL_KEYS = ("ignore_passive_fiber_force", "ignore_tendon_compliance")

# (check, requirement text, unit/hint) per numeric field.
_RULES: dict[str, tuple[Any, str, str]] = {
    "max_isometric_force": (lambda x: x > 0, "> 0", "N"),
    "optimal_fiber_length": (lambda x: x > 0, "> 0", "m"),
    "tendon_slack_length": (lambda x: x > 0, "> 0", "m"),
    "pennation_angle_at_optimal": (
        lambda x: (x >= 0) & (x < np.pi / 2),
        "in [0, pi/2)",
        "rad; did you pass degrees? use np.deg2rad",
    ),
    "max_contraction_velocity": (lambda x: x > 0, "> 0", "optimal fiber lengths per second, typically 10"),
    "tendon_strain_at_one_norm_force": (lambda x: x > 0, "> 0", "strain, default 0.049"),
    "passive_fiber_strain_at_one_norm_force": (lambda x: x > 0, "> 0", "strain, default 0.6"),
    "active_force_width_scale": (lambda x: x >= 1, ">= 1 (as OpenSim requires)", "default 1.0"),
    "fiber_damping": (lambda x: x >= 0, ">= 0", "default 0.0"),
}

TENDON_FORCE_MIN = -0.19
"""Lowest normalized tendon force of a compliant tendon (static solves, simulations and the
programs' bounds): De Groote et al.'s tendon curve is defined above -c3 = -0.2 (the exponential
series element of ``curve_variants`` above -0.2755); slightly negative values let
fiber damping during shortening pull as in the rigid model. The upper bound is OpenSim's 5, or
less where the fiber would get shorter than its minimum (:func:`tendon_force_bounds`)."""
TENDON_FORCE_MAX = dgf.MAX_NORM_TENDON_FORCE
MIN_FIBER_ALONG_TENDON = 1e-3
"""Floor (in optimal fiber lengths) of the fiber's length along the tendon within the bounds of
:func:`tendon_force_bounds`, for fibers whose width alone exceeds the minimum fiber length: there
cos(alpha) = along/l_M stays positive and, with zero pennation, l_M = |along| stays away from 0."""


class MuscleParameterError(IndexedInputError):
    """A parameter of muscle ``index`` (the first of ``count``) outside its domain. Its message says
    "muscle #index"; a caller that knows the names says them (`named`; `describe`, with the file)."""

    def __init__(self, key: str, index: int, value: float, requirement: str, unit: str, count: int) -> None:
        self.key, self.index, self.value, self.requirement, self.unit, self.count = \
            key, index, value, requirement, unit, count
        super().__init__(f"MuscleParameters.{key} of {{at}} = {value:.4g} must be finite and {requirement} ({unit}); "
                         f"{count} muscle(s) affected -- fix the model parameters", [("muscle", index)])

    def describe(self, muscle: str, where: str = "") -> str:
        """The message for muscle name ``muscle``, the parameters being ``where`` (e.g. "in model.osim")."""
        unit, _, hint = self.unit.partition(";")
        value = f"{self.value:.4g} {unit}" if unit in ("N", "m", "rad") else f"{self.value:.4g} ({unit})"
        return (f"{self.key} of muscle {muscle!r} is {value}; it must be finite and {self.requirement}"
                f"{' (' + hint.strip() + ')' if hint else ''}; {self.count} muscle(s) affected: fix the model "
                f"parameters{' ' + where if where else ''}")


@dataclass(frozen=True, eq=False)
class MuscleParameters:
    """Per-muscle Hill-type (DeGrooteFregly2016) parameters, arrays of shape ``(J,)``.

    Scalars are broadcast to all J muscles (J is taken from ``max_isometric_force``). Units:
    N, m, m, rad, optimal fiber lengths per second. Boolean flags: ``ignore_passive_fiber_force``
    (default False) and ``ignore_tendon_compliance`` (default True: rigid tendon, as
    MocoInverse's ``ModOpIgnoreTendonCompliance``). Arrays are read-only.
    """

    max_isometric_force: Any
    optimal_fiber_length: Any
    tendon_slack_length: Any
    pennation_angle_at_optimal: Any
    max_contraction_velocity: Any
    tendon_strain_at_one_norm_force: Any = 0.049
    passive_fiber_strain_at_one_norm_force: Any = 0.6
    active_force_width_scale: Any = 1.0
    fiber_damping: Any = 0.0
    ignore_passive_fiber_force: Any = False
    ignore_tendon_compliance: Any = True

    def __post_init__(self) -> None:
        fmax = self._as_float("max_isometric_force", self.max_isometric_force, None)
        if fmax.ndim != 1 or fmax.size == 0:
            raise PhysinvInputError(
                "MuscleParameters.max_isometric_force must be a 1-D array with one value per muscle "
                f"(N), got shape {fmax.shape}"
            )
        n = fmax.size
        for key in PARAMETER_KEYS:
            raw = getattr(self, key)
            if key in _BOOL_KEYS:
                arr = self._as_bool(key, raw, n)
            else:
                arr = fmax if key == "max_isometric_force" else self._as_float(key, raw, n)
                ok, req, hint = _RULES[key]
                with np.errstate(invalid="ignore"):
                    bad = ~(np.isfinite(arr) & ok(arr))
                if bad.any():
                    j = int(np.flatnonzero(bad)[0])
                    raise MuscleParameterError(key, j, float(arr[j]), req, hint, int(bad.sum()))
            arr = arr.copy()
            arr.setflags(write=False)
            object.__setattr__(self, key, arr)

    @staticmethod
    def _as_float(key: str, raw: Any, n: int | None) -> np.ndarray:
        try:
            arr = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise PhysinvInputError(f"MuscleParameters.{key} must be numeric, got {raw!r}") from None
        if n is None:
            return arr
        if arr.ndim == 0:
            return np.full(n, float(arr))
        if arr.shape != (n,):
            raise PhysinvInputError(
                f"MuscleParameters.{key} must be a scalar or have shape ({n},) (one value per muscle, "
                f"like max_isometric_force), got shape {arr.shape}"
            )
        return arr

    @staticmethod
    def _as_bool(key: str, raw: Any, n: int) -> np.ndarray:
        arr = np.asarray(raw)
        if arr.dtype != bool:
            if not (np.issubdtype(arr.dtype, np.number) and np.all(np.isin(arr, (0, 1)))):
                raise PhysinvInputError(f"MuscleParameters.{key} must be boolean (True/False per muscle), got {raw!r}")
            arr = arr.astype(bool)
        if arr.ndim == 0:
            return np.full(n, bool(arr))
        if arr.shape != (n,):
            raise PhysinvInputError(
                f"MuscleParameters.{key} must be a bool or have shape ({n},), got shape {arr.shape}"
            )
        return arr

    # ------------------------------------------------------------------------------------
    @property
    def n_muscles(self) -> int:
        return int(self.max_isometric_force.size)

    def subset(self, indices: Any) -> "MuscleParameters":
        """Parameters of the muscles ``indices`` (int array, list, slice or boolean mask)."""
        idx = indices if isinstance(indices, slice) else np.asarray(indices)
        try:
            return MuscleParameters(**{k: getattr(self, k)[idx] for k in PARAMETER_KEYS})
        except IndexError as exc:
            raise PhysinvInputError(f"MuscleParameters.subset: bad muscle indices for {self.n_muscles} muscles: {exc}") from None

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Dict of (writable copies of) the arrays, keys = ``PARAMETER_KEYS``."""
        return {k: np.array(getattr(self, k)) for k in PARAMETER_KEYS}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, Any]) -> "MuscleParameters":
        """Inverse of :meth:`to_arrays`; optional keys may be missing (defaults), unknown keys are refused."""
        unknown = set(arrays) - set(PARAMETER_KEYS)
        if unknown:
            raise PhysinvInputError(
                f"MuscleParameters.from_arrays: unknown key(s) {sorted(unknown)}; allowed: {list(PARAMETER_KEYS)}"
            )
        missing = [k for k in _REQUIRED if k not in arrays]
        if missing:
            raise PhysinvInputError(f"MuscleParameters.from_arrays: missing required key(s) {missing}")
        return cls(**{k: arrays[k] for k in PARAMETER_KEYS if k in arrays})

    @classmethod
    def from_bundle(cls, bundle: Mapping[str, Any]) -> "MuscleParameters":
        """From an exported bundle (``np.load('bundle.npz')``): keys ``param_<name>`` and ``flag_<name>``."""
        d = {}
        for k in PARAMETER_KEYS:
            key = ("flag_" if k in _BOOL_KEYS else "param_") + k
            if key in bundle:
                d[k] = np.asarray(bundle[key])
            elif k in _REQUIRED:
                raise PhysinvInputError(f"MuscleParameters.from_bundle: the bundle has no array {key!r}")
        return cls(**d)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MuscleParameters):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in PARAMETER_KEYS)

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class AffineForce:
    """Tendon force affine in activation: ``F = offset + slope * a`` (arrays ``(K, J)``, N).

    Also carries the fiber state it was computed at (normalized fiber length and velocity,
    cos of pennation). Exact for a rigid tendon.
    """

    offset: Any
    slope: Any
    norm_fiber_length: Any
    norm_fiber_velocity: Any
    cos_pennation: Any

    def force(self, a: Any) -> Any:
        """Tendon force (N) at activation ``a`` (numpy or CasADi of the same shape)."""
        return self.offset + self.slope * a

    def subset(self, indices: Any) -> "AffineForce":
        """The columns (muscles, last axis) ``indices``."""
        idx = indices if isinstance(indices, slice) else np.asarray(indices)
        return AffineForce(*(np.asarray(getattr(self, f))[..., idx] for f in
                             ("offset", "slope", "norm_fiber_length", "norm_fiber_velocity", "cos_pennation")))

    def out_of_domain(self) -> np.ndarray:
        """Mask of samples outside the curves' intended domain: l~ not in [0.2, 1.8] or |v~| > 1."""
        nfl = np.asarray(self.norm_fiber_length)
        nfv = np.asarray(self.norm_fiber_velocity)
        return (nfl < dgf.MIN_NORM_FIBER_LENGTH) | (nfl > dgf.MAX_NORM_FIBER_LENGTH) | (np.abs(nfv) > 1.0)


# ------------------------------------------------------------------------------------------
# The equations (written once; numpy or CasADi).
def _view(params: MuscleParameters, variables: tuple[Any, ...], extra_dims: int = 0,
          curves: str = DEFAULT_CURVES) -> SimpleNamespace:
    """Parameters shaped for ``variables``: (J,)+(1,)*extra_dims for numpy, the CasADi shape else;
    ``curves``: the curve family (``physinv.physiology.curve_variants``) every equation evaluates."""
    if not isinstance(params, MuscleParameters):
        raise PhysinvInputError(f"params must be a MuscleParameters, got {type(params).__name__}")
    curve_variants.check_curves(curves)
    p = params
    width = p.optimal_fiber_length * np.sin(p.pennation_angle_at_optimal)
    raw = dict(
        fmax=p.max_isometric_force,
        lopt=p.optimal_fiber_length,
        lts=p.tendon_slack_length,
        width=width,
        vmax=p.max_contraction_velocity * p.optimal_fiber_length,  # m/s
        vmax_rel=p.max_contraction_velocity,  # optimal fiber lengths per second
        eps_t=p.tendon_strain_at_one_norm_force,
        eps_p=p.passive_fiber_strain_at_one_norm_force,
        scale=p.active_force_width_scale,
        beta=p.fiber_damping,
        keep_passive=(~p.ignore_passive_fiber_force).astype(float),
    )
    if not is_symbolic(*variables):
        tail = (1,) * extra_dims
        return SimpleNamespace(curves=curves, **{k: np.asarray(v, dtype=float).reshape(v.shape + tail)
                                                 for k, v in raw.items()})
    vals = match_params(variables, *raw.values())
    return SimpleNamespace(curves=curves, **dict(zip(raw, vals)))


def _fiber_state(P: SimpleNamespace, along: Any, v_along: Any):
    """Fiber kinematics from fiber length/velocity along the tendon -> (l~, v~, cos alpha)."""
    m = ops(along, v_along)
    fiber_length = m.sqrt(along * along + P.width * P.width)
    cos_alpha = along / fiber_length
    norm_length = fiber_length / P.lopt
    norm_velocity = v_along * cos_alpha / P.vmax
    return norm_length, norm_velocity, cos_alpha


def _fiber_terms(P: SimpleNamespace, norm_length: Any, norm_velocity: Any):
    """(active multiplier fL fV, passive+damping normalized force) along the fiber."""
    m = ops(norm_length, norm_velocity)
    fl, fv = curve_variants.active_multipliers(P.curves, norm_length, norm_velocity, P.vmax_rel, P.scale)
    fp = dgf.passive_force_length(norm_length, P.eps_p)
    fp = m.where(P.keep_passive > 0.5, fp, 0.0 * norm_length)
    return fl * fv, fp + P.beta * norm_velocity


def _compliant_fiber(P, norm_tendon_force, d_norm_tendon_force, lmt, vmt):
    """Fiber state (l~, v~, cos alpha) of a compliant tendon at (F~T, dF~T/dt): tendon length
    l_TS fT^-1(F~T), tendon velocity l_TS dF~T/dt / fT'(F~T) (fT' in closed form at the force)."""
    ltn = curve_variants.tendon_force_length_inverse(P.curves, norm_tendon_force, P.eps_t)
    along = lmt - P.lts * ltn
    stiffness = curve_variants.tendon_stiffness_at_force(P.curves, norm_tendon_force, P.eps_t)
    tendon_velocity = P.lts * d_norm_tendon_force / stiffness
    return _fiber_state(P, along, vmt - tendon_velocity)


def _equilibrium_residual(P, a, norm_tendon_force, d_norm_tendon_force, lmt, vmt):
    """(a fL fV + fP + beta v~) cos(alpha) - F~T with the tendon state (F~T, dF~T/dt)."""
    nfl, nfv, cos_alpha = _compliant_fiber(P, norm_tendon_force, d_norm_tendon_force, lmt, vmt)
    active, passive = _fiber_terms(P, nfl, nfv)
    return (a * active + passive) * cos_alpha - norm_tendon_force


# ------------------------------------------------------------------------------------------
def _check_data(params: MuscleParameters, lmt: Any, vmt: Any, *, need_vmt: bool = True):
    if not isinstance(params, MuscleParameters):
        raise PhysinvInputError(f"params must be a MuscleParameters, got {type(params).__name__}")
    if is_symbolic(lmt, vmt):
        return lmt, vmt
    lmt = np.asarray(lmt, dtype=float)
    J = params.n_muscles
    if lmt.ndim == 0 or lmt.shape[-1] != J:
        raise PhysinvInputError(
            f"lmt must have the muscles on its last axis ({J} muscles, e.g. shape (K, {J})), got shape {lmt.shape}"
        )
    if vmt is None:
        if need_vmt:
            raise PhysinvInputError("vmt (musculotendon lengthening speed, m/s) is required")
        vmt = np.zeros_like(lmt)
    vmt = np.asarray(vmt, dtype=float)
    if vmt.shape != lmt.shape:
        raise PhysinvInputError(f"vmt must have the shape of lmt {lmt.shape}, got {vmt.shape}")
    for name, x in (("lmt", lmt), ("vmt", vmt)):
        if not np.all(np.isfinite(x)):
            idx = tuple(int(i) for i in np.argwhere(~np.isfinite(x))[0])
            raise IndexedInputError(f"{name} contains NaN or inf (first at {{at}}); fill or drop those samples",
                                    sample_muscle(idx))
    return lmt, vmt


def rigid_tendon_force_model(params: MuscleParameters, lmt: Any, vmt: Any, curves: str = DEFAULT_CURVES) -> AffineForce:
    """Rigid-tendon tendon force, exactly affine in activation.

    ``lmt`` (m) and ``vmt`` (m/s) of shape ``(K, J)``. Fiber length along the tendon
    ``lmt - l_TS``; ``F = slope * a + offset`` with ``slope = F_max fL fV cos(alpha)`` (OpenSim's
    ``fmax_eff``) and ``offset = F_max cos(alpha) (fP + beta v~)`` (``f_passive_tendon +
    f_damping``; fP = 0 for muscles with ``ignore_passive_fiber_force``); fL, fV of the curve family
    ``curves`` (``physinv.physiology.curve_variants``; the passive force is De Groote et al.'s in every one).
    """
    lmt, vmt = _check_data(params, lmt, vmt)
    P = _view(params, (lmt, vmt), curves=curves)
    along = lmt - P.lts
    if not is_symbolic(along):
        bad = along <= 0
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise IndexedInputError(
                f"rigid tendon: lmt <= tendon_slack_length for {int(bad.sum())} sample(s) (first: {{at}}); the fiber "
                "would have no length along the tendon -- check units (m) and the tendon slack length, or give the "
                "muscle a compliant tendon", sample_muscle(idx))
    nfl, nfv, cos_alpha = _fiber_state(P, along, vmt)
    active, passive = _fiber_terms(P, nfl, nfv)
    return AffineForce(
        offset=P.fmax * cos_alpha * passive,
        slope=P.fmax * active * cos_alpha,
        norm_fiber_length=nfl,
        norm_fiber_velocity=nfv,
        cos_pennation=cos_alpha,
    )


def compliant_dynamics_residual(
    params: MuscleParameters,
    a: Any,
    norm_tendon_force: Any,
    d_norm_tendon_force: Any,
    lmt: Any,
    vmt: Any,
    curves: str = DEFAULT_CURVES,
) -> Any:
    """Fiber-tendon equilibrium residual of the implicit compliant-tendon model (De Groote 2016).

    Given the normalized tendon force F~T and its time derivative dF~T/dt: tendon length
    ``l_TS fT^-1(F~T)``, fiber length along the tendon ``lmt - l_T``, tendon velocity
    ``l_TS dF~T/dt / fT'(l~T)``, fiber velocity ``(vmt - v_T) cos(alpha)``; returns
    ``(a fL fV + fP + beta v~) cos(alpha) - F~T`` (normalized by F_max; the sign is opposite to
    OpenSim's ``calcEquilibriumResidual``, which is in newtons). Numpy or CasADi (all variables
    and data of one shape, e.g. ``(K, J)``). fL, fV and fT of the curve family ``curves``
    (``physinv.physiology.curve_variants``: Audu's and Hatze's with their exponential series element).
    """
    lmt, vmt = _check_data(params, lmt, vmt)
    variables = (a, norm_tendon_force, d_norm_tendon_force, lmt, vmt)
    P = _view(params, variables, curves=curves)
    return _equilibrium_residual(P, a, norm_tendon_force, d_norm_tendon_force, lmt, vmt)


TENDON_SCHEMES = ("backward_euler", "trapezoidal")
"""Integration of the tendon force (``tendon_force_integration_residual``)."""


def tendon_scheme(activation_scheme: str) -> str:
    """The tendon force's integration for an activation scheme: the trapezoidal rule with the
    trapezoidal activation dynamics, else backward Euler (``tendon_force_integration_residual``
    says why it is the default)."""
    return "trapezoidal" if activation_scheme == "trapezoidal" else "backward_euler"


def tendon_rates(norm_tendon_force: np.ndarray, ts: float, scheme: str = "backward_euler") -> np.ndarray:
    """dF~T/dt [K, J] (1/s) that satisfies ``tendon_force_integration_residual`` = 0 for the forces
    [K, J], with dF~T/dt = 0 at the first sample."""
    f = np.asarray(norm_tendon_force, float)
    d = np.zeros_like(f)
    step = np.diff(f, axis=0) / ts
    if scheme == "backward_euler":
        d[1:] = step
    else:
        for k in range(1, f.shape[0]):
            d[k] = 2.0 * step[k - 1] - d[k - 1]
    return d


def tendon_force_integration_residual(norm_tendon_force: Any, d_norm_tendon_force: Any, ts: float,
                                      scheme: str = "backward_euler") -> Any:
    """The rule linking F~T to dF~T/dt over a uniform grid of step ``ts`` (s), rows k = 0..K−2 of
    [K, J] inputs, divided by ``ts`` (units 1/s, like dF~T/dt):

    * ``backward_euler``: (F~T[k+1] − F~T[k])/ts − dF~T/dt[k+1]. L-stable, and dF~T/dt[k+1] is
      the backward difference: unique given the forces (dF~T/dt[0] only enters the first sample's
      equilibrium and the initial condition);
    * ``trapezoidal``: (F~T[k+1] − F~T[k])/ts − (dF~T/dt[k+1] + dF~T/dt[k])/2. Second order, but
      only pairs of rates are tied: where the fiber force does not depend on the rate (an inactive
      fiber without damping) an alternating rate pattern costs nothing.

    Numpy or CasADi (row slicing is the same in both)."""
    f, df = norm_tendon_force, d_norm_tendon_force
    if scheme == "backward_euler":
        return (f[1:, :] - f[:-1, :]) / ts - df[1:, :]
    if scheme == "trapezoidal":
        return (f[1:, :] - f[:-1, :]) / ts - 0.5 * (df[1:, :] + df[:-1, :])
    raise PhysinvInputError(f"tendon scheme must be one of {TENDON_SCHEMES}, got {scheme!r}")


class TendonBounds(NamedTuple):
    """Bounds of the normalized tendon force of compliant tendons, arrays [K, J]
    (:func:`tendon_force_bounds`); ``slack``: samples where the musculotendon is too short for any
    tension (lower = upper = 0 there)."""

    lower: np.ndarray
    upper: np.ndarray
    slack: np.ndarray


def _force_bounds(P: SimpleNamespace, lmt: np.ndarray) -> TendonBounds:
    """:func:`tendon_force_bounds` on parameters shaped for ``lmt``."""
    lmin = dgf.MIN_NORM_FIBER_LENGTH * P.lopt
    along_min = np.sqrt(np.maximum(lmin * lmin - P.width * P.width, (MIN_FIBER_ALONG_TENDON * P.lopt) ** 2))
    with np.errstate(over="ignore"):
        hi = np.minimum(TENDON_FORCE_MAX, curve_variants.tendon_force_length(P.curves, (lmt - along_min) / P.lts, P.eps_t))
    slack = hi <= 0.0
    return TendonBounds(np.where(slack, 0.0, TENDON_FORCE_MIN), np.where(slack, 0.0, hi), slack)


def _evaluable(P: SimpleNamespace, lmt: np.ndarray, slack: np.ndarray) -> np.ndarray:
    """``lmt`` with the slack samples replaced by l_TS + l_opt (a length every equation is finite at),
    for evaluating vectorized expressions whose slack entries are not used."""
    return np.where(slack, P.lts + P.lopt, lmt)


def tendon_force_bounds(params: MuscleParameters, lmt: Any, curves: str = DEFAULT_CURVES) -> TendonBounds:
    """Bounds [K, J] of the normalized tendon force F~T of compliant tendons at musculotendon lengths
    ``lmt`` (m): ``TENDON_FORCE_MIN`` (above the tendon curve's pole at -0.2), and the smaller of
    OpenSim's 5 and the force at which the fiber is at its minimum length (l~ = 0.2, the curves'
    domain; along the tendon at least ``MIN_FIBER_ALONG_TENDON`` optimal lengths). The tendon curve
    is monotone, so these force bounds are the fiber-length bounds: within them every equation of
    the compliant model is finite (fiber length > 0, cos(alpha) > 0, fT' > 0), whatever the
    activation and dF~T/dt.

    Where that upper bound is <= 0 the musculotendon is so short (lmt <= l_TS + the fiber's minimum
    length along the tendon) that it carries no tension: a slack tendon, which buckles rather than
    pushes (DeGroote–Fregly's curve would need a compressed tendon there). Those samples are
    ``slack``, with F~T fixed at 0 (bounds 0, 0) and no fiber–tendon equilibrium (the fiber's length
    is undetermined; the programs drop those rows, the outputs give the fiber its minimum length).
    ``curves``: the family whose tendon curve the force is on (``physinv.physiology.curve_variants``;
    every family's is 0 at the slack length, so the slack samples are the same for all)."""
    lmt, _ = _check_data(params, lmt, None, need_vmt=False)
    return _force_bounds(_view(params, (lmt,), curves=curves), lmt)


def evaluable_lengths(params: MuscleParameters, lmt: Any) -> tuple[np.ndarray, np.ndarray]:
    """(``lmt`` with the slack samples of :func:`tendon_force_bounds` replaced by l_TS + l_opt, the
    slack mask) [K, J]: lengths at which a vectorized compliant residual is finite everywhere; its
    slack entries are then dropped by the caller."""
    lmt, _ = _check_data(params, lmt, None, need_vmt=False)
    P = _view(params, (lmt,))
    slack = _force_bounds(P, lmt).slack
    return _evaluable(P, lmt, slack), slack


def short_musculotendons(params: MuscleParameters, lmt: Any, compliant: Any) -> np.ndarray:
    """[K, J] mask of samples where a muscle's musculotendon cannot be represented: with a rigid
    tendon (``compliant`` False) lmt <= l_TS (no fiber along the tendon). A compliant tendon
    represents every length (too short a musculotendon is slack: :func:`tendon_force_bounds`)."""
    lmt, _ = _check_data(params, lmt, None, need_vmt=False)
    P = _view(params, (lmt,))
    comp = np.broadcast_to(np.asarray(compliant, bool), lmt.shape)
    return ~comp & (lmt - P.lts <= 0)


@dataclass(frozen=True)
class CompliantState:
    """The fiber and tendon of compliant muscles at a tendon state, arrays [K, J], named as OpenSim's
    DeGrooteFregly2016Muscle outputs: ``normalized_tendon_force`` F~T, ``normalized_fiber_length``
    l~, ``normalized_fiber_velocity`` v~ (v_M / (v_max l_opt)), ``tendon_strain`` (l_T - l_TS)/l_TS,
    and ``cos_pennation``."""

    normalized_tendon_force: np.ndarray
    normalized_fiber_length: np.ndarray
    normalized_fiber_velocity: np.ndarray
    tendon_strain: np.ndarray
    cos_pennation: np.ndarray


def compliant_state(params: MuscleParameters, norm_tendon_force: Any, d_norm_tendon_force: Any, lmt: Any,
                    vmt: Any, curves: str = DEFAULT_CURVES) -> CompliantState:
    """Fiber length, velocity and tendon strain of compliant tendons at (F~T, dF~T/dt) [K, J] (numpy),
    on the tendon curve of the family ``curves``."""
    lmt, vmt = _check_data(params, lmt, vmt)
    f = np.asarray(norm_tendon_force, float)
    P = _view(params, (lmt,), curves=curves)
    slack = _force_bounds(P, lmt).slack
    nfl, nfv, cos_alpha = _compliant_fiber(P, f, np.asarray(d_norm_tendon_force, float), _evaluable(P, lmt, slack), vmt)
    strain = curve_variants.tendon_force_length_inverse(P.curves, f, P.eps_t) - 1.0
    # slack samples: no tension, the fiber at its minimum length (its length is undetermined there)
    lmin = np.broadcast_to(dgf.MIN_NORM_FIBER_LENGTH, nfl.shape)
    width_cos = np.sqrt(np.maximum(1.0 - (P.width / (dgf.MIN_NORM_FIBER_LENGTH * P.lopt)) ** 2, 0.0))
    return CompliantState(np.where(slack, 0.0, f), np.where(slack, lmin, nfl), np.where(slack, 0.0, nfv),
                          np.where(slack, 0.0, strain), np.where(slack, np.broadcast_to(width_cos, nfl.shape), cos_alpha))


SIMULATION_BRACKETS = (0.02, 0.1, 0.5)
"""Widths (normalized force) of the brackets next to the previous force that each step of
:func:`simulate_compliant` tries before the whole bounds."""


def simulate_compliant(params: MuscleParameters, a: Any, lmt: Any, vmt: Any, ts: float, *,
                       initial: Any = None, scheme: str = "backward_euler",
                       curves: str = DEFAULT_CURVES) -> tuple[np.ndarray, np.ndarray]:
    """The compliant tendon's normalized force F~T and its rate dF~T/dt (1/s) along activations
    ``a`` and musculotendon lengths/speeds ``lmt``, ``vmt`` (m, m/s), all [K, ...] with time first
    and the muscles last (extra axes in between, e.g. [K, S, J] for S activation signals, broadcast
    against lmt[:, None, :]).

    The implicit dynamics (:func:`compliant_dynamics_residual` = 0) integrated on the uniform grid
    of step ``ts`` (s) with ``scheme`` (``tendon_force_integration_residual``): at each sample the
    residual is solved for F~T within :func:`tendon_force_bounds` (vectorized bracketed root; slack
    samples F~T = 0; where no force within the bounds balances the fiber, ``_unbalanced``).
    ``initial``: F~T at the first sample (default: static equilibrium, dF~T/dt(0) = 0, as the
    programs' steady initial condition). ``curves``: the curve family (``physinv.physiology.curve_variants``)."""
    if scheme not in TENDON_SCHEMES:
        raise PhysinvInputError(f"tendon scheme must be one of {TENDON_SCHEMES}, got {scheme!r}")
    lmt, vmt = _check_data(params, lmt, vmt)
    a = _activation(a)
    extra = max(a.ndim - lmt.ndim, 0)
    lmt_e = lmt.reshape(lmt.shape[:1] + (1,) * extra + lmt.shape[1:])
    shape = np.broadcast_shapes(a.shape, lmt_e.shape)
    lmt_b = np.broadcast_to(lmt_e, shape)
    vmt_b = np.broadcast_to(vmt.reshape(lmt_e.shape), shape)
    a = np.broadcast_to(a, shape)
    P = _view(params, (a,), curves=curves)
    lo_all, hi_all, slack = _force_bounds(P, lmt_b)
    lmt_b = _evaluable(P, lmt_b, slack)
    K = shape[0]
    ft = np.empty(shape)
    dft = np.zeros(shape)
    if initial is None:
        ft[0], _ = _solve_static_at(P, a[0], lmt_b[0], vmt_b[0], lo_all[0], hi_all[0], slack[0])
    else:
        ft[0] = np.broadcast_to(np.asarray(initial, float), shape[1:])
    for k in range(1, K):
        prev, dprev = ft[k - 1], dft[k - 1]
        if scheme == "backward_euler":
            rate = lambda f: (f - prev) / ts  # noqa: E731
        else:
            rate = lambda f: 2.0 * (f - prev) / ts - dprev  # noqa: E731

        def fun(f, active, k=k, rate=rate):
            return _equilibrium_residual(P, a[k], f, rate(f), lmt_b[k], vmt_b[k]), None

        lo, hi = lo_all[k], hi_all[k]
        # A bracket next to the previous force first: the residual falls as the tendon force rises, so
        # the root lies on the side the residual at the previous force points to; widths of
        # SIMULATION_BRACKETS from it (one residual evaluation each), the whole bounds where none holds
        # a sign change (about 8 evaluations a step instead of 14 on the whole bounds).
        x0 = np.clip(prev, lo, hi)
        r0, _ = fun(x0, None)
        side = np.where(r0 > 0, 1.0, -1.0)
        blo, bhi = lo.copy(), hi.copy()
        found = np.asarray(r0 == 0) | slack[k]
        for width in SIMULATION_BRACKETS:
            trial = np.clip(x0 + side * width, lo, hi)
            r, _ = fun(trial, None)
            new = ~found & (np.sign(r) != np.sign(r0))
            blo, bhi = np.where(new, np.minimum(x0, trial), blo), np.where(new, np.maximum(x0, trial), bhi)
            found |= new
            if found.all():
                break
        f, _, ok = bracketed_root(fun, blo, bhi, x0=x0, ftol=1e-12, xtol=1e-14)
        ok = ok | slack[k]
        f = np.where(slack[k], 0.0, _unbalanced(fun, f, ok, lo, hi))
        ft[k], dft[k] = f, rate(f)
    return ft, dft


def _solve_static(params: MuscleParameters, a: np.ndarray, lmt: np.ndarray, vmt: np.ndarray, extra_dims: int,
                  curves: str):
    """Normalized tendon force at static equilibrium (dF~T/dt = 0), vectorized."""
    P = _view(params, (a, lmt, vmt), extra_dims, curves)
    shape = np.broadcast_shapes(a.shape, lmt.shape, vmt.shape)
    a, lmt, vmt = (np.broadcast_to(x, shape) for x in (a, lmt, vmt))
    # Upper end: F~T = 5 or the tendon length at which the fiber reaches its minimum length
    # (:func:`tendon_force_bounds`; there the residual is < 0 unless the fiber is stretched).
    lo, hi, slack = (np.broadcast_to(x, shape) for x in _force_bounds(P, lmt))
    return _solve_static_at(P, a, _evaluable(P, lmt, slack), vmt, lo, hi, slack)


def _unbalanced(fun: Any, f: np.ndarray, ok: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The tendon force where no force within [lo, hi] balances the fiber (``ok`` False; the residual
    keeps one sign over the bounds): the fiber cannot pull against even the slackest tendon (shortening
    faster than it can, or at its minimum length), residual < 0 throughout -> no tension, F~T = 0
    (within the bounds); the fiber pulls harder than the stiffest tendon (stretched far beyond its
    passive range), residual > 0 -> the upper bound."""
    if ok.all():
        return f
    res, _ = fun(lo, ~ok)
    return np.where(ok, f, np.where(np.asarray(res) < 0, np.clip(0.0, lo, hi), hi))


def _solve_static_at(P: SimpleNamespace, a: np.ndarray, lmt: np.ndarray, vmt: np.ndarray, lo: np.ndarray,
                     hi: np.ndarray, slack: np.ndarray):
    """The static equilibrium's F~T within [lo, hi] (arrays of one shape; 0 where ``slack``; where no
    force within the bounds balances the fiber, ``_unbalanced``), and P."""
    shape = lo.shape
    zero = np.zeros(shape)

    def fun(ft, active):
        return _equilibrium_residual(P, a, ft, zero, lmt, vmt), None

    # Start at the rigid-tendon force.
    nfl, nfv, cos_alpha = _fiber_state(P, np.maximum(lmt - P.lts, 1e-9 * P.lopt), vmt)
    act, pas = _fiber_terms(P, nfl, nfv)
    x0 = np.clip((a * act + pas) * cos_alpha, lo, hi)
    ft, res, bracketed = bracketed_root(fun, lo, hi, x0=x0, ftol=1e-13, xtol=1e-15)
    return np.where(slack, 0.0, _unbalanced(fun, ft, bracketed | slack, lo, hi)), P


def compliant_static_force(params: MuscleParameters, a: Any, lmt: Any, vmt: Any = None,
                           curves: str = DEFAULT_CURVES) -> np.ndarray:
    """Tendon force (N) of the compliant-tendon model at static fiber-tendon equilibrium.

    Solves ``fT(l~T) = (a fL fV + fP + beta v~) cos(alpha)`` for every sample and muscle
    (vectorized safeguarded false position/bisection on the normalized tendon force within
    :func:`tendon_force_bounds`, to |residual| <= 1e-13; 0 where the tendon is slack; where no force
    within the bounds balances the fiber: 0 if the fiber cannot pull, the upper bound if it pulls
    harder than the stiffest tendon). ``a`` broadcasts against ``lmt`` ``(K, J)``.

    Fiber velocity: "static" means the tendon force is not changing (dF~T/dt = 0, the same
    assumption as OpenSim's ``computeInitialFiberEquilibrium``), so the tendon length is
    constant and the whole musculotendon speed goes to the fiber: ``v_M = vmt cos(alpha)``
    (this overestimates |v_M| a little: in reality the tendon takes a share). ``vmt=None``
    means isometric (v~ = 0: fV = 1, no damping). With this choice the result solves
    ``compliant_dynamics_residual(params, a, F/F_max, 0, lmt, vmt) = 0`` and tends to the
    rigid-tendon force as the tendon strain goes to 0. The muscles' ``ignore_tendon_compliance``
    flags are not consulted (see :func:`static_force_curve`). ``curves``: the curve family
    (``physinv.physiology.curve_variants``).
    """
    lmt, vmt = _check_data(params, lmt, vmt, need_vmt=False)
    a = _activation(a)
    ft, P = _solve_static(params, a, lmt, vmt, 0, curves)
    return P.fmax * ft


def compliant_static_force_curve(params: MuscleParameters, lmt: Any, vmt: Any = None, n_points: int = 11,
                                 curves: str = DEFAULT_CURVES) -> np.ndarray:
    """:func:`compliant_static_force` at ``n_points`` equidistant activations in [0, 1].

    Returns shape ``(K, J, P)`` (N), activation ``np.linspace(0, 1, n_points)`` on the last axis,
    for the least-squares affine fit ``F ~ v + w a`` of [P08 sec. 5].
    """
    lmt, vmt = _check_data(params, lmt, vmt, need_vmt=False)
    acts = _grid(n_points)
    ft, P = _solve_static(params, acts, lmt[..., None], vmt[..., None], 1, curves)
    return P.fmax * ft


def static_force_curve(params: MuscleParameters, lmt: Any, vmt: Any = None, n_points: int = 11,
                       curves: str = DEFAULT_CURVES) -> np.ndarray:
    """Static tendon force (N) on equidistant activations, per muscle by its tendon flag.

    Muscles with ``ignore_tendon_compliance`` use the (exactly affine) rigid-tendon model, the
    others :func:`compliant_static_force_curve`, both of the curve family ``curves``. Shape ``(K, J, P)``.
    """
    lmt, vmt = _check_data(params, lmt, vmt, need_vmt=False)
    acts = _grid(n_points)
    out = np.empty(lmt.shape + (n_points,))
    rigid = params.ignore_tendon_compliance
    if rigid.any():
        idx = np.flatnonzero(rigid)
        aff = rigid_tendon_force_model(params.subset(idx), lmt[..., idx], vmt[..., idx], curves)
        out[..., idx, :] = aff.offset[..., None] + aff.slope[..., None] * acts
    if (~rigid).any():
        idx = np.flatnonzero(~rigid)
        out[..., idx, :] = compliant_static_force_curve(params.subset(idx), lmt[..., idx], vmt[..., idx], n_points,
                                                        curves)
    return out


def _grid(n_points: int) -> np.ndarray:
    if not isinstance(n_points, (int, np.integer)) or n_points < 2:
        raise PhysinvInputError(f"n_points must be an integer >= 2, got {n_points!r}")
    return np.linspace(0.0, 1.0, int(n_points))


def _activation(a: Any) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if not np.all(np.isfinite(a)):
        raise PhysinvInputError("a (activation) contains NaN or inf values")
    return a
