"""Commands timed as a user runs them: a fresh process each, its wall time and its peak memory.

The peak resident set size comes from ``wait4`` on that one child, so it is the child's own
(Linux reports it in kB), not the largest of every child this process ever waited for.

This sandbox sets PYTHONDONTWRITEBYTECODE, which a user's machine does not: without the cached
bytecode every import compiles its module again. The children run without it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

#: The cosim command of this environment (the venv's, next to its python).
COSIM = Path(sys.executable).with_name("cosim")


@dataclass(frozen=True)
class ChildRun:
    """One finished child process."""

    seconds: float
    peak_mb: float  # peak resident set size, MB (10^6 bytes)
    returncode: int
    stdout: str
    stderr: str


def child_environment() -> dict[str, str]:
    """This process's environment as a user's shell would give it: bytecode caching on."""
    environment = dict(os.environ)
    environment.pop("PYTHONDONTWRITEBYTECODE", None)
    return environment


def run_child(command: Sequence[str], *, check: bool = True) -> ChildRun:
    """Run ``command`` in a fresh process; its wall time from start to exit, and its peak memory."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        began = time.perf_counter()
        process = subprocess.Popen(list(command), stdout=out, stderr=err, env=child_environment())
        _, status, usage = os.wait4(process.pid, 0)
        seconds = time.perf_counter() - began
        process.returncode = os.waitstatus_to_exitcode(status)  # waited for here, not by Popen
        out.seek(0)
        err.seek(0)
        run = ChildRun(seconds, usage.ru_maxrss * 1024 / 1e6, process.returncode, out.read().decode(), err.read().decode())
    if check and run.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} exited with {run.returncode}:\n{run.stderr or run.stdout}")
    return run


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as ``uptime`` shows them."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())
