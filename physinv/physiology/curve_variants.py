"""The contraction curves of a curve family (the ``curves`` option), numpy and CasADi from one source.

physinv's contraction model (:mod:`physinv.physiology.contraction`) is written on four curves: the
active force-length fL(l~) and force-velocity fV(v~) multipliers of the fiber, and the tendon's
force-length curve fT(l~T) with its inverse and its stiffness at a force. A family (``CURVES``)
supplies them, for rigid tendons (``F = offset + slope a``, ``slope = F0 fL fV cos(alpha)``) and for
compliant ones (the static fiber-tendon equilibrium, the implicit contraction dynamics):

* ``degroote_fregly``: De Groote et al. 2016 as OpenSim 4.6 implements them (:mod:`~physinv.physiology.curves`;
  physinv's default);
* ``audu``: Audu & Davy's Model 3 (thesis eqs. 2.5, 2.18 and 2.23): the Gaussian force-length
  ``f2 = exp(-(l~ - 1)^2 / b2)`` (b2 = 0.23), the Hill force-velocity curve that yields to 1.33 F
  eccentrically (:func:`~physinv.physiology.audu.audu_force_velocity`, b15 = 0.25, b6 = the muscle's
  ``max_contraction_velocity`` in optimal lengths per second) and the exponential series-elastic
  element ``F_SE = b16 (exp(1.531 delta) - 1)`` (:func:`~physinv.physiology.audu.audu_tendon_force`);
* ``hatze``: Hatze's tanh force-velocity (:func:`~physinv.physiology.hatze.hatze_force_velocity`, v~
  in maximum velocities) with the same force-length (Audu fitted b2 to Hatze's length-tension
  relation, thesis p. 44), and Hatze's series-elastic element ``F_SE = c4 (exp(c5 (c6 l - l_CE + c7)) - 1)``
  (1977 eq. 34, :func:`~physinv.physiology.hatze.hatze_series_elastic_force`).

The tendon curves, normalized (our choice, as ``hatze.hatze_series_elastic_parameters`` and the kick's
truth make it): lengths in tendon slack lengths and the series element's extension along the path,
zero force at the slack length and F0 at the muscle's ``tendon_strain_at_one_norm_force`` eps_T
(OpenSim's 0.049 by default), with the exponent 1.531 Audu's eq. 2.23 takes from Hatze:

* Audu: delta = (l~T - 1)/eps_T, b16 = F0/(e^1.531 - 1) (delta = 1 at the SE's optimum length, where
  it carries F0);
* Hatze: c6 = 1, c7 = -l_TS (so c6 l - l_CE + c7 = l_T - l_TS), c5 = 1.531/(eps_T l_TS) and
  c4 = F0/(e^1.531 - 1).

Both give ``F~T = (exp(1.531 (l~T - 1)/eps_T) - 1)/(e^1.531 - 1)``: the sources' two series elements
are one curve once the missing constants are chosen this way (they differ in their force-velocity
curves). Each family's tendon is evaluated through its source's function; the inverse, and the
stiffness dF~T/dl~T = (1.531/eps_T)(F~T + b16/F0) at a force, are closed forms of that curve. Like
De Groote et al.'s, it is defined for a compressed tendon down to F~T = -1/(e^1.531 - 1) = -0.2755
(below ``contraction.TENDON_FORCE_MIN`` = -0.19; the inverse is guarded below that pole as
``curves.tendon_force_length_inverse`` is).

With the other families the passive fiber force and damping stay De Groote et al.'s (the sources'
parallel elements are in parameter tables our copies lack), the active force width scale does not
apply to f2, and the force-velocity multiplier is clipped at 0 for fibers shortening faster than
v_max (Audu's curve turns negative there; Hatze's tends to 0).
"""
from __future__ import annotations

import math
from typing import Any

from physinv.errors import PhysinvInputError
from physinv.physiology import audu, curves, hatze
from physinv.physiology.backend import match_params, ops

__all__ = ["CURVES", "DEFAULT_CURVES", "check_curves", "active_multipliers", "tendon_force_length",
           "tendon_force_length_inverse", "tendon_stiffness_at_force", "AUDU_B2", "AUDU_B15",
           "SERIES_ELASTIC_SCALE"]

CURVES = ("degroote_fregly", "audu", "hatze")
DEFAULT_CURVES = "degroote_fregly"
AUDU_B2 = 0.23
AUDU_B15 = 0.25
SERIES_ELASTIC_SCALE = 1.0 / (math.exp(audu.TENDON_EXPONENT) - 1.0)
"""b16/F0 = c4/F0 = 1/(e^1.531 - 1) = 0.2755 of the normalized series element (module docstring)."""


