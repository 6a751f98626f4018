"""FunctionBasedPath polynomials (OpenSim ``MultivariatePolynomialFunction``) evaluated with numpy.

A ``FunctionBasedPathSet`` gives each muscle a length ``L(q_c)`` as a multivariate polynomial of a few
coordinates ``c``; OpenSim derives the moment arms ``r_j = -dL/dq_j`` and the lengthening speed
``sum_j dL/dq_j qdot_j`` from it. Here the coefficients are read once per model and all frames and
muscles are evaluated at once (OpenSim evaluates them frame by frame). Pure numpy; used in the
OpenSim worker and checked there against OpenSim's own evaluation.

Term order (OpenSim 4.6, ``MultivariatePolynomialFunction``): nested loops over the exponents of
the coordinates, the first coordinate outermost, each ascending from 0 while the total degree stays
<= order; the last coordinate varies fastest.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=None)
def exponents(dimension: int, order: int) -> np.ndarray:
    """[n_terms, dimension] integer exponents in OpenSim's coefficient order."""
    if dimension < 1 or order < 0:
        raise ValueError(f"polynomial with dimension {dimension} and order {order}")
    rows: list[tuple[int, ...]] = []

    def rec(prefix: tuple[int, ...], left: int) -> None:
        if len(prefix) == dimension:
            rows.append(prefix)
            return
        for e in range(left + 1):
            rec(prefix + (e,), left - e)

    rec((), order)
    return np.array(rows, dtype=np.int64)


@dataclass(frozen=True)
class Polynomial:
    """One muscle's path length polynomial: coordinates (columns of Q) and coefficients."""

    columns: tuple[int, ...]
    order: int
    coefficients: np.ndarray

    def __post_init__(self) -> None:
        n = exponents(len(self.columns), self.order).shape[0]
        if self.coefficients.shape != (n,):
            raise ValueError(f"{self.coefficients.size} coefficients for dimension {len(self.columns)}, "
                             f"order {self.order} (expected {n})")

    def value_and_gradient(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """L [T] and dL/dx [T, dimension] at X [T, dimension]."""
        E = exponents(len(self.columns), self.order)
        T, D = X.shape
        # powers[t, d, k] = X[t, d] ** k for k = 0..order
        P = np.ones((T, D, self.order + 1))
        for k in range(1, self.order + 1):
            P[:, :, k] = P[:, :, k - 1] * X
        terms = np.prod(P[:, np.arange(D)[None, :], E], axis=2)  # [T, n_terms]
        L = terms @ self.coefficients
        G = np.zeros((T, D))
        for d in range(D):
            e = E[:, d]
            Ed = E.copy()
            Ed[:, d] = np.maximum(e - 1, 0)
            dterms = np.prod(P[:, np.arange(D)[None, :], Ed], axis=2) * e[None, :]
            G[:, d] = dterms @ self.coefficients
        return L, G


def evaluate(polys: list[Polynomial], free: list[int], Q: np.ndarray, QD: np.ndarray):
    """(lmt [T, M], vmt [T, M], moment_arm [T, M, J]) of polynomial paths at Q, QD [T, all coordinates];
    ``free``: the columns of the free coordinates (the moment-arm axis)."""
    T, M, J = Q.shape[0], len(polys), len(free)
    col = {c: jj for jj, c in enumerate(free)}
    LMT, VMT, R = np.zeros((T, M)), np.zeros((T, M)), np.zeros((T, M, J))
    for i, p in enumerate(polys):
        cols = list(p.columns)
        L, G = p.value_and_gradient(Q[:, cols])
        LMT[:, i] = L
        VMT[:, i] = np.einsum("td,td->t", G, QD[:, cols])
        for d, c in enumerate(cols):
            if c in col:
                R[:, i, col[c]] = -G[:, d]
    return LMT, VMT, R
