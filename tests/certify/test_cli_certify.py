"""`physinv run --certify`: the certificate in summary.json, on the console and read back."""
from __future__ import annotations

import json

import pytest

from physinv.cli import main
from physinv.experiments.synthetic import make_problem
from physinv.io.results import read_result


@pytest.fixture(scope="module")
def problem_file(tmp_path_factory):
    return make_problem(8, 30, 3, 60.0, seed=0, reserves=50.0).problem.save(tmp_path_factory.mktemp("p") / "p.npz")


def _blocks(out):
    return json.loads((out / "summary.json").read_text())["blocks"]


@pytest.mark.parametrize("activation", ["degroote_fregly", "he"])
def test_certify_bound_writes_the_bound_and_gap(problem_file, tmp_path, capsys, activation):
    out = tmp_path / "o"
    assert main(["run", str(problem_file), "--out", str(out), "--certify", "bound", "--activation", activation]) == 0
    printed = capsys.readouterr().out
    for b in _blocks(out):
        cert = b["certificate"]
        assert cert["status"] in ("certified", "bounded") and cert["mode"] == "bound"
        assert cert["phase2_objective"] == pytest.approx(b["objective"], rel=1e-9)
        # a valid bound lies below the objective of the local optimum Phase II found
        assert b["lower_bound"] <= b["objective"] and 0.0 <= b["certified_gap"] == cert["certified_gap"]
        assert f"certificate {b['block']}: lower bound" in printed and "certified gap" in printed
    back = read_result(out)
    assert [b.certificate["lower_bound"] for b in back.blocks] == [b["lower_bound"] for b in _blocks(out)]
    assert "certificate" in back.table()


@pytest.mark.slow
def test_certify_global(problem_file, tmp_path):
    """The global mode: a bound no worse than the bound mode's, and every exact point it found no
    better than the bound (He dynamics: the chain dual and branch-and-bound where the relaxation is loose)."""
    out = {m: tmp_path / m for m in ("bound", "global")}
    for mode, folder in out.items():
        assert main(["run", str(problem_file), "--out", str(folder), "--quiet", "--certify", mode, "--activation",
                     "he"]) == 0
    for b, g in zip(_blocks(out["bound"]), _blocks(out["global"])):
        cert = g["certificate"]
        assert cert["mode"] == "global" and cert["status"] in ("certified", "bounded")
        assert g["lower_bound"] >= b["lower_bound"] - 1e-9 * abs(b["lower_bound"])
        assert cert["lower_bound"] <= cert["upper_bound"] <= cert["phase2_objective"]


def test_uncovered_blocks_say_why_and_give_no_bound(problem_file, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(problem_file), "--out", str(out), "--certify", "bound", "--objective", "mocoinverse"]) == 0
    printed = capsys.readouterr().out
    for b in _blocks(out):
        assert b["certificate"]["status"] == "not_covered" and "excitation term" in b["certificate"]["message"]
        assert b["lower_bound"] is None and b["certified_gap"] is None
    assert "none (not_covered)" in printed


def test_without_phase2_there_is_nothing_to_certify(problem_file, tmp_path):
    out = tmp_path / "o"
    assert main(["run", str(problem_file), "--out", str(out), "--quiet", "--certify", "bound", "--phases",
                 "phase1"]) == 0
    assert all(b["certificate"]["status"] == "not_run" and "Phase II did not run" in b["certificate"]["message"]
               for b in _blocks(out))


def test_bound_by_default_and_none_on_request(problem_file, tmp_path):
    """The default (DeGrooteFregly) block is certified by the Lagrangian bound; --certify none writes no
    certificate; --certify-gap sets the gap that certifies (a gap above it is only bounded)."""
    out = tmp_path / "o"
    assert main(["run", str(problem_file), "--out", str(out), "--quiet"]) == 0
    for b in _blocks(out):
        assert b["certificate"]["mode"] == "bound" and b["certificate"]["status"] == "certified"
        assert b["certificate"]["method"] == "lagrangian" and b["lower_bound"] <= b["objective"]
    assert main(["run", str(problem_file), "--out", str(tmp_path / "n"), "--quiet", "--certify", "none"]) == 0
    assert all("certificate" not in b and "lower_bound" not in b for b in _blocks(tmp_path / "n"))
    gap = min(b["certified_gap"] for b in _blocks(out))
    assert main(["run", str(problem_file), "--out", str(tmp_path / "g"), "--quiet", "--certify-gap",
                 f"{gap / 10:.3g}"]) == 0
    assert all(b["certificate"]["status"] in ("certified", "bounded") and b["lower_bound"] <= b["objective"]
               for b in _blocks(tmp_path / "g"))
    assert main(["run", str(problem_file), "--out", str(tmp_path / "x"), "--certify-gap", "0"]) != 0


def test_an_unknown_mode_is_refused(problem_file, tmp_path, capsys):
    assert main(["run", str(problem_file), "--out", str(tmp_path / "o"), "--certify", "maybe"]) != 0
    err = capsys.readouterr().err
    assert "certify" in err and "bound" in err and "global" in err
