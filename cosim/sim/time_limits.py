"""A run's time limit and a process's death, in words: shared by ``cosim run`` and ``cosim batch``.

A run past its limit is first asked to stop between two steps (it keeps its rows, incomplete);
one that does not answer by :func:`kill_deadline` is stuck inside an FMU call and its process is
killed. A process that dies is described by its signal (:func:`signal_name`).
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator
from typing import Any

from cosim.errors import SimulationError
from cosim.numbers import real_scalar

__all__ = ["MAX_TIMEOUT", "MIN_TIMEOUT", "kill_deadline", "killed_reason", "signal_name", "time_limit", "timeout_problem", "timeout_reason"]

#: The shortest time limit of a run, in seconds: a shorter one would fire before anything of the
#: run could be measured (its process takes a tenth of a second to start).
MIN_TIMEOUT = 1e-3
#: The longest, in seconds (about 31.7 years): the interval timer holds at most 2^63 ns.
MAX_TIMEOUT = 1e9


def timeout_problem(value: Any, key: str) -> str | None:
    """Why ``value`` (a number, or command-line text) is not a time limit, or None: it must be a
    number of seconds in [:data:`MIN_TIMEOUT`, :data:`MAX_TIMEOUT`]."""
    seconds = real_scalar(value)
    if seconds is not None and MIN_TIMEOUT <= seconds <= MAX_TIMEOUT:
        return None
    return f"{key}: expected a number of seconds in [{MIN_TIMEOUT:g}, {MAX_TIMEOUT:g}] but found {value!r}"


def timeout_reason(timeout: float) -> str:
    """The reason a run stopped at its time limit gives (``--timeout``, a batch's ``timeout:``)."""
    return f"stopped at the time limit of {timeout:g} s per run (timeout)"


@contextlib.contextmanager
def time_limit(timeout: float | None) -> Iterator[Callable[[], None]]:
    """Inside, ``timeout`` seconds after entry, SIGALRM raises :class:`SimulationError` with
    :func:`timeout_reason` wherever the main thread is (the master then stops between two steps);
    None: no limit.

    Yields ``disarm()``, which cancels the limit early: call it when the loop is over, so that
    writing the result is never cut short. On exit the limit is cancelled and the previous
    handler restored.
    """
    if timeout is None:
        yield lambda: None
        return
    armed = True

    def past_limit(signum: int, frame: object) -> None:
        if armed:  # not once disarmed: the signal may already be on its way
            raise SimulationError(timeout_reason(timeout))

    def disarm() -> None:
        nonlocal armed
        armed = False
        signal.setitimer(signal.ITIMER_REAL, 0)

    previous = signal.signal(signal.SIGALRM, past_limit)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        yield disarm
    finally:
        disarm()
        signal.signal(signal.SIGALRM, previous)


def kill_deadline(timeout: float) -> float:
    """Seconds after its start at which a run past its time limit has its process killed.

    The run is asked to stop at ``timeout``; it then has 5 s and a tenth of the limit more to
    hand back the rows it recorded (formatting a long run's CSV takes a while).
    """
    return timeout + 5.0 + 0.1 * timeout


def killed_reason(timeout: float, process: str = "worker process", rows: str = "no rows were kept") -> str:
    """The reason of a run killed past :func:`kill_deadline`, naming its process and what was kept."""
    return (
        f"{timeout_reason(timeout)}; it did not stop within {kill_deadline(timeout) - timeout:g} s more "
        f"(stuck in an FMU call?), so its {process} was killed and {rows}"
    )


def signal_name(exitcode: int | None) -> str:
    """How a process ended, from its exit code (negative: the signal that killed it)."""
    if exitcode is None:
        return "exit status unknown"
    if exitcode < 0:
        try:
            return f"signal {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"signal {-exitcode}"
    return f"exit code {exitcode}"
