"""The machinery of the fault-injection suite: a case, the directory it runs in, and the page.

Each :class:`Case` of ``tests/fault_cases.py`` is one row of ``docs/reliability.md``: what is
wrong, the command line, the exit code, a part of the message, and what is on disk afterwards.
``tests/test_reliability.py`` builds every case's hostile input in a fresh :class:`Workspace`,
runs its command, and checks all four; it also checks that ``docs/reliability.md`` is exactly
:func:`render` of the cases, so the page cannot drift from what the workbench does.
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

__all__ = ["NOTHING", "ROOT", "SCENARIO", "Case", "Check", "Workspace", "nothing_written", "render", "wait_until"]

ROOT = Path(__file__).resolve().parent.parent
NOTHING = "nothing: no file written or changed"

SCENARIO = {
    "name": "s",
    "time": {"start": 0.0, "stop": 1.0, "step": 0.01},
    "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 0.5}},
    "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
    "controller": {"type": "odrc", "alpha": 0.5, "observer": {"poles": [-2, -3]}},
    "output": {"csv": "out/s.csv"},
}


@dataclass
class Workspace:
    """The fresh directory a case runs in (also the working directory), and what it may use."""

    root: Path
    request: Any  # pytest's FixtureRequest
    monkeypatch: Any
    #: Words of the case's command replaced before it runs, e.g. ``PORT`` by the port a helper
    #: server listens on (known once it listens).
    substitutions: dict[str, str] = field(default_factory=dict)
    _processes: list[subprocess.Popen] = field(default_factory=list)
    _mounts: list[Path] = field(default_factory=list)

    def write(self, name: str, content: Any) -> Path:
        """Write a file: text as it is, anything else as YAML."""
        path = self.root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content, sort_keys=False))
        return path

    def scenario(self, file: str = "s.yaml", /, **changes: Any) -> Path:
        """:data:`SCENARIO` written to ``file``, with top-level keys replaced (None removes one)."""
        data = copy.deepcopy(SCENARIO)
        for key, value in changes.items():
            if value is None:
                data.pop(key, None)
            else:
                data[key] = value
        return self.write(file, data)

    def batch(self, name: str = "b.yaml", base: str = "s.yaml", **keys: Any) -> Path:
        """A batch file over ``base`` writing into ``out/``, with the given keys."""
        return self.write(name, {"base": base, "output": {"dir": "out"}, **keys})

    @property
    def background_pids(self) -> list[int]:
        return [p.pid for p in self._processes]

    def fixture(self, name: str) -> Any:
        return self.request.getfixturevalue(name)

    def background(self, *args: str, ready: Callable[[], bool] | None = None, timeout: float = 60.0) -> subprocess.Popen:
        """Start a Python process (``python ARGS``) in the workspace, stopped when the case ends;
        wait until ``ready()`` holds, if given."""
        process = subprocess.Popen([sys.executable, *args], cwd=self.root, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self._processes.append(process)
        deadline = time.monotonic() + timeout
        while ready is not None and not ready():
            if process.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(
                    f"background {args} ended or took too long: {process.stderr.read().decode() if process.stderr else ''}"
                )
            time.sleep(0.05)
        return process

    def command(self, text: str) -> str:
        """A case's command with the :attr:`substitutions` made."""
        for word, value in self.substitutions.items():
            text = text.replace(word, value)
        return text

    def files(self) -> dict[str, int]:
        """Every file below the workspace, by relative path, with its modification time."""
        return {str(p.relative_to(self.root)): p.stat().st_mtime_ns for p in self.root.rglob("*") if p.is_file()}

    def small_disk(self, name: str, size: str) -> Path:
        """A directory of the workspace that is a file system of ``size`` (a tmpfs, ``96k``): a disk
        that fills up. Unmounted when the case ends."""
        path = self.root / name
        path.mkdir(parents=True)
        subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], check=True, capture_output=True)
        self._mounts.append(path)
        return path

    def cleanup(self) -> None:
        for mount in self._mounts:
            subprocess.run(["umount", "-l", str(mount)], check=False, capture_output=True)
        for process in self._processes:
            if process.poll() is None:
                process.kill()
            process.wait()
            if process.stderr:
                process.stderr.close()


