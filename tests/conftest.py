"""Shared fixtures: where ../shared is, and skips with a clear reason when it is absent; small filesystems."""
from __future__ import annotations

import contextlib
import importlib.util
import os
import subprocess
from pathlib import Path
from typing import Iterator

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("PHYSINV_SHARED", REPO.parent / "shared"))


def shared_path(*parts: str) -> Path:
    """Return a path under ../shared, skipping the calling test when it is absent."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared data not available: {p} (set PHYSINV_SHARED or clone beside ../shared)")
    return p


def opensim_available() -> bool:
    """True when the optional `opensim` package is installed (it is imported only in workers)."""
    return importlib.util.find_spec("opensim") is not None


requires_opensim = pytest.mark.skipif(
    not opensim_available(), reason="optional dependency 'opensim' not installed (pip install 'physinv[opensim]')"
)


@pytest.fixture
def shared() -> Path:
    if not SHARED.exists():
        pytest.skip(f"shared data not available at {SHARED}")
    return SHARED


@pytest.fixture(autouse=True, scope="session")
def _one_worker_per_import():
    """Each import gets an OpenSim worker of its own (tests/io/test_warm_worker.py turns this
    process's warm worker on where it tests it): a test's imports do not depend on the tests
    before it, and the model cache's own behaviour is what the cache tests see."""
    old = os.environ.get("PHYSINV_WARM_WORKER")
    os.environ["PHYSINV_WARM_WORKER"] = "off"
    yield
    if old is None:
        os.environ.pop("PHYSINV_WARM_WORKER", None)
    else:
        os.environ["PHYSINV_WARM_WORKER"] = old


@pytest.fixture(autouse=True, scope="session")
def _private_import_cache(tmp_path_factory):
    """Tests never read or fill the user's OpenSim import cache (~/.cache/physinv)."""
    old = os.environ.get("PHYSINV_CACHE")
    os.environ["PHYSINV_CACHE"] = str(tmp_path_factory.mktemp("physinv_cache"))
    yield
    if old is None:
        os.environ.pop("PHYSINV_CACHE", None)
    else:
        os.environ["PHYSINV_CACHE"] = old


@contextlib.contextmanager
def tmpfs(path: Path, size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` (e.g. "8k") mounted at ``path`` (skips the test where mounting is not
    permitted: it needs root); unmounted on exit."""
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {r.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def remount_read_only(path: Path) -> None:
    """Make the tmpfs at ``path`` read-only (`tmpfs`)."""
    subprocess.run(["mount", "-o", "remount,ro", str(path)], check=True, capture_output=True)
