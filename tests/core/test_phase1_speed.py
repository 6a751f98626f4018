"""Issue 13, Phase I speed and the demo command, checked by structure and results (never timing):
a cached identification loads no scipy.signal, the run folder's CSV files are written without
pandas exactly as pandas writes them, the classical inverse has one variable for u = a, and the
loose Phase I runs without iterative refinement while ``precise`` keeps it."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from physinv.solver.phase1 import Phase1, clarabel_options
from physinv.solver.prepare import PreparedBlock
from physinv.settings import Settings
from physinv.objective import Objective
from physinv.experiments.synthetic import make_problem
from tests.conftest import REPO


@pytest.fixture(scope="module")
def redundant():
    return make_problem(12, 65, 4, 60.0, seed=3)


def _loaded(code: str, modules: tuple[str, ...]) -> list[bool]:
    probe = f"{code}\nimport sys, json\nprint(json.dumps([m in sys.modules for m in {modules!r}]))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_identification_models_load_without_scipy_signal():
    heavy = ("scipy.signal", "scipy.stats", "scipy.optimize")
    assert _loaded("import identification\nidentification.LinearModel([0.4], [1.0, -0.6], ts=0.01)", heavy) \
        == [False, False, False]
    # Phase I with cached models (cvxpy itself loads scipy.optimize, not scipy.signal)
    assert _loaded("from physinv.solver import phase1, linearize", heavy[:2]) == [False, False]


def test_simulation_still_filters_after_the_lazy_import():
    from identification import LinearModel

    m = LinearModel([0.5], [1.0, -0.5], ts=0.01)
    y = m.simulate(np.ones(50), initial="zero")
    assert y[0] == 0.0 and y[1] == pytest.approx(0.5) and y[-1] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("shape", [(7, 4), (1, 1), (3, 0), (40, 12)])
def test_csv_text_equals_pandas(shape):
    pd = pytest.importorskip("pandas")
    from physinv.io.results import _csv_text

    rng = np.random.default_rng(sum(shape))
    X = rng.normal(size=shape) * 10.0 ** rng.integers(-14, 14, size=shape)
    if X.size:
        X[0, 0], X[-1, -1], X.flat[X.size // 2] = np.nan, -np.inf, -0.0
        X[len(X) // 2] = np.nan
    cols = [f"m{i}" for i in range(shape[1])]
    if shape[1] > 1:
        cols[1] = 'odd,"name"'
    t = np.arange(shape[0]) * 0.01 + 0.3
    df = pd.DataFrame(X, columns=cols)
    df.insert(0, "time", t)
    assert _csv_text(["time", *cols], np.column_stack([t, X]), "%.10g") == df.to_csv(index=False, float_format="%.10g")
    labels = [f"muscle {i}" for i in range(shape[0])]
    labels[0] = "a,b"
    ref = pd.DataFrame(X, index=pd.Index(labels, name="muscle"), columns=cols).to_csv(float_format="%.6g")
    assert _csv_text(["muscle", *cols], X, "%.6g", labels=labels) == ref


def test_csv_text_declines_what_it_cannot_write():
    from physinv.io.results import _csv_text

    assert _csv_text(["a", "b"], np.ones((3, 2), dtype=int), "%.10g") is None  # pandas writes ints
    assert _csv_text(["a"], np.ones((3, 2)), "%.10g") is None  # header does not match


def test_classical_program_has_one_variable_for_u_and_a(redundant):
    blk = PreparedBlock.whole(redundant.problem, Settings(activation="he"))
    tr = blk.transcription
    ph = Phase1(tr, None, dynamics=False, precise=True)
    names = sorted(v.name() for v in ph.problem.variables())
    assert "u" not in names and "a" in names
    sol = ph.solve()
    assert sol.report.success
    np.testing.assert_array_equal(sol.u, sol.a)
    lo = np.maximum(tr.bounds()["a"][0], tr.bounds()["u"][0])
    assert sol.a.min() >= lo.min() - 1e-7 and sol.a.max() <= 1 + 1e-7
    assert np.max(np.abs(tr.equilibrium_residual(sol.a, sol.c))) < 1e-6


def test_only_the_loose_phase1_drops_iterative_refinement():
    assert clarabel_options(precise=False)["iterative_refinement_enable"] is False
    assert "iterative_refinement_enable" not in clarabel_options(precise=True)  # Clarabel's default: on


def test_substitution_keeps_the_cost_and_handles_zero_and_tiny_coefficients():
    from physinv.solver.phase1 import SUBSTITUTE_MIN_RELATIVE, Substitution

    rng = np.random.default_rng(7)
    P = rng.uniform(0.5, 2.0, 50)
    P[[3, 17]] = 0.0  # no quadratic on these entries
    P[20] = 0.1 * SUBSTITUTE_MIN_RELATIVE * P.max()  # too small to rescale: keeps its own variable
    Q, R = rng.normal(size=50), rng.uniform(0, 1, 50)
    Q[[3, 17]] = 0.0  # (P = 0 has Q = 0: a weighted square of alpha·x + beta with alpha = 0)
    s = Substitution.of(P, Q, R)
    assert np.all(s.scale[[3, 17, 20]] == 1.0) and np.all(s.shift[[3, 17, 20]] == 0.0)
    assert np.all(s.p[P > SUBSTITUTE_MIN_RELATIVE * P.max()] == 1.0)
    for _ in range(3):
        x = rng.normal(size=50)
        y = (x - s.shift) / s.scale
        assert np.sum(s.p * y**2 + s.q * y) + s.constant == pytest.approx(np.sum(P * x**2 + Q * x + R), rel=1e-12)


def test_phase1_hands_clarabel_no_auxiliary_variables_and_keeps_its_optimum(redundant):
    import cvxpy as cp

    for settings in (Settings(activation="he"), Settings(activation="he", objective=Objective(activation=0.5, excitation=0.2))):
        blk = PreparedBlock.whole(redundant.problem, settings)
        tr, lin = blk.transcription, blk.identified()[0]
        ph = Phase1(tr, lin, precise=True)
        data = ph.problem.get_problem_data(cp.CLARABEL)[0]
        n = sum(v.size for v in ph.problem.variables())
        assert data["A"].shape[1] == n  # cvxpy added no variable (and no equality row) for the quadratic
        sol = ph.solve()
        assert sol.report.success
        # the reported objective is the objective's own formula at the returned point
        from physinv.solver.transcription import evaluate

        terms = evaluate(tr, sol.a, sol.u, sol.c, tr.force(sol.a).ravel())
        assert sol.report.objective == pytest.approx(sum(terms.values()), rel=1e-6)
        assert set(sol.terms) == set(terms)
