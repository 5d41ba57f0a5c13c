"""FMU log messages, each delivered to the instance that sent it.

Every FMU instance gets a :class:`MessageLog` and an integer id, which it receives back as the
FMI ``componentEnvironment`` (2.0) or ``instanceEnvironment`` (3.0) of every message. One
process-wide function receives all messages (FMI 2.0's variadic ones formatted by the native
logger proxy, :mod:`cosim.native`; FMI 3.0's arrive formatted) and files each under its id. The
receiving functions live as long as the process, so a message from any FMU, even one whose
slave is gone, never calls freed memory. (FMPy's ``addLoggerProxy`` keeps one logger for the
whole process: every message goes to the instance registered last.)
"""

from __future__ import annotations

import itertools
import logging
import weakref
from collections import deque
from dataclasses import dataclass
from typing import Any

__all__ = ["STATUS_NAMES", "LogMessage", "MessageLog", "fmi2_callbacks", "fmi3_log_callback", "register"]

logger = logging.getLogger("cosim.fmu.slave")

#: fmi2Status / fmi3Status by value.
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_LOG_LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR, 4: logging.CRITICAL}
#: Statuses whose message explains a failure: they go into the reason of a failed call.
PROBLEMS = ("Warning", "Discard", "Error", "Fatal")


@dataclass(frozen=True)
class LogMessage:
    """One message an FMU passed to its logger.

    ``status`` is the FMI status without the version prefix (``OK``, ``Warning``, ``Discard``,
    ``Error``, ``Fatal``).
    """

    instance: str
    status: str
    category: str
    message: str

    def __str__(self) -> str:
        return f"[{self.status}] {self.instance}: {self.message}"


class MessageLog:
    """The messages of one FMU instance: the last 1000, and every problem since :meth:`mark`."""

    def __init__(self, instance: str) -> None:
        self.instance = instance
        self.messages: deque[LogMessage] = deque(maxlen=1000)
        self._problems: list[LogMessage] = []

    def add(self, status: int, category: str, message: str, instance: str) -> None:
        entry = LogMessage(
            instance or self.instance, STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status), category, message
        )
        self.messages.append(entry)
        if entry.status in PROBLEMS:
            self._problems.append(entry)
            del self._problems[:-20]  # a reason needs the last few, not a flood
        if logger.isEnabledFor(_LOG_LEVELS.get(status, logging.ERROR)):
            logger.log(_LOG_LEVELS.get(status, logging.ERROR), "%s", entry)

    def mark(self) -> None:
        """Forget earlier problems: the next :meth:`reason` is about what follows."""
        self._problems.clear()

    def reported_error(self) -> bool:
        """Whether a message since :meth:`mark` had the status Error or Fatal."""
        return any(problem.status in ("Error", "Fatal") for problem in self._problems)

    def reason(self) -> str:
        """The FMU's own words about the latest problem, one line, or ``""``."""
        if not self._problems:
            return ""
        return " ".join(self._problems[-1].message.split())


_logs: weakref.WeakValueDictionary[int, MessageLog] = weakref.WeakValueDictionary()
_ids = itertools.count(1)


def register(log: MessageLog) -> int:
    """The id an instance's messages arrive under; the log is forgotten when it is collected."""
    ident = next(_ids)
    _logs[ident] = log
    return ident


def _deliver(environment: int | None, instance: bytes | None, status: int, category: bytes | None, message: bytes | None) -> None:
    name = (instance or b"").decode("utf-8", "replace")
    log = _logs.get(environment or 0)
    if log is None:  # an FMU that does not pass the environment back: find it by instance name
        log = next((entry for entry in list(_logs.values()) if entry.instance == name), None)
    text = (message or b"").decode("utf-8", "replace")
    if log is not None:
        log.add(status, (category or b"").decode("utf-8", "replace"), text, name)
    else:
        logger.log(_LOG_LEVELS.get(status, logging.ERROR), "[%s] %s: %s", status, name, text)


_fmi2_sink: Any = None
_fmi3_logger: Any = None


def fmi2_callbacks(ident: int) -> Any:
    """``fmi2CallbackFunctions`` for one instance: the native logger proxy, calloc/free, ``ident``."""
    global _fmi2_sink
    from fmpy import calloc, free
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    from cosim import native

    if _fmi2_sink is None:
        _fmi2_sink = native.LOG_SINK(_deliver)  # kept for the life of the process
        native.set_log_sink(_fmi2_sink)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(native.fmi2_logger())
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = ident
    return callbacks


def fmi3_log_callback() -> Any:
    """The ``fmi3LogMessageCallback`` of every FMI 3.0 instance (the environment is its id)."""
    global _fmi3_logger
    from fmpy.fmi3 import fmi3LogMessageCallback

    if _fmi3_logger is None:

        def deliver(environment: int | None, status: int, category: bytes | None, message: bytes | None) -> None:
            _deliver(environment, None, status, category, message)

        _fmi3_logger = fmi3LogMessageCallback(deliver)  # kept for the life of the process
    return _fmi3_logger
