"""The content key of a trial: what its results depend on, hashed.

key = sha256 of the canonical JSON of
  * the sha256 of every input file (problem file, or model, coordinates, external loads with the
    force data file it names, EMG), not their paths: moving or renaming inputs keeps the key;
  * the problem transforms (t0, t1, sample_rate) and OpenSim import options;
  * every `Settings` field except ``time_limit_s`` and ``parallel`` (they do not change a
    converged result; a time-limited trial is retried with ``--retry-failed``).

A physinv version that adds a setting changes every key (never mixes old and new results).
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Mapping

from physinv.batch.manifest import TrialSpec
from physinv.batch.options import import_options, transforms
from physinv.errors import PhysinvInputError
from physinv.io.paths import recorded_path

KEY_VERSION = 1
# the certificate's settings: not manifest columns, keys unchanged
NOT_IN_KEY = ("time_limit_s", "parallel", "certify", "certify_gap", "certify_time_limit_s")


def file_sha256(path: Path, role: str = "input") -> str:
    """sha256 (hex) of a file's bytes; PhysinvInputError naming ``role`` when it cannot be read."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except FileNotFoundError:
        raise PhysinvInputError(f"{role} file not found: {path}") from None
    except OSError as exc:
        raise PhysinvInputError(f"{role} file {path} is not readable: {exc}") from None
    return h.hexdigest()


def input_files(spec: TrialSpec) -> dict[str, Path]:
    """The files a trial reads, by role, including the force data file its external loads name."""
    files = dict(spec.inputs())
    if spec.external_loads is not None and spec.external_loads.is_file():
        from physinv.io.grf import read_external_loads

        try:
            files["external_loads_data"], _ = read_external_loads(spec.external_loads, warn=False)
        except PhysinvInputError:
            pass  # the importer reports a bad external loads file with its own message
    return files


def settings_record(settings: Any) -> dict[str, Any]:
    """The settings that enter the key (all but ``NOT_IN_KEY``)."""
    d = settings.to_dict()
    for k in NOT_IN_KEY:
        d.pop(k, None)
    return d


def trial_key(spec: TrialSpec, settings: Any) -> tuple[str, dict[str, Any]]:
    """(key hex, record of what was hashed: file paths (`physinv.io.paths.recorded_path`) and sha256s,
    transforms, settings)."""
    files = {role: {"path": recorded_path(path), "sha256": file_sha256(path, f"{spec.where}: {role}")}
             for role, path in input_files(spec).items()}
    record: dict[str, Any] = {
        "key_version": KEY_VERSION,
        "kind": spec.kind,
        "inputs": files,
        "transforms": transforms(spec.options),
        "import": import_options(spec.options, spec.kind),
        "settings": settings_record(settings),
    }
    return canonical_hash({**record, "inputs": {r: f["sha256"] for r, f in files.items()}}), record


def canonical_hash(obj: Mapping[str, Any]) -> str:
    """sha256 of the canonical JSON (sorted keys, no whitespace) of ``obj``."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
