"""One batch at a time per output directory: an exclusive lock on ``<output.dir>/.cosim-batch.lock``.

Two ``cosim batch`` processes writing one directory would interleave their run files and
summaries. The first takes an exclusive ``flock`` on the lock file and writes its pid, host,
command line and start time into it; a second finds the lock held and is refused (exit code 2)
with what the file says about the holder. The operating system releases the lock when the holder
ends, however it ends (``kill -9`` included), so a lock never outlives its batch; the file itself
stays, and only says who held it last.

Within one process the lock is re-entrant: the command line takes it once its executor is up
(so that a scheduler that never answers leaves no lock file behind), and
:func:`cosim.batch.loop.run_batch` takes it again (for callers of the Python API). Before the
executor starts, :func:`refuse_if_held` refuses a directory that is held at once, creating nothing.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import json
import os
import socket
import sys
from collections.abc import Iterator
from pathlib import Path

from cosim.errors import InputError

__all__ = ["LOCK_FILE", "hold_output_dir", "refuse_if_held"]

#: The lock file in a batch's output directory.
LOCK_FILE = ".cosim-batch.lock"

# How many holders in this process each directory it has locked has (the lock is re-entrant).
_holders: dict[Path, int] = {}


def _holder(path: Path) -> str:
    """What the lock file says about the process holding it."""
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        return f"pid {info['pid']} on {info['host']}, since {info['since']}: {info['command']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "a process that has not written its pid yet"


def _in_use(directory: Path, path: Path, what: str) -> InputError:
    return InputError(
        f"{what}: {directory} is in use by another cosim batch ({_holder(path)}); "
        "wait for it to finish, or give this batch another output.dir"
    )


def refuse_if_held(directory: Path, *, what: str) -> None:
    """Refuse ``directory`` if another process holds it now, creating nothing (no directory, no
    lock file): a check before a slow start (a cluster), not a lock; :func:`hold_output_dir`
    takes the lock.

    Raises
    ------
    InputError
        Another process holds the directory; the message names it by what it wrote.
    """
    directory = Path(directory).resolve()
    if directory in _holders:
        return
    path = directory / LOCK_FILE
    try:
        handle = open(path, encoding="utf-8")  # noqa: SIM115 - read-only: flock needs no write access
    except OSError:
        return  # no lock file, so no holder
    with handle:
        try:
            # A shared lock conflicts with the holder's exclusive one; released when closed.
            fcntl.flock(handle.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            raise _in_use(directory, path, what) from None


@contextlib.contextmanager
def hold_output_dir(directory: Path, *, what: str) -> Iterator[None]:
    """Hold ``directory`` exclusively for one batch while the block runs (creating it if missing).

    Parameters
    ----------
    what
        How messages name the directory, e.g. ``"batch.yaml: output.dir"``.

    Raises
    ------
    InputError
        Another process holds the directory; the message names it by what it wrote.
    """
    directory = Path(directory).resolve()
    if directory in _holders:
        _holders[directory] += 1
        try:
            yield
        finally:
            _holders[directory] -= 1
        return
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / LOCK_FILE
    handle = open(path, "a+", encoding="utf-8")  # noqa: SIM115 - held open for as long as the lock
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise _in_use(directory, path, what) from None
    since = datetime.datetime.now().isoformat(timespec="seconds")
    handle.seek(0)
    handle.truncate()
    handle.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": since, "command": " ".join(sys.argv)}))
    handle.flush()
    _holders[directory] = 1
    try:
        yield
    finally:
        del _holders[directory]
        handle.close()  # releases the lock
