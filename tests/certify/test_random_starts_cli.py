"""`physinv random-starts`: exit classes, relative objectives and time ratios, the certified lower bound
beside them, one figure; a start below the bound is flagged."""
from __future__ import annotations

import json

import pytest

from physinv.cli import main
from physinv.experiments.random_starts import RandomStartStudy, StartOutcome, run_random_starts
from physinv.experiments.synthetic import make_problem
from physinv.settings import Settings


@pytest.fixture(scope="module")
def problem_file(tmp_path_factory):
    return make_problem(6, 30, 2, 60.0, seed=1, reserves=50.0).problem.save(tmp_path_factory.mktemp("p") / "p.npz")


def test_the_study_reports_the_bound_and_flags_starts_below_it():
    """The hot start's certificate beside the starts: a valid bound lies below every converged start;
    the same study with a bound raised above the best start lists the starts below it."""
    study = run_random_starts(make_problem(6, 30, 2, 60.0, seed=1, reserves=50.0).problem, Settings(), n_starts=3,
                              seed=0, time_limit_s=60.0, certify=True)
    s = study.summary()
    assert s["certificate_status"] == "certified" and s["starts_below_bound"] == []
    conv = [x.objective for x in study.starts if x.status == "optimal"]
    assert conv and s["lower_bound"] <= min(conv + [study.hot.objective])
    assert s["relative_lower_bound"] == pytest.approx((s["lower_bound"] - study.hot.objective) / study.hot.objective)
    raised = dict(study.certificate, lower_bound=min(conv) + 1e-3 * abs(min(conv)))
    bad = RandomStartStudy(study.block, study.muscles, study.samples, study.sample_rate_hz, 0.0, study.hot,
                           study.starts, certificate=raised).summary()
    assert bad["starts_below_bound"] and -1 in bad["starts_below_bound"]  # the hot start too
    fake = [StartOutcome(0, "optimal", 1.0, 5, 0.1, 0.0), StartOutcome(1, "infeasible", 0.5, 5, 0.1, float("nan"))]
    hot = StartOutcome(-1, "optimal", 2.0, 5, 0.1, 0.0)
    out = RandomStartStudy("b", 1, 1, 60.0, 0.0, hot, fake, certificate={"lower_bound": 1.5, "status": "bounded"})
    assert out.summary()["starts_below_bound"] == [0]  # only converged starts count: an infeasible end is no point


def test_cli_prints_the_bound_plots_and_exits_3_when_a_start_is_below_it(problem_file, tmp_path, capsys):
    out = tmp_path / "rs"
    argv = ["random-starts", str(problem_file), "--starts", "4", "--chunk", "2", "--out", str(out), "--quiet",
            "--plot", "--workers", "1"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "certified lower bound" in printed and "no start below it" in printed and "(f - f_hot)/f_hot" in printed
    png = out / "random_starts.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    s = json.loads((out / "summary.json").read_text())["summary"]
    assert s["certificate_status"] in ("certified", "bounded") and s["lower_bound"] <= s["hot_objective"]
    assert set(s["exit_classes"]) >= {"optimal", "infeasible", "iteration_limit", "time_limit", "error"}
    # a bound above the starts (certificate.json tampered with): the rerun reuses chunks and certificate and fails
    doc = json.loads((out / "certificate.json").read_text())
    doc["certificate"]["lower_bound"] = s["hot_objective"] * 1.01
    (out / "certificate.json").write_text(json.dumps(doc))
    assert main(argv) == 3
    printed = capsys.readouterr().out
    assert "BELOW" in printed and "INVALID" in printed
    # --certify none: no bound, no certificate line
    assert main(argv[:-4] + ["--out", str(tmp_path / "none"), "--quiet", "--certify", "none"]) == 0
    assert "certified lower bound" not in capsys.readouterr().out
