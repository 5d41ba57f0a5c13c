"""The codes the compiled loop (``engine.c``) and Python share, written once.

Component kinds of the loop's plan, the phases of a progress record (the FMI call the compiled
loop is in, or what the Python side is doing), the states a call of the loop ends in, and the
status that stands for an FMU's request to end the simulation. ``engine.c`` declares the same
numbers in its enums and reports them through ``cosim_engine_codes()``; :func:`check_against`
compares the two tables when the library loads, so a change on one side only is a build error,
not a misread progress record.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["TERMINATE_REQUESTED", "Kind", "Phase", "RunState", "check_against", "table"]


class Kind(IntEnum):
    """What a component of the compiled loop is."""

    FMI2 = 0
    FMI3 = 1
    OUTPUT_BLOCK = 2  # y = M u + offset, saturated: evaluated when read
    STATE_BLOCK = 3  # x[k+1] = M [x[k]; u[k]]: its outputs are its state
    DEPTH_LAW = 4  # the designed controllers' law (depth_law.h): evaluated when read
    SCHEDULE = 5  # a depth schedule: its outputs are a function of time


class Phase(IntEnum):
    """Where a run is, in its progress record: the compiled loop's FMU calls, then what the
    master does in Python around them."""

    GET = 0
    SET = 1
    STEP = 2
    SETUP = 3
    TERMINATE = 4
    LOOP = -1  # the Python loop, which does not say which call

    @property
    def word(self) -> str:
        """The phase in messages: ``get``, ``set``, ``step``, ``setup``, ``terminate``, ``loop``."""
        return self.name.lower()


class RunState(IntEnum):
    """How one call of the compiled loop ended."""

    DONE = 0
    BUFFER_FULL = 1
    FAILED = 2
    DIVERGED = 3
    PAUSED = 4


#: The status a step reports when the FMU asked to end the simulation (FMI 3.0 terminateSimulation).
TERMINATE_REQUESTED = 9

#: The groups of the table, as ``engine.c`` names them.
_GROUPS = {"kind": Kind, "phase": Phase, "run": RunState}


def table() -> dict[str, int]:
    """Every code by its name in the shared table: ``kind.FMI2``, ``phase.STEP``, ``run.DONE``, ..."""
    codes = {f"{group}.{member.name}": int(member) for group, enum in _GROUPS.items() for member in enum}
    codes["status.TERMINATE_REQUESTED"] = TERMINATE_REQUESTED
    return codes


def check_against(reported: str) -> list[str]:
    """The disagreements between this table and the library's (``"name=value name=value ..."``);
    every name the library reports must be here with the same value."""
    ours = table()
    problems = []
    for entry in reported.split():
        name, _, value = entry.partition("=")
        if name not in ours:
            problems.append(f"{name} is not in cosim/native/codes.py")
        elif int(value) != ours[name]:
            problems.append(f"{name} is {value} in engine.c but {ours[name]} in cosim/native/codes.py")
    return problems
