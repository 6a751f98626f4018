"""The console line of a block's certificate (physinv.result.certificate_line)."""
from physinv.result import certificate_line


def _cert(status: str, mode: str) -> dict:
    return {"status": status, "mode": mode, "lower_bound": 13.2, "method": "lagrangian", "phase2_objective": 38.35,
            "certified_gap": 0.656, "bound_s": 0.01, "upper_bound": 38.35}


def test_a_loose_default_bound_says_how_to_tighten_it():
    line = certificate_line("right", _cert("bounded", "bound"))
    assert "certified gap 6.56e-01, bounded" in line and "--certify global tightens it" in line


def test_certified_or_global_bounds_have_no_hint():
    assert "--certify global" not in certificate_line("right", _cert("certified", "bound"))
    assert "--certify global" not in certificate_line("right", _cert("bounded", "global"))
