"""The communication grid of a run: t_k = t_0 + k h for k = 0 .. n, with n a whole number.

Times are computed from the integer k, never accumulated, so the grid of a long run does not
drift. The scenario checks its ``time`` section with :func:`step_count`, and the master steps on
the same grid.
"""

from __future__ import annotations

import math

from cosim.errors import InputError

__all__ = ["step_count"]


def step_count(start: float, stop: float, step: float) -> int:
    """The number of steps n with t_0 + n h = t_stop, refusing a stop time off the grid.

    Raises
    ------
    InputError
        A step that is not a finite number > 0, or (stop - start) / step not a whole number >= 1
        (to 1e-9 relative).
    """
    if not (step > 0 and math.isfinite(step)):
        raise InputError(f"time.step: expected a finite number > 0 but found {step}")
    ratio = (stop - start) / step
    if not math.isfinite(ratio):
        raise InputError(
            f"time: expected a finite number of steps, found (stop - start) / step = ({stop!r} - {start!r}) / {step!r} = {ratio!r}"
        )
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise InputError(f"time: expected stop - start to be a positive multiple of step, found (stop - start) / step = {ratio:.12g}")
    return n
