"""OpenSim import. `import_trial` runs OpenSim in a separate worker process (`worker.py` is the
only module that imports ``opensim``); this package never imports ``opensim`` itself.

The names below are imported from `physinv.io.opensim.importer` on first use (PEP 562): the
worker, a module of this package, then does not load the importer and what it imports."""
from __future__ import annotations

from physinv.lazy import lazy_exports

__all__ = ["import_trial", "CoordinateActuatorSpec", "clean_environment", "opensim_available", "save_bundle",
           "OUTPUT_KEYS", "MOCOINVERSE_EQUIVALENT"]
__getattr__, __dir__ = lazy_exports(__name__, dict.fromkeys(__all__, "physinv.io.opensim.importer"), globals())
