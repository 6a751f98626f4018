"""The EMG calibration file: fitted scale factors and delays of one subject (physinv calibrate-emg).

JSON: ``{"format": "physinv-emg-calibration", "version": 1, "scales": {group: s}, "scale_spread":
{group: max − min over trials}, "delays_s": {channel: d}, "scale_groups": {group: [channels]},
"fitted_with": {...}, "trials": [...]}``. Applying it (:func:`apply_calibration`) fixes those scale
factors and delays, so they are no longer decision variables.
"""
from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from physinv.emg_tracking import EmgTracking
from physinv.errors import PhysinvInputError

FORMAT = "physinv-emg-calibration"
VERSION = 1


def save_calibration(doc: dict[str, Any], path: str | os.PathLike) -> Path:
    """Write the calibration document atomically."""
    from physinv.io.results import write_json

    return write_json(Path(path), doc)


def load_calibration(path: str | os.PathLike) -> dict[str, Any]:
    """Read and check a calibration file written by :func:`save_calibration`."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except OSError:
        raise PhysinvInputError(f"{p}: EMG calibration file not found (write one with physinv calibrate-emg)") from None
    except json.JSONDecodeError as exc:
        raise PhysinvInputError(f"{p}: not valid JSON ({exc}); write it with physinv calibrate-emg") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise PhysinvInputError(f"{p}: not a physinv EMG calibration file (format {FORMAT!r} expected)")
    if doc.get("version") != VERSION:
        raise PhysinvInputError(f"{p}: calibration file version {doc.get('version')!r}, this physinv reads {VERSION}")
    for key in ("scales", "delays_s"):
        if not isinstance(doc.get(key), dict):
            raise PhysinvInputError(f"{p}: {key!r} must be an object of name -> number")
        for k, v in doc[key].items():
            if not isinstance(v, (int, float)) or not np.isfinite(v):
                raise PhysinvInputError(f"{p}: {key}[{k!r}] = {v!r} is not a finite number")
    return doc


def apply_calibration(options: EmgTracking, doc: dict[str, Any]) -> EmgTracking:
    """``options`` with the calibration's scale factors and delays fixed (and its scale groups)."""
    groups = dict(options.scale_groups)
    groups.update({g: tuple(cs) for g, cs in (doc.get("scale_groups") or {}).items()})
    return replace(options, scales=tuple(doc["scales"].items()), delays=tuple({**dict(options.delays), **doc["delays_s"]}.items()),
                   scale_groups=tuple(groups.items()))
