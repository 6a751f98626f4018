"""Global linearization: identified activation models and affine contraction [P08 §4–5]."""
from __future__ import annotations

import json

import numpy as np
import pytest

from physinv.cli import main
from physinv.errors import PhysinvInputError
from physinv.solver.linearize import identify_activation, linearize_contraction
from physinv.physiology.activation import HeActivation
from physinv.problem import Problem
from tests.conftest import shared_path

TS60 = 1 / 60


@pytest.fixture(scope="module")
def he60():
    return identify_activation(60.0, model=HeActivation(0.011, 0.068))


def test_order1_model_at_60hz_meets_the_paper_bounds(he60):
    m1 = he60.models[1]
    assert he60.preferred_order == 1
    assert m1.dc_gain == pytest.approx(1.0, abs=1e-9)
    lo, hi = np.exp(-TS60 / 0.011), np.exp(-TS60 / 0.068)  # 0.22, 0.78
    assert m1.order == 1 and lo < float(np.real(m1.poles[0])) < hi
    c1 = next(c for c in he60.candidates if c["order"] == 1)
    assert c1["rms_validation"] <= 0.03
    assert 2 in he60.models  # order 2 reported beside it


@pytest.mark.parametrize("fs", [100.0, 200.0])
def test_reidentifies_at_other_rates(fs, he60):
    r = identify_activation(fs, model=HeActivation(0.011, 0.068))
    m = r.models[1]
    assert m.dc_gain == pytest.approx(1.0, abs=1e-9)
    p = float(np.real(m.poles[0]))
    assert np.exp(-1 / fs / 0.011) < p < np.exp(-1 / fs / 0.068)
    # the same continuous-time time constant, roughly, whatever the rate
    tau60 = -TS60 / np.log(float(np.real(he60.models[1].poles[0])))
    assert -1 / fs / np.log(p) == pytest.approx(tau60, rel=0.35)


def test_exact_zoh_has_the_papers_structure():
    r = identify_activation(60.0, model=HeActivation(0.011, 0.068), scheme="exact_zoh")
    m = r.models[1]
    assert m.numerator_order == 0  # one-sample delay, like R1 = 0.557/(q - 0.443)
    assert abs(float(np.real(m.poles[0])) - 0.443) < 0.05


def test_identification_from_measured_envelopes():
    rng = np.random.default_rng(0)
    env = np.abs(np.sin(np.linspace(0, 6, 600))[None, :] * rng.uniform(0.3, 1.0, (6, 1)))
    r = identify_activation(60.0, env, excitations_fs=200.0)
    assert r.source == "measured envelopes"
    assert r.models[1].dc_gain == pytest.approx(1.0, abs=1e-9)


def test_bad_identification_input():
    with pytest.raises(PhysinvInputError, match="identification sample rate"):
        identify_activation(-1.0)
    with pytest.raises(ValueError):
        identify_activation(60.0, np.full((3, 100), np.nan))


def test_identify_json(capsys):
    assert main(["identify", "--fs", "60", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["fs"] == 60.0
    assert [m["order"] for m in d["models"]] == [1, 2]
    for m in d["models"]:
        assert set(m) >= {"order", "numerator", "denominator", "poles", "dc_gain", "rms_fit", "rms_validation"}
        assert m["dc_gain"] == pytest.approx(1.0, abs=1e-9)


def test_contraction_rigid_exact_and_compliant_r2_on_real_gait():
    p = Problem.load(shared_path("reference", "export", "3dwalking_dt0.01", "bundle.npz"))
    rigid = linearize_contraction(p)
    assert rigid.rigid.all()
    assert rigid.model.r2.min() == 1.0
    a = np.random.default_rng(1).uniform(0, 1, p.lmt.shape)
    from physinv.physiology.contraction import rigid_tendon_force_model

    exact = rigid_tendon_force_model(p.muscles, p.lmt, p.vmt)
    np.testing.assert_allclose(rigid.model.offset + rigid.model.slope * a, exact.force(a), rtol=1e-12)
    comp = linearize_contraction(p, compliant=True)
    s = comp.r2_summary()
    assert s["n_compliant"] == 80
    assert 0.8 < s["median"] <= 1.0 and s["min"] > 0.0
