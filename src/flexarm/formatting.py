"""Numbers for people: intervals and estimates printed to the precision their width needs."""

from __future__ import annotations

import math

__all__ = ["format_interval", "significant_decimals"]


def significant_decimals(width: float, digits: int = 2) -> int:
    """Decimals needed to show ``digits`` significant figures of ``width`` (>= 0).

    Parameters
    ----------
    width : float
        The width (or standard error) that sets the precision; zero or non-finite gives 6.
    digits : int
        Significant figures of the width to keep.

    Examples
    --------
    >>> significant_decimals(0.00042)
    5
    >>> significant_decimals(12.0)
    0
    """
    if not (math.isfinite(width) and width > 0):
        return 6
    return max(0, digits - 1 - math.floor(math.log10(width)))


def format_interval(low: float, high: float, *, digits: int = 2, sep: str = ", ") -> str:
    """``[low, high]`` with as many decimals as two significant figures of the width need.

    An interval printed at the estimate's precision can read ``[0.18339, 0.18339]``; here the
    two ends always differ in the last shown digit (unless the width is zero).

    Examples
    --------
    >>> format_interval(0.183386, 0.183394)
    '[0.1833860, 0.1833940]'
    >>> format_interval(0.61, 0.66)
    '[0.610, 0.660]'
    """
    if not (math.isfinite(low) and math.isfinite(high)):
        return "[-, -]"
    decimals = significant_decimals(abs(high - low), digits)
    return f"[{low:.{decimals}f}{sep}{high:.{decimals}f}]"