def check_curves(name: str) -> str:
    """``name`` if it is one of ``CURVES``; else a :class:`PhysinvInputError` listing them."""
    if name not in CURVES:
        raise PhysinvInputError(f"curves: expected one of {CURVES}, got {name!r}")
    return name


def active_multipliers(family: str, norm_fiber_length: Any, norm_fiber_velocity: Any,
                       max_contraction_velocity: Any, width_scale: Any = 1.0) -> tuple[Any, Any]:
    """(fL, fV) of ``family`` at l~ (fiber length / optimal) and v~ (fiber velocity / (v_max l_opt),
    shortening < 0); ``max_contraction_velocity`` (optimal lengths/s) and ``width_scale`` (De Groote
    et al.'s active force width scale) scalars or per muscle. Numpy or CasADi (variables of one shape)."""
    if family == "degroote_fregly":
        return curves.active_force_length(norm_fiber_length, width_scale), curves.force_velocity(norm_fiber_velocity)
    check_curves(family)
    (vmax,) = match_params((norm_fiber_length, norm_fiber_velocity), max_contraction_velocity)
    m = ops(norm_fiber_length, norm_fiber_velocity)
    fl = audu.audu_force_length(norm_fiber_length, AUDU_B2)
    if family == "audu":
        v = norm_fiber_velocity * vmax  # optimal lengths per second, Audu's Qc-dot
        fv = audu.audu_force_velocity(m.fmax(v, -vmax), vmax, AUDU_B15)
    else:
        fv = hatze.hatze_force_velocity(norm_fiber_velocity)
    return fl, m.fmax(fv, 0.0)


def tendon_force_length(family: str, norm_tendon_length: Any, strain_at_one_norm_force: Any = 0.049) -> Any:
    """Normalized tendon force F~T at the tendon length l~T (tendon slack lengths) of ``family``; 0 at
    l~T = 1 and 1 at l~T = 1 + ``strain_at_one_norm_force``. Numpy or CasADi."""
    if family == "degroote_fregly":
        return curves.tendon_force_length(norm_tendon_length, strain_at_one_norm_force)
    check_curves(family)
    (eps,) = match_params((norm_tendon_length,), strain_at_one_norm_force)
    if family == "audu":
        return audu.audu_tendon_force((norm_tendon_length - 1.0) / eps, SERIES_ELASTIC_SCALE)
    # Hatze's eq. 34 in tendon slack lengths with l - l_CE the tendon length (l_CE = 0 here): c6 = 1, c7 = -1
    return hatze.hatze_series_elastic_force(norm_tendon_length, 0.0 * norm_tendon_length, SERIES_ELASTIC_SCALE,
                                            audu.TENDON_EXPONENT / eps, 1.0, -1.0)


def tendon_force_length_inverse(family: str, norm_force: Any, strain_at_one_norm_force: Any = 0.049) -> Any:
    """l~T with ``tendon_force_length(family, l~T) = norm_force``. Defined above the curve's pole
    (-0.2 for De Groote et al., -0.2755 for the exponential series element), guarded below it as
    ``curves.tendon_force_length_inverse`` (``curves.TENDON_FORCE_GUARD``). Numpy or CasADi."""
    if family == "degroote_fregly":
        return curves.tendon_force_length_inverse(norm_force, strain_at_one_norm_force)
    check_curves(family)
    (eps,) = match_params((norm_force,), strain_at_one_norm_force)
    m = ops(norm_force, eps)
    guarded = m.fmax(norm_force, curves.TENDON_FORCE_GUARD - SERIES_ELASTIC_SCALE)
    return 1.0 + eps * audu.audu_tendon_extension(guarded, SERIES_ELASTIC_SCALE)


def tendon_stiffness_at_force(family: str, norm_force: Any, strain_at_one_norm_force: Any = 0.049) -> Any:
    """dF~T/dl~T at the tendon length where F~T = ``norm_force``, in closed form (for the exponential
    series element (1.531/eps_T)(F~T + b16/F0)); guarded like the inverse, so always positive."""
    if family == "degroote_fregly":
        return curves.tendon_stiffness_at_force(norm_force, strain_at_one_norm_force)
    check_curves(family)
    (eps,) = match_params((norm_force,), strain_at_one_norm_force)
    m = ops(norm_force, eps)
    return audu.TENDON_EXPONENT / eps * m.fmax(norm_force + SERIES_ELASTIC_SCALE, curves.TENDON_FORCE_GUARD)
