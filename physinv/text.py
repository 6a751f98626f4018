"""Numbers in messages for people: as few digits as read well, as many as needed to differ.

>>> span(0.016666, 0.016672)
'0.016666..0.016672'
>>> span(0.0167, 0.0167)
'0.0167'
>>> span(1.0, 2.5, unit="s")
'1..2.5 s'
"""
from __future__ import annotations

__all__ = ["distinct", "span"]


def distinct(a: float, b: float, sig: int = 3) -> tuple[str, str]:
    """``a`` and ``b`` with ``sig`` significant digits, more (up to 17) until they print differently."""
    if a == b:
        return f"{a:.{sig}g}", f"{b:.{sig}g}"
    for p in range(sig, 18):
        sa, sb = f"{a:.{p}g}", f"{b:.{p}g}"
        if sa != sb:
            return sa, sb
    return sa, sb


def span(lo: float, hi: float, *, sig: int = 3, unit: str = "") -> str:
    """"lo..hi unit" with bounds that differ in print whenever they differ in value (one number if equal)."""
    a, b = distinct(float(lo), float(hi), sig)
    text = a if a == b else f"{a}..{b}"
    return f"{text} {unit}" if unit else text
