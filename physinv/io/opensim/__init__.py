"""OpenSim import. `import_trial` runs OpenSim in a separate worker process (`worker.py` is the
only module that imports ``opensim``); this package never imports ``opensim`` itself."""
from physinv.io.opensim.importer import (
    MOCOINVERSE_EQUIVALENT,
    OUTPUT_KEYS,
    CoordinateActuatorSpec,
    clean_environment,
    import_trial,
    opensim_available,
    save_bundle,
)

__all__ = ["import_trial", "CoordinateActuatorSpec", "clean_environment", "opensim_available", "save_bundle",
           "OUTPUT_KEYS", "MOCOINVERSE_EQUIVALENT"]