def wait_until(condition: Callable[[], bool], *, process: subprocess.Popen | None = None, timeout: float = 300.0) -> None:
    """Return once ``condition()`` holds, looking every 20 ms: an event to wait for, never a fixed
    time. Fails if ``process`` ends first, or after ``timeout`` s (a bound for a broken test on a
    very busy machine, not a measure of anything)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if process is not None and process.poll() is not None:
            raise AssertionError(f"the process ended (exit code {process.returncode}) before the awaited event")
        if time.monotonic() > deadline:
            raise AssertionError(f"the awaited event did not happen within {timeout:g} s")
        time.sleep(0.02)


Check = Callable[[Workspace, dict[str, int], str], None]


def nothing_written(w: Workspace, before: dict[str, int], output: str) -> None:
    assert w.files() == before, sorted(set(w.files().items()) ^ set(before.items()))


@dataclass(frozen=True)
class Case:
    """One fault and what the workbench does about it.

    Parameters
    ----------
    area
        The section of the page.
    what
        What is wrong, as the page says it.
    command
        The command line, run in the workspace (the first word is ``cosim``).
    exit
        The exit code.
    message
        A part of what the command prints (stderr, or stdout for a success).
    kept
        What is on disk afterwards, as the page says it.
    build
        Writes the inputs into the workspace (and starts what must run beside the command).
    check
        Asserts ``kept``: called with the workspace, its files before the command and the
        command's output. Default: nothing written (what :data:`NOTHING` says).
    skip
        Why the case cannot be run here, or None.
    stdout
        Where the command's standard output goes, when that is the fault: ``"closed"`` (a pipe
        whose reader has gone, as with ``| true``) or a file such as ``/dev/full``; the command
        then runs in a process of its own. None: captured as usual.
    """

    area: str
    what: str
    command: str
    exit: int
    message: str
    kept: str
    build: Callable[[Workspace], object]
    check: Check = nothing_written
    skip: Callable[[], str | None] = lambda: None
    stdout: str | None = None

    def __post_init__(self) -> None:
        assert self.command.startswith("cosim "), self.command

    @property
    def id(self) -> str:
        return f"{self.area}: {self.what}"

    @property
    def shown(self) -> str:
        """The command line as the page shows it, with where its output goes."""
        if self.stdout is None:
            return self.command
        return f"{self.command} | true" if self.stdout == "closed" else f"{self.command} > {self.stdout}"

    def run(self, root: Path, line: str) -> tuple[int, str]:
        """Run the command ``line`` in a process of its own with :attr:`stdout`: its exit code and stderr."""
        import shlex

        command = [sys.executable, "-m", "cosim.cli", *shlex.split(line)[1:]]
        if self.stdout == "closed":
            reader, writer = os.pipe()
            os.close(reader)
            try:
                done = subprocess.run(command, cwd=root, stdout=writer, stderr=subprocess.PIPE, text=True, timeout=600)
            finally:
                os.close(writer)
        else:
            assert self.stdout is not None
            with open(self.stdout, "w") as target:
                done = subprocess.run(command, cwd=root, stdout=target, stderr=subprocess.PIPE, text=True, timeout=600)
        return done.returncode, done.stderr


INTRO = """# Reliability: bad input and faults

What the workbench does with bad input and with faults, case by case: the exit code, the message
(a part of it) and what is on disk afterwards. The exit codes ([command line](cli.md#exit-codes)): 0 success; 2 bad input or a
refused file, with nothing run and nothing written; 1 a run that started and could not complete,
its rows kept as `<name>.incomplete.csv` with the reason in `<name>.incomplete.json` (in a batch,
the other runs go on and the summary says why).

This page is generated from the cases in `tests/fault_cases.py` (`.venv/bin/python
tests/fault_cases.py` rewrites it), and `tests/test_reliability.py` runs every case, injecting the
fault into a fresh directory, and checks the exit code, the message and the files, and that this
page is the rendering of the cases. A case is one entry there.
"""


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render(cases: list[Case]) -> str:
    """``docs/reliability.md``: the introduction, then one table per area, cases in order."""
    parts = [INTRO]
    areas = list(dict.fromkeys(case.area for case in cases))
    for area in areas:
        parts.append(f"\n## {area}\n\n| case | command | exit | message | kept on disk |\n| --- | --- | --- | --- | --- |\n")
        for case in (c for c in cases if c.area == area):
            row = [case.what, f"`{case.shown}`", str(case.exit), f"`{case.message}`", case.kept]
            parts.append("| " + " | ".join(_cell(c) for c in row) + " |\n")
    return "".join(parts)
