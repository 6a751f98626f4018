"""physinv.lazy: the one mechanism behind the packages' names imported on first use."""
from __future__ import annotations

import sys

import pytest

from physinv.lazy import lazy_exports


def test_names_import_on_first_use_and_stay():
    ns: dict = {}
    get, names = lazy_exports("pkg", {"sqrt": "math", "joinpath": ("os.path", "join")}, ns)
    assert get("sqrt")(9.0) == 3.0 and ns["sqrt"] is sys.modules["math"].sqrt
    assert get("joinpath") is sys.modules["os.path"].join and "joinpath" in ns
    assert names() == ["joinpath", "sqrt"]
    with pytest.raises(AttributeError, match="module 'pkg' has no attribute 'nope'"):
        get("nope")


def test_packages_export_their_names_lazily():
    import physinv
    import physinv.analysis

    assert physinv.Problem.__name__ == "Problem" and "solve" in dir(physinv)
    assert physinv.analysis.explain_infeasibility.__name__ == "explain"
    with pytest.raises(AttributeError, match="module 'physinv.analysis' has no attribute"):
        physinv.analysis.nope  # noqa: B018
