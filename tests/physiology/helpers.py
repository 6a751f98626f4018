"""Test helpers: evaluate one equation numerically and through CasADi at the same points."""
from __future__ import annotations

from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

TOL = 1e-12


def symbolic_eval(
    fn: Callable[..., Any],
    args: Sequence[np.ndarray],
    symbolic: Sequence[int] | None = None,
    kind: str = "SX",
) -> np.ndarray:
    """fn(*args) computed by building a CasADi Function from symbols of the args' shapes.

    ``symbolic`` lists which arguments become symbols (default: all); the others are passed as
    numeric arrays into the symbolic call (data, like lmt). Arguments must be 2-D (or 0-D).
    """
    idx = list(range(len(args))) if symbolic is None else list(symbolic)
    sym_cls = getattr(ca, kind)
    call_args: list[Any] = list(args)
    syms = []
    for i in idx:
        shape = np.shape(args[i])
        s = sym_cls.sym(f"x{i}", *(shape if len(shape) == 2 else (1, 1)))
        syms.append(s)
        call_args[i] = s
    expr = fn(*call_args)
    f = ca.Function("f", syms, [expr])
    out = f(*[np.asarray(args[i], dtype=float) for i in idx])
    return np.array(out, dtype=float).reshape(np.shape(fn(*args)))


def assert_num_sym_equal(fn: Callable[..., Any], args: Sequence[np.ndarray], symbolic=None, kind="SX", tol=TOL):
    num = np.asarray(fn(*args), dtype=float)
    sym = symbolic_eval(fn, args, symbolic, kind)
    scale = np.maximum(1.0, np.abs(num))
    err = np.max(np.abs(num - sym) / scale)
    assert np.all(np.isfinite(num)), "numeric result not finite"
    assert err <= tol, f"numpy vs casadi({kind}) relative difference {err:.3e} > {tol:g}"
    return err


def jacobian_diag(fn: Callable[..., Any], args: Sequence[np.ndarray], wrt: int) -> np.ndarray:
    """Elementwise derivative d fn / d args[wrt] by CasADi AD (fn elementwise on equal shapes)."""
    shape = np.shape(args[wrt])
    syms = [ca.SX.sym(f"x{i}", *np.shape(a)) for i, a in enumerate(args)]
    expr = fn(*syms)
    jac = ca.jacobian(ca.vec(expr), ca.vec(syms[wrt]))
    f = ca.Function("j", syms, [ca.diag(jac)])
    out = np.array(f(*[np.asarray(a, dtype=float) for a in args]), dtype=float)
    return out.reshape(shape, order="F")
