"""The size of a run's result, known before anything is allocated or run.

A result is rows x columns (``time`` and every written signal): float64 in memory for the Python
API's :func:`cosim.sim.closed_loop.run_prepared`, about 20 characters per value in the CSV that
``cosim run`` streams to disk. A run whose result would be beyond any use (a mistyped stop time)
is bad input, refused when the scenario is prepared (so by ``cosim validate``, ``cosim run`` and
``cosim batch`` alike, exit code 2) with the numbers and the ways to make it fit, instead of a
MemoryError or a full disk after ``validate`` called it valid.
"""

from __future__ import annotations

import math

__all__ = ["MAX_RESULT_VALUES", "recorded_rows", "size_problem"]

#: The most values (rows x columns) a result may hold: 800 MB of float64 in memory, about 2 GB of CSV.
MAX_RESULT_VALUES = 100_000_000

_CSV_BYTES_PER_VALUE = 20  # the shortest round-trip text and a separator, at most about 20


def recorded_rows(steps: int, every: int) -> int:
    """Rows recorded over ``steps`` communication steps: k = 0, m, 2m, ... and always the last."""
    return steps // every + 1 + (1 if steps % every else 0)


def _size(values: int, bytes_per_value: int) -> str:
    size = values * bytes_per_value
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if size >= scale:
            return f"{size / scale:.3g} {unit}"
    return f"{size / 1e3:.3g} kB"


def size_problem(*, steps: int, every: int, columns: int, limit: int = MAX_RESULT_VALUES) -> str | None:
    """Why a result of ``steps`` steps recorded every ``every``-th, ``columns`` wide, is too big, or None.

    The message gives the rows, columns and bytes, and the smallest ``output.every`` that fits.
    """
    rows = recorded_rows(steps, every)
    values = rows * columns
    if values <= limit:
        return None
    # rows(m) <= steps / m + 2, so this m fits (and m = steps, two rows, always does).
    fits = min(steps, math.ceil(steps * columns / max(1, limit - 2 * columns)))
    return (
        f"output: the result would hold {rows:,} rows ({steps:,} steps, output.every {every}) x {columns} columns = "
        f"{values:.3g} values ({_size(values, 8)} in memory, about {_size(values, _CSV_BYTES_PER_VALUE)} of CSV), "
        f"more than the limit of {limit:.3g} values; record every m-th step with output.every: {fits} or more"
        ", write fewer columns with output.signals, or shorten the run (time.stop - time.start)"
    )
