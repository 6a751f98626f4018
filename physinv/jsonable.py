"""Turn numpy-laden structures into plain JSON values (one place for every writer)."""
from __future__ import annotations

from typing import Any

import numpy as np


def to_jsonable(x: Any) -> Any:
    """Dicts, lists, arrays and numpy scalars → JSON types; NaN and ±inf → None."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if np.isfinite(v) else None
    return x
