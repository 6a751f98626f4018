"""One set of equations, two evaluators: numpy (arrays, broadcasting) or CasADi (SX/MX/DM).

Every physiological equation in :mod:`physinv.physiology` is written once against the small
namespace returned by :func:`ops` and is thereby usable

* numerically, on numpy arrays of any shape with numpy broadcasting (identification, Phase I
  data, forward checks, tests), and
* symbolically, on CasADi ``SX``/``MX`` expressions or ``DM`` matrices (Phase II constraints
  built with CasADi and solved by IPOPT),

so that the two can never disagree.

``ops(*xs)`` returns the numpy namespace unless any argument is a CasADi ``SX``, ``MX`` or ``DM``,
in which case it returns the CasADi namespace. Both namespaces offer ``exp, log, tanh, sinh,
sqrt, cos, sin, arcsin, arcsinh, arctan2, fmax, fmin, abs, where`` (alias ``if_else``).

Shapes: CasADi does NOT broadcast like numpy
-------------------------------------------
CasADi matrices are 2-D and elementwise operations need operands of *equal shape* (or 1x1
scalars). Symbolic calls must therefore use variables of equal shape, e.g. all ``(K, J)``
(samples x muscles) or all ``(K-1, J)``. Per-muscle parameters of shape ``(J,)``, which numpy
broadcasts along the last axis, must be expanded to the variable's shape for CasADi:
``broadcast_like(tau, (K, J))`` (``np.broadcast_to`` + a contiguous copy). The public functions
of this package do that themselves for the numeric parameters they receive (via
:func:`match_params`), so a user normally only has to keep the *variables* (activation,
excitation, tendon force, ...) and any numeric *data* arrays (``lmt``, ``vmt``) at the same
shape. A 1-D parameter of length J given against a CasADi column vector of J rows is taken as a
column.
"""
from __future__ import annotations

import functools
import sys
from types import SimpleNamespace
from typing import Any

import numpy as np

from physinv.errors import PhysinvInputError

__all__ = ["ops", "is_casadi", "is_symbolic", "broadcast_like", "match_params", "NUMPY", "casadi_namespace"]


NUMPY = SimpleNamespace(
    name="numpy",
    exp=np.exp,
    log=np.log,
    tanh=np.tanh,
    sinh=np.sinh,
    arcsinh=np.arcsinh,
    sqrt=np.sqrt,
    cos=np.cos,
    sin=np.sin,
    arcsin=np.arcsin,
    arctan2=np.arctan2,
    fmax=np.fmax,
    fmin=np.fmin,
    abs=np.abs,
    where=np.where,
    if_else=np.where,
)

@functools.lru_cache(maxsize=1)
def casadi_namespace() -> SimpleNamespace:
    """The CasADi namespace (imports CasADi)."""
    import casadi as ca

    return SimpleNamespace(
        name="casadi", exp=ca.exp, log=ca.log, tanh=ca.tanh, sinh=ca.sinh, arcsinh=ca.asinh, sqrt=ca.sqrt, cos=ca.cos, sin=ca.sin,
        arcsin=ca.asin, arctan2=ca.atan2, fmax=ca.fmax, fmin=ca.fmin, abs=ca.fabs, where=ca.if_else,
        if_else=ca.if_else,
    )


_NUMERIC_TYPES = (np.ndarray, np.generic, float, int, bool)


def is_casadi(x: Any) -> bool:
    """True for a CasADi SX, MX or DM (numeric DM counts: it follows CasADi's shape rules).

    CasADi is not imported for the check: without it loaded no argument can be a CasADi object,
    so numeric work never pays for the import. A CasADi another thread is still importing (the
    solver preload of ``physinv.solver.overlap_with_import``) may lack some of these types yet;
    an argument of a type not defined yet cannot exist, so only the defined ones are checked."""
    if isinstance(x, _NUMERIC_TYPES):  # the numeric path's common case, without the lookups below
        return False
    ca = sys.modules.get("casadi")
    if ca is None:
        return False
    types = tuple(t for t in (getattr(ca, n, None) for n in ("SX", "MX", "DM")) if isinstance(t, type))
    return bool(types) and isinstance(x, types)


