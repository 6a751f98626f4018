"""Batches of trials and chunked random-start studies, on local processes or a Dask cluster.

* :mod:`physinv.batch.manifest`: the manifest (CSV or YAML, one trial per row) -> `TrialSpec`s.
* :mod:`physinv.batch.options`: the per-trial settings columns -> `Settings` and problem transforms.
* :mod:`physinv.batch.hashing`: the content key of a trial (input file sha256s + settings).
* :mod:`physinv.batch.resources`: memory-aware worker counts.
* :mod:`physinv.batch.executors`: local processes (``concurrent.futures``) or ``dask.distributed``.
* :mod:`physinv.batch.supervise`: wall-clock limits, crashed or killed workers, Ctrl-C.
* :mod:`physinv.batch.trial`: what a worker does for one trial.
* :mod:`physinv.batch.runner`: ``run_batch`` (resumable; summary.csv / summary.json).
* :mod:`physinv.batch.chunks`: ``run_chunked_random_starts`` (random starts split into chunks).

The command line is ``physinv batch`` and ``physinv random-starts``; see docs/batch.md.
"""
from __future__ import annotations

from physinv.batch.manifest import TrialSpec, read_manifest

__all__ = ["TrialSpec", "read_manifest"]
