"""The rate bounds behind the relaxation contain every rate the exact dynamics can take."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.certify.envelopes import lower_hull, rate_bounds, rate_function
from physinv.certify.intervals import jet_variables
from physinv.physiology.activation import DeGrooteFreglyActivation, HeActivation, LinearActivation

MODELS = {"dgf": DeGrooteFreglyActivation(), "dgf10": DeGrooteFreglyActivation(smoothing=10.0),
          "he": HeActivation(0.011, 0.068), "linear": LinearActivation(0.03)}
COMBOS = [(m, s) for m in MODELS for s in ("backward_euler", "trapezoidal", "midpoint", "exact_zoh")
          if not (m.startswith("dgf") and s == "exact_zoh")]


@pytest.mark.parametrize("model,scheme", COMBOS)
def test_jets_enclose_values_and_second_derivatives(model, scheme):
    """Interval jets over random boxes contain the function and its finite-difference second
    derivatives at random points of the box."""
    rng = np.random.default_rng(0)
    R = rate_function(MODELS[model], scheme, 0.01)
    x0, u0, w = rng.uniform(0, 0.95, 500), rng.uniform(0, 0.95, 500), 0.05
    jet = R(*jet_variables(x0, x0 + w, u0, u0 + w))
    t = rng.uniform(0, 1, (2, 500))
    x, u, h = x0 + w * t[0], u0 + w * t[1], 1e-4
    fxx = (R(x + h, u) - 2 * R(x, u) + R(x - h, u)) / h**2
    fuu = (R(x, u + h) - 2 * R(x, u) + R(x, u - h)) / h**2
    for iv, y, tol in ((jet.v, R(x, u), 1e-9), (jet.xx, fxx, 1e-2), (jet.uu, fuu, 1e-2)):
        assert np.all(iv.lo - tol <= y) and np.all(y <= iv.hi + tol)


@pytest.mark.parametrize("model,scheme", COMBOS)
@pytest.mark.parametrize("u_range", [(0.0, 1.0), (0.01, 1.0), (0.05, 0.6)])
def test_rate_bounds_contain_every_exact_rate(model, scheme, u_range):
    """PL[lower] ≤ R(x, u) ≤ PL[upper] on 200 000 random points and on a dense grid offset from the
    bounds' own grid; every hull edge lies below (above) the piecewise-linear bound at every grid point."""
    b = rate_bounds(MODELS[model], scheme, 1 / 60, *u_range, x_points=401, u_points=101)
    R = rate_function(MODELS[model], scheme, 1 / 60)
    rng = np.random.default_rng(1)
    x, u = rng.uniform(0, 1, 200_000), rng.uniform(*u_range, 200_000)
    gx = np.linspace(0, 1, 1999)[:, None] + 1.7e-4
    gu = np.linspace(*u_range, 701)[None, :]
    for xs, us in ((x, u), (np.clip(gx, 0, 1) + 0 * gu, gu + 0 * gx)):
        r = R(xs, us)
        assert np.all(r >= np.interp(xs, b.x, b.lower)), f"{model} {scheme}: a rate below the lower bound"
        assert np.all(r <= np.interp(xs, b.x, b.upper)), f"{model} {scheme}: a rate above the upper bound"
    (bl, al), (bu, au) = b.cuts(0, b.x.size - 1)
    assert np.all(al[:, None] + bl[:, None] * b.x[None, :] <= b.lower[None, :] + 1e-9)
    assert np.all(au[:, None] + bu[:, None] * b.x[None, :] >= b.upper[None, :] - 1e-9)


def test_restricted_hulls_hold_on_their_range_and_are_tighter():
    """The He deactivation bound is concave: over [0.3, 0.5] its hull is above the hull over [0, 1]."""
    b = rate_bounds(MODELS["he"], "backward_euler", 1 / 60, 0.01, 1.0, x_points=401, u_points=101)
    i0, i1 = b.index(0.3), b.index(0.5)
    lx, ly, _, _ = b.envelope_pieces(i0, i1)
    fx, fy, _, _ = b.envelope_pieces(0, b.x.size - 1)
    xs = b.x[i0: i1 + 1]
    assert np.all(np.interp(xs, lx, ly) <= b.lower[i0: i1 + 1] + 1e-12)
    assert np.interp(0.4, lx, ly) > np.interp(0.4, fx, fy) + 1.0  # 1/s tighter


def test_lower_hull_of_points():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    y = np.array([0.0, -1.0, 0.5, -0.5, 2.0])
    assert lower_hull(x, y).tolist() == [0, 1, 3, 4]


def test_refined_bounds_are_the_same_functions_on_narrower_cells():
    """``RateBounds.refined``: the old grid points kept, no cell wider than asked (or than it was), the
    new points on the old piecewise-linear bounds, so every exact rate stays inside them."""
    b = rate_bounds(MODELS["he"], "backward_euler", 1 / 60, 0.01, 1.0, x_points=401, u_points=101)
    r = b.refined(2.5e-4)
    assert np.all(np.isin(b.x, r.x)) and np.all(np.diff(r.x) > 0)
    assert np.all(np.diff(r.x) <= 2.5e-4 * (1 + 1e-9))
    for old, new in ((b.lower, r.lower), (b.upper, r.upper)):
        assert np.allclose(new, np.interp(r.x, b.x, old), rtol=0, atol=1e-12)
    R = rate_function(MODELS["he"], "backward_euler", 1 / 60)
    rng = np.random.default_rng(2)
    x, u = rng.uniform(0, 1, 100_000), rng.uniform(0.01, 1.0, 100_000)
    assert np.all(R(x, u) >= np.interp(x, r.x, r.lower)) and np.all(R(x, u) <= np.interp(x, r.x, r.upper))
