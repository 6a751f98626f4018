"""benchmarks/objective_gap.py's pieces that need no OpenSim: MocoInverse's grid, the model table."""
from __future__ import annotations

import numpy as np
import pytest

from benchmarks.objective_gap import model_specs, moco_grid
from tests.conftest import SHARED


@pytest.mark.parametrize("t0, t1, n", [(0.48, 1.61, 115), (0.6, 1.9, 131), (0.5, 1.5, 101)])
def test_moco_grid_is_mesh_points_and_midpoints(t0, t1, n):
    # 3dwalking: the reference export on MocoInverse's grid has 115 points (57 intervals of <= 0.02 s)
    g = moco_grid(t0, t1)
    assert g.size == n and g[0] == t0 and g[-1] == t1
    assert np.allclose(np.diff(g), (t1 - t0) / (n - 1)) and (t1 - t0) / ((n - 1) / 2) <= 0.02 + 1e-12


def test_every_shared_model_is_listed_with_its_files():
    specs = model_specs(SHARED)
    assert set(specs) == {"moco3dwalking", "gait10dof18musc", "gait2354", "gc5"}
    for name, s in specs.items():
        assert s["t"][0] < s["t"][1] and s["setup"], name
        if SHARED.exists():
            for key in ("model", "coordinates", "external_loads"):
                assert s[key].is_file(), (name, key, s[key])
