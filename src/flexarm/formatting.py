"""Numbers for people: intervals and estimates printed to the precision their width needs."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["finite_or_none", "format_interval", "plural", "significant_decimals"]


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


def plural(count: int, word: str, plural_form: str | None = None) -> str:
    """``"1 mode"``, ``"3 modes"``: a count with its noun in the right number.

    Examples
    --------
    >>> plural(1, "mode"), plural(4, "segment")
    ('1 mode', '4 segments')
    """
    return f"{count} {word if count == 1 else (plural_form or word + 's')}"


def finite_or_none(value: Any, bad: list[str], path: str = "") -> Any:
    """A copy of a JSON-like ``value`` with every non-finite float replaced by None.

    Parameters
    ----------
    value : dict, list, tuple, float or other
        The structure to clean (dicts and lists are copied, other values kept).
    bad : list of str
        Receives the path (``fit[0].ci95_hz[1]``) of each replaced number.
    path : str
        Path of ``value`` itself (for the recursion).

    Examples
    --------
    >>> bad = []
    >>> finite_or_none({"f": [1.0, float("inf")]}, bad), bad
    ({'f': [1.0, None]}, ['f[1]'])
    """
    if isinstance(value, dict):
        return {key: finite_or_none(item, bad, f"{path}.{key}" if path else str(key))
                for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(item, bad, f"{path}[{i}]") for i, item in enumerate(value)]
    if isinstance(value, complex):
        if math.isfinite(value.real) and math.isfinite(value.imag):
            return value
        bad.append(path)
        return None
    if isinstance(value, float | int) and not isinstance(value, bool):
        if isinstance(value, float) and not math.isfinite(value):
            bad.append(path)
            return None
    elif hasattr(value, "dtype") and getattr(value, "ndim", 1) == 0:  # numpy scalar
        return finite_or_none(value.item(), bad, path)
    return value
