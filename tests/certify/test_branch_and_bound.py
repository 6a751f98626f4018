"""Branch-and-bound closes the relaxation's gap on a two-variable nonconvex toy."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.certify.branch_and_bound import branch_and_bound, phase2_upper_bound
from physinv.certify.program import exact_program
from physinv.certify.relaxation import Relaxation
from physinv.objective import Objective
from physinv.settings import Settings
from tests.certify.toys import one_muscle, two_sample_optimum


@pytest.mark.parametrize("objective", [None, Objective()])
def test_branch_and_bound_finds_the_global_optimum_of_the_two_variable_toy(objective):
    """One muscle, two samples, He dynamics, demand 0.8 then 0: after projecting the excitations the
    program has two variables (a0, a1) and a nonconvex feasible set (He's fastest deactivation at
    an intermediate excitation). The root relaxation is > 5 % below the optimum known by dense search
    (``two_sample_optimum``); branch-and-bound ends within 1e-5 of it, at the same point."""
    blk = one_muscle(2, [0.8, 0.0], Settings(activation="he", **({"objective": objective} if objective else {})))
    f_star, a_star = two_sample_optimum(blk)
    rx = Relaxation(exact_program(blk))
    res = branch_and_bound(rx, phase2_upper_bound(blk), tol=1e-5, time_limit_s=None, max_nodes=400)
    assert res.status == "optimal", res
    assert (f_star - res.root_bound) / f_star > 0.05
    assert res.lower_bound <= f_star * (1 + 1e-9)
    assert abs(res.upper_bound - f_star) <= 1e-5 * f_star
    assert res.gap <= 1e-5
    np.testing.assert_allclose(res.a, a_star, atol=2e-3)


def test_branch_and_bound_without_a_heuristic_proves_the_optimum_from_below():
    """Without an upper heuristic, a deliberately poor incumbent (twice the optimum) stays the
    incumbent, and branching alone raises the bound to within 1e-5 of the optimum, never above it:
    the search ends when no node can be split further ("resolution_limit")."""
    blk = one_muscle(2, [0.8, 0.0], Settings(activation="he"))
    f_star, a_star = two_sample_optimum(blk)
    rx = Relaxation(exact_program(blk))
    res = branch_and_bound(rx, None, incumbent=(2 * f_star, a_star, np.zeros(2)), tol=1e-6, max_nodes=400,
                           time_limit_s=None)
    assert res.status == "iteration_limit" and res.reason == "resolution_limit" and res.upper_bound == 2 * f_star
    assert f_star * (1 - 1e-5) <= res.lower_bound <= f_star
