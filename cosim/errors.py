"""The package's exception hierarchy.

Every error the workbench raises on purpose derives from :class:`CosimError`, and each also
derives from the standard exception that describes it (``ValueError`` for bad input,
``RuntimeError`` for failures while running), so callers can catch either.
"""

from __future__ import annotations


class CosimError(Exception):
    """Base class of all errors raised by the workbench."""


class ScenarioError(CosimError, ValueError):
    """A scenario or batch file is invalid.

    Parameters
    ----------
    problems
        One line per problem, each naming the file, the dotted key and what was expected.
    """

    def __init__(self, problems: list[str] | str) -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


class SynthesisError(CosimError, ValueError):
    """A controller or observer cannot be designed from the given matrices."""


class FMUError(CosimError, RuntimeError):
    """An FMI call returned fmi2Error, fmi2Fatal or fmi2Discard, or an FMU cannot be used."""


class BuildError(CosimError, RuntimeError):
    """An FMU could not be built from its sources."""


class SimulationError(CosimError, RuntimeError):
    """A run stopped early: a component failed or the closed loop diverged."""


class ResultError(CosimError, ValueError):
    """A result file (CSV or metadata JSON) is missing, malformed or inconsistent."""
