"""How the host's CSV traces and tables write a number: fixed digits, and an empty cell for a value
that is missing (None, or NaN: a trial that never settled, a frame without a state), which
spreadsheets and pandas read back as missing rather than as the text "nan"."""

from __future__ import annotations

import math


def cell(x: float | None, digits: int) -> str:
    """`x` with `digits` decimals, or "" when it is missing."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return ""
    return f"{x:.{digits}f}"


__all__ = ["cell"]
