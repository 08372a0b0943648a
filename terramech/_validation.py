"""Checks of user input that raise one-line, actionable ``ValueError``s.

Every message names the input, the allowed range, the value received and the
fix, so the command line can print it as it is.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool):
    if low is not None and high is not None:
        left, right = "(" if low_open else "[", ")" if high_open else "]"
        return f"in {left}{_fmt(low)}, {_fmt(high)}{right}"
    if low is not None:
        return f"{'>' if low_open else '>='} {_fmt(low)}"
    if high is not None:
        return f"{'<' if high_open else '<='} {_fmt(high)}"
    return "finite"


def check_range(
    name: str,
    value: ArrayLike,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
    fix: str = "",
) -> np.ndarray:
    """Check that every element of ``value`` is finite and inside a range.

    Args:
        name: the input's name as the user wrote it (``"slip"``, ``"--load"``).
        value: a number or an array of any shape.
        low: lower bound, or None for no bound.
        high: upper bound, or None for no bound.
        low_open: exclude ``low`` itself.
        high_open: exclude ``high`` itself.
        unit: unit appended to the range in the message (``"%"``, ``"N"``).
        fix: a sentence telling the user what to do.

    Returns:
        ``value`` as a float64 array.

    Raises:
        ValueError: naming the input, the allowed range and the first value
            outside it.

    >>> check_range("slip", 1.5, 0.0, 1.0, fix="Give a slip ratio.")
    Traceback (most recent call last):
    ...
    ValueError: slip must be in [0, 1]; got 1.5. Give a slip ratio.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a number; got {value!r}. {fix}".rstrip()
        ) from None
    bad = ~np.isfinite(array)
    if low is not None:
        bad |= (array <= low) if low_open else (array < low)
    if high is not None:
        bad |= (array >= high) if high_open else (array > high)
    if np.any(bad):
        first = array[bad].flat[0]
        unit_text = f" {unit}" if unit else ""
        where = "" if array.ndim == 0 else f" (at index {np.argwhere(bad)[0].tolist()})"
        raise ValueError(
            f"{name} must be {_range_text(low, high, low_open, high_open)}{unit_text}; "
            f"got {_fmt(float(first))}{where}. {fix}".rstrip()
        )
    return array


def as_param(value: ArrayLike) -> float | np.ndarray:
    """A parameter as a float when scalar, else a read-only float64 array."""
    array = np.array(value, dtype=float)
    if array.ndim == 0:
        return float(array)
    array.setflags(write=False)
    return array
