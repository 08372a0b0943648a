"""Input errors that carry the input they are about, and the checks that raise them.

Every check of user input raises :class:`InputError`, a ``ValueError`` whose
one-line message names the input, the allowed range, the value received and
the fix, so that the command line can print it as it is. The error keeps the
input's name apart from the rest of the text: a layer that knows the input
by another name (the scenario key ``tire.slip``, the command-line flag
``--slip``) relabels it with :meth:`InputError.named`; nothing ever parses a
message.

>>> error = InputError("tire.slip", "must be in [0, 1]; got 1.5.")
>>> str(error), str(error.named("--slip"))
('tire.slip must be in [0, 1]; got 1.5.', '--slip must be in [0, 1]; got 1.5.')
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "InputError",
    "as_param",
    "check_choice",
    "check_integer",
    "check_range",
    "range_text",
    "suggest",
]


class InputError(ValueError):
    """A bad input, reported as ``<label> <detail>`` on one line.

    Args:
        parameter: the input as the code that checks it names it (a
            qualified name such as ``"tire.slip"`` or ``"load"``), or None
            for an error about no single input (a malformed document).
        detail: the message after the label: the requirement, the value
            received and the fix (``"must be in [0, 1]; got 1.5. ..."``).
        label: how the message names the input (default: ``parameter``);
            ``""`` for a message that is ``detail`` alone.

    Attributes:
        parameter: as given.
        detail: as given.
        label: the name the message uses.
    """

    def __init__(self, parameter: str | None, detail: str, *, label: str | None = None):
        self.parameter = parameter
        self.detail = detail
        self.label = parameter if label is None else label
        super().__init__(f"{self.label} {detail}" if self.label else detail)

    def named(self, label: str) -> InputError:
        """The same error, of the same type, naming its input ``label``."""
        return self.as_type(type(self), label)

    def as_type(self, cls: type[InputError], label: str | None = None) -> InputError:
        """The same error as an instance of ``cls`` (a subclass), maybe relabelled."""
        return cls(
            self.parameter, self.detail, label=self.label if label is None else label
        )

    def __reduce__(self):  # errors cross process boundaries (executors)
        return _rebuild, (type(self), self.parameter, self.detail, self.label)


def _rebuild(cls, parameter, detail, label):
    return cls(parameter, detail, label=label)


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def range_text(
    low: float | None,
    high: float | None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
) -> str:
    """The requirement of a range in words: ``in [0, 1]``, ``> 0 kg``, ``finite``.

    >>> range_text(0.0, 0.01, low_open=True, unit="s")
    'in (0, 0.01] s'
    """
    if low is not None and high is not None:
        left, right = "(" if low_open else "[", ")" if high_open else "]"
        text = f"in {left}{_fmt(low)}, {_fmt(high)}{right}"
    elif low is not None:
        text = f"{'>' if low_open else '>='} {_fmt(low)}"
    elif high is not None:
        text = f"{'<' if high_open else '<='} {_fmt(high)}"
    else:
        return "finite"
    return f"{text} {unit}" if unit else text


#: The types :func:`check_range` checks without numpy when they are in range
#: (a parameter set is checked field by field: 7 us a field with numpy);
#: everything else, and every refusal, goes through numpy as before.
_NUMBERS = (float, int, np.float64)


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
        name: the input's name (``"tire.slip"``, ``"load"``).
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
        InputError: naming the input, the allowed range and the first value
            outside it.

    >>> check_range("slip", 1.5, 0.0, 1.0, fix="Give a slip ratio.")
    Traceback (most recent call last):
    ...
    terramech.errors.InputError: slip must be in [0, 1]; got 1.5. Give a slip ratio.
    """
    if type(value) in _NUMBERS:  # a plain number in range: no array operations
        x = float(value)
        if (
            math.isfinite(x)
            and (low is None or (x > low if low_open else x >= low))
            and (high is None or (x < high if high_open else x <= high))
        ):
            return np.asarray(x)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            name, f"must be a number; got {value!r}. {fix}".rstrip()
        ) from None
    bad = ~np.isfinite(array)
    if low is not None:
        bad |= (array <= low) if low_open else (array < low)
    if high is not None:
        bad |= (array >= high) if high_open else (array > high)
    if np.any(bad):
        first = array[bad].flat[0]
        where = "" if array.ndim == 0 else f" (at index {np.argwhere(bad)[0].tolist()})"
        requirement = range_text(
            low, high, low_open=low_open, high_open=high_open, unit=unit
        )
        raise InputError(
            name,
            f"must be {requirement}; got {_fmt(float(first))}{where}. {fix}".rstrip(),
        )
    return array


def check_integer(
    name: str, value, low: int, high: int | None = None, *, fix: str = ""
) -> int:
    """Check an integer in ``[low, high]``; booleans and floats are refused.

    >>> check_integer("every", 0, 1, fix="Record every step with 1.")
    Traceback (most recent call last):
    ...
    terramech.errors.InputError: every must be an integer >= 1; got 0. Record every step with 1.
    """  # noqa: E501
    ok = not isinstance(value, bool) and isinstance(value, int | np.integer)
    if not ok or value < low or (high is not None and value > high):
        top = f" and <= {high}" if high is not None else ""
        raise InputError(
            name, f"must be an integer >= {low}{top}; got {value!r}. {fix}".rstrip()
        )
    return int(value)


def suggest(value: str, allowed: Iterable[str]) -> str:
    """`` Did you mean 'x'?`` for the closest allowed string, or ``""``.

    >>> suggest("bumpy", ("flat", "bump"))
    " Did you mean 'bump'?"
    """
    close = difflib.get_close_matches(value, list(allowed), n=1, cutoff=0.6)
    return f" Did you mean {close[0]!r}?" if close else ""


def check_choice(
    name: str, value, allowed: Iterable[str], *, quote: bool = True, fix: str = ""
) -> str:
    """Check a string among ``allowed``, with a did-you-mean hint.

    Args:
        name: the input's name.
        value: what was given.
        allowed: the accepted strings.
        quote: list them quoted (``'linear', 'mr'``) or bare (``linear, mr``).
        fix: a sentence telling the user what to do.

    Returns:
        ``value``.

    Raises:
        InputError: naming the input and the choices.
    """
    allowed = tuple(allowed)
    if not isinstance(value, str) or value not in allowed:
        hint = suggest(value, allowed) if isinstance(value, str) else ""
        shown = ", ".join(map(repr, allowed)) if quote else ", ".join(allowed)
        raise InputError(
            name, f"must be one of {shown}; got {value!r}.{hint} {fix}".rstrip()
        )
    return value


def as_param(value: ArrayLike) -> float | np.ndarray:
    """A parameter as a float when scalar, else a read-only float64 array."""
    array = np.array(value, dtype=float)
    if array.ndim == 0:
        return float(array)
    array.setflags(write=False)
    return array
