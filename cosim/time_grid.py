"""The communication grid of a run: t_k = t_0 + k h for k = 0 .. n, with n a whole number.

Times are computed from the integer k, never accumulated, so the grid of a long run does not
drift. The scenario checks its ``time`` section with :func:`step_count`, and the master steps on
the same grid.
"""

from __future__ import annotations

import math

from cosim.errors import InputError

__all__ = ["MAX_TIME", "step_count"]

#: The largest magnitude of a start or stop time, in seconds (about 31.7 years): beyond any run,
#: and within what importers that count time in integer nanoseconds can hold (libcosim: 2^63 ns,
#: about 292 years). A step as long as that (``stop: 1e300, step: 1e300``, one step) would
#: overflow the exact discretisation of the observer, e^{G h}, long before.
MAX_TIME = 1e9


def step_count(start: float, stop: float, step: float) -> int:
    """The number of steps n with t_0 + n h = t_stop, refusing a stop time off the grid.

    Raises
    ------
    InputError
        A step that is not a finite number > 0, (stop - start) / step not a whole number >= 1
        (to 1e-9 relative), or a start or stop time beyond :data:`MAX_TIME`.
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
    for key, value in (("time.start", start), ("time.stop", stop)):
        if abs(value) > MAX_TIME:
            raise InputError(f"{key}: expected a time in [{-MAX_TIME:g}, {MAX_TIME:g}] s (about 31.7 years either way) but found {value!r}")
    return n
