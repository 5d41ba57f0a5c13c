"""A run's time limit and a process's death, in words: shared by ``cosim run`` and ``cosim batch``.

A run past its limit is first asked to stop between two steps (it keeps its rows, incomplete);
one that does not answer by :func:`kill_deadline` is stuck inside an FMU call and its process is
killed. A process that dies is described by its signal (:func:`signal_name`).
"""

from __future__ import annotations

import signal
from typing import Any

from cosim.errors import SimulationError
from cosim.numbers import real_scalar

__all__ = ["MAX_TIMEOUT", "MIN_TIMEOUT", "TimeLimit", "kill_deadline", "killed_reason", "signal_name", "timeout_problem", "timeout_reason"]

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


class TimeLimit:
    """SIGALRM, ``timeout`` seconds after :meth:`arm`, raises :class:`SimulationError` with
    :func:`timeout_reason` wherever the main thread is (the master then stops between two steps);
    None: no limit. :meth:`disarm` cancels it and puts the previous handler back; it may be called
    any number of times, and a signal already on its way when it is called raises nothing.
    """

    def __init__(self, timeout: float | None) -> None:
        self.timeout = timeout
        self._armed = False
        self._previous: Any = None

    def _past_limit(self, signum: int, frame: object) -> None:
        if self._armed:
            assert self.timeout is not None
            raise SimulationError(timeout_reason(self.timeout))

    def arm(self) -> None:
        if self.timeout is None or self._armed:
            return
        self._previous = signal.signal(signal.SIGALRM, self._past_limit)
        self._armed = True
        signal.setitimer(signal.ITIMER_REAL, self.timeout)

    def disarm(self) -> None:
        if not self._armed:
            return
        self._armed = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, self._previous)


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
