"""The single error type of the :mod:`identification` package."""

from __future__ import annotations

__all__ = ["IdentificationError"]


class IdentificationError(ValueError):
    """Bad input to an identification routine.

    Raised for non-finite or empty data, constant signals that cannot excite a model, wrong or
    mismatched shapes, orders out of range and inconsistent constraints. The message names the
    argument, states what was expected and what was received, and says what to do. It subclasses
    :class:`ValueError`, so callers that already catch ``ValueError`` keep working.
    """
