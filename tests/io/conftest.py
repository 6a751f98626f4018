"""Fixtures of the OpenSim-import tests: the small synthetic model."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).parent / "opensim_scripts"


def osim_script(name: str, *args) -> None:
    """Run ``opensim_scripts/name`` in a clean OpenSim process (it must end with exit code 0)."""
    from physinv.io.opensim.importer import clean_environment

    r = subprocess.run([sys.executable, str(SCRIPTS / name), *map(str, args)], env=clean_environment(),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.fixture(scope="session")
def synthetic(tmp_path_factory) -> dict[str, Path]:
    """The spans model (`opensim_scripts/build_spans_model.py`: 4 pins, a coupler, 3 muscles) and its
    kinematics: an import of it takes about a second."""
    from tests.conftest import opensim_available

    if not opensim_available():
        pytest.skip("optional dependency 'opensim' not installed (pip install 'physinv[opensim]')")
    d = tmp_path_factory.mktemp("spans")
    osim_script("build_spans_model.py", d / "spans.osim", d / "spans.sto")
    return dict(dir=d, model=d / "spans.osim", kin=d / "spans.sto")
