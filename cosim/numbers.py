"""Numbers from untyped input (YAML, JSON, the command line), checked the same way everywhere.

YAML gives ``true`` as a bool, which Python counts as an int; ``.nan`` and ``.inf`` as floats.
Neither is a usable coefficient, gain or time, so :func:`is_number` refuses both, and every
parser of the package builds on it.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from cosim.errors import InputError

__all__ = ["is_integer", "is_number", "number_problem", "positive_integer", "positive_number", "real_scalar"]


def _kinds(*, integer: bool) -> tuple[type, ...]:
    # A value cannot be a numpy scalar unless numpy is imported, so this module never imports it.
    np = sys.modules.get("numpy")
    if integer:
        return (int, np.integer) if np is not None else (int,)
    return (int, float, np.integer, np.floating) if np is not None else (int, float)


def is_number(value: Any) -> bool:
    """A finite real number: an int or float (numpy scalars included), not a bool, not NaN or inf."""
    return isinstance(value, _kinds(integer=False)) and not isinstance(value, bool) and math.isfinite(float(value))  # type: ignore[arg-type]


def is_integer(value: Any) -> bool:
    """An integer (numpy integers included), not a bool."""
    return isinstance(value, _kinds(integer=True)) and not isinstance(value, bool)


def real_scalar(value: Any, *, minimum: float | None = None, inclusive: bool = False) -> float | None:
    """``value`` as a float if it converts to a finite real above (``inclusive``: at least)
    ``minimum``, else None. Strings that spell a number are accepted (command-line text)."""
    if isinstance(value, bool):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(number):
        return None
    if minimum is not None and not (number >= minimum if inclusive else number > minimum):
        return None
    return number


def number_problem(value: Any, key: str, *, low: float | None = None, high: float | None = None, low_inclusive: bool = False) -> str | None:
    """The problem with a number read from a file, as ``key: expected ..., found ...``, or None.

    With both bounds the range is closed, ``[low, high]``; with ``low`` alone it is open unless
    ``low_inclusive``.
    """
    if low is not None and high is not None:
        expected = f"a number in [{low:g}, {high:g}]"
    elif low is not None:
        expected = f"a number {'>=' if low_inclusive else '>'} {low:g}"
    else:
        expected = "a number"
    if not is_number(value):
        return f"{key}: expected {expected}, found {value!r}"
    x = float(value)
    too_low = low is not None and (x < low if (low_inclusive or high is not None) else x <= low)
    too_high = high is not None and x > high
    return f"{key}: expected {expected}, found {value!r}" if too_low or too_high else None


def positive_number(value: Any, name: str) -> float:
    """A finite number > 0, else an :class:`~cosim.errors.InputError` naming ``name``."""
    number = real_scalar(value, minimum=0.0)
    if number is None:
        raise InputError(f"{name}: expected a finite number > 0 but found {value!r}")
    return number


def positive_integer(value: Any, name: str) -> int:
    """A whole number >= 1 (an int, or text spelling one), else an InputError naming ``name``."""
    try:
        number = int(value) if isinstance(value, str) or is_integer(value) else None
    except ValueError:
        number = None
    if number is None or number < 1:
        raise InputError(f"{name}: expected a whole number >= 1 but found {value!r}")
    return number
