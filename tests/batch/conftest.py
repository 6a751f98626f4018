"""Fixtures of the batch tests: a Dask LocalCluster (2 processes, 1 thread each) shared per test process."""
from __future__ import annotations

from typing import Iterator

import pytest


@pytest.fixture(scope="session")
def dask_address() -> Iterator[str]:
    """Scheduler address of a LocalCluster(processes=True, n_workers=2, threads_per_worker=1)."""
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close(timeout=20)
