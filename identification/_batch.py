"""Grouping of signals by length so that each group is simulated in one vectorized call (private)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def group_by_length(*signal_lists: Sequence[np.ndarray]) -> list[tuple[np.ndarray, ...]]:
    """Stack parallel lists of 1-D signals into 2-D ``(S_g, T_g)`` arrays, one group per length.

    ``group_by_length(us, ys)`` returns ``[(U_1, Y_1), (U_2, Y_2), ...]``. Signal order inside a
    group follows the input order; groups are ordered by first appearance.
    """
    first = signal_lists[0]
    groups: dict[int, list[int]] = {}
    for k, s in enumerate(first):
        groups.setdefault(s.shape[-1], []).append(k)
    return [tuple(np.stack([lst[k] for k in idx]) for lst in signal_lists) for idx in groups.values()]
