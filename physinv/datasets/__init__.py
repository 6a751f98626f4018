"""The embedded default trial: 3-D walking, 80 muscles, EMG (see ATTRIBUTION.md).

``load_default_bundle()`` returns its arrays (numpy only, no OpenSim). It was derived from the
opensim-core Moco example3DWalking trial by ``python -m physinv.datasets.build_default``.
"""
from __future__ import annotations

from importlib.resources import as_file, files
from pathlib import Path

import numpy as np

from physinv.errors import PhysinvInputError

__all__ = ["default_trial_path", "load_default_bundle", "DEFAULT_TRIAL"]

DEFAULT_TRIAL = "walking3d.npz"


def default_trial_path() -> Path:
    """Path of the packaged ``walking3d.npz``."""
    return Path(str(files("physinv.datasets").joinpath(DEFAULT_TRIAL)))


def load_default_bundle() -> dict[str, np.ndarray]:
    """The default trial's arrays: time, coord_names, q, qdot, tau_id, muscle_names, lmt, vmt,
    moment_arm [T, M, J], param_*, flag_*, act_*, emg [T, C], emg_map_channel/emg_map_muscle,
    grf_vertical, body_mass, fl_active, fv, cos_pennation, fmax_eff, f_damping, provenance (JSON)."""
    res = files("physinv.datasets").joinpath(DEFAULT_TRIAL)
    with as_file(res) as p:
        if not Path(p).is_file():
            raise PhysinvInputError(
                f"the default trial {p} is missing; rebuild it with "
                "`python -m physinv.datasets.build_default --shared ../shared` (needs opensim)")
        with np.load(p, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