def is_symbolic(*xs: Any) -> bool:
    """True when any argument is a CasADi SX/MX/DM, i.e. the CasADi namespace is needed."""
    return any(is_casadi(x) for x in xs)


def ops(*xs: Any) -> SimpleNamespace:
    """The math namespace for these operands: CasADi's if any is SX/MX/DM, else numpy's."""
    return casadi_namespace() if is_symbolic(*xs) else NUMPY


def _shape_of(like: Any) -> tuple[int, ...]:
    if isinstance(like, tuple):
        return tuple(int(s) for s in like)
    if is_casadi(like):
        return tuple(like.shape)
    return np.shape(like)


def broadcast_like(param: Any, like: Any) -> Any:
    """Expand a numeric (per-muscle) parameter to ``like``'s shape (a shape tuple or an array/SX).

    Uses numpy broadcasting (a ``(J,)`` parameter runs along the last axis, one value per
    muscle) and returns a contiguous float array that CasADi accepts elementwise. A 1-D
    parameter of length n against a 2-D ``(n, 1)`` column is taken as a column. CasADi
    parameters (SX/MX/DM) are returned unchanged: they must already have the right shape.
    Boolean parameters become 0.0/1.0.
    """
    if is_casadi(param):
        return param
    shape = _shape_of(like)
    p = np.asarray(param)
    if p.dtype == bool:
        p = p.astype(float)
    p = p.astype(float, copy=False)
    if p.ndim == 1 and len(shape) == 2 and shape[1] == 1 and shape[0] == p.size and p.size != 1:
        p = p.reshape(-1, 1)
    try:
        out = np.broadcast_to(p, shape)
    except ValueError:
        raise PhysinvInputError(
            f"a parameter of shape {p.shape} cannot be broadcast to the variable shape {shape}; "
            "give per-muscle parameters as scalars or arrays of shape (J,) (J = last axis of the "
            "variables), or already of the variable's shape"
        ) from None
    return np.ascontiguousarray(out)


def _symbolic_shape(xs: tuple[Any, ...]) -> tuple[int, int] | None:
    """Largest CasADi shape among xs (the variables' common shape), None if none is CasADi."""
    best = None
    for x in xs:
        if is_casadi(x):
            s = tuple(x.shape)
            if best is None or s[0] * s[1] > best[0] * best[1]:
                best = s
    return best


def match_params(variables: tuple[Any, ...], *params: Any) -> tuple[Any, ...]:
    """Make numeric parameters usable with ``variables``.

    Numpy path (no CasADi among ``variables``): parameters are returned as numpy arrays and
    numpy broadcasting does the rest. CasADi path: every numeric parameter (and numeric data
    array) is expanded with :func:`broadcast_like` to the variables' common CasADi shape, and all
    non-scalar CasADi operands must have that shape (checked, with a clear message).
    """
    shape = _symbolic_shape(variables)
    if shape is None:
        return tuple(np.asarray(p) if not isinstance(p, (float, int, bool)) else p for p in params)
    for x in variables:
        if is_casadi(x) and tuple(x.shape) not in (shape, (1, 1)):
            raise PhysinvInputError(
                f"CasADi operands must all have the same shape (or be 1x1): got {tuple(x.shape)} "
                f"and {shape}; CasADi does not broadcast like numpy"
            )
    out = []
    for p in params:
        if is_casadi(p):
            if tuple(p.shape) not in (shape, (1, 1)):
                raise PhysinvInputError(
                    f"a CasADi parameter of shape {tuple(p.shape)} does not match the variables' "
                    f"shape {shape}; CasADi does not broadcast like numpy"
                )
            out.append(p)
        else:
            pa = np.asarray(p)
            out.append(float(pa) if pa.ndim == 0 and pa.dtype != bool else broadcast_like(pa, shape))
    return tuple(out)

