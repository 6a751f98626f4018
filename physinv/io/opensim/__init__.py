"""OpenSim import. `import_trial` runs OpenSim in a separate worker process (`worker.py` is the
only module that imports ``opensim``); this package never imports ``opensim`` itself.

The names below are imported from `physinv.io.opensim.importer` on first use (PEP 562): the
worker, a module of this package, then does not load the importer and what it imports."""
from __future__ import annotations

import importlib
from typing import Any

__all__ = ["import_trial", "CoordinateActuatorSpec", "clean_environment", "opensim_available", "save_bundle",
           "OUTPUT_KEYS", "MOCOINVERSE_EQUIVALENT"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return getattr(importlib.import_module("physinv.io.opensim.importer"), name)
    raise AttributeError(f"module 'physinv.io.opensim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(__all__) | set(globals()))
