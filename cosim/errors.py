"""The package's exception hierarchy and the exit codes of the ``cosim`` command.

Every error the workbench raises on purpose derives from :class:`CosimError`, and each also
derives from the standard exception that describes it (``ValueError`` for bad input,
``RuntimeError`` for failures while running), so callers can catch either. Each class carries
the exit code the command line ends with (``docs/cli.md``): :class:`InputError` and its
subclasses mean nothing ran (2); every other :class:`CosimError` means a run started and could not
complete (1).
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2


class CosimError(Exception):
    """Base class of all errors raised by the workbench."""

    exit_code = EXIT_RUN_FAILED


class InputError(CosimError, ValueError):
    """Bad input, refused before anything runs: a scenario or batch file, an FMU file, a
    command-line option, a coefficient file.

    Parameters
    ----------
    problems
        One line per problem, each naming the file, the dotted key (or option) and what was
        expected.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, problems: list[str] | str) -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


class SynthesisError(InputError):
    """A controller or observer cannot be designed from the given matrices."""


class ResultError(InputError):
    """A result file (CSV or metadata JSON) is missing, malformed or inconsistent."""


class FMUError(CosimError, RuntimeError):
    """An FMI call returned fmi2Error, fmi2Fatal or fmi2Discard."""


class BuildError(CosimError, RuntimeError):
    """An FMU could not be built from its sources."""


class SimulationError(CosimError, RuntimeError):
    """A run stopped early: a component failed or the closed loop diverged."""


class OutputError(CosimError, OSError):
    """A result file could not be written while a run went (a full disk, a directory removed)."""


class Stopped(KeyboardInterrupt):
    """The command was asked to stop by a signal other than Ctrl-C (SIGTERM, SIGHUP).

    A :class:`KeyboardInterrupt`, so that every place that stops cleanly on Ctrl-C (a run keeps its
    rows, a batch its finished runs, temporary files go) does the same; the command then exits
    with the shell's code for the signal, 128 + ``signum``.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
        self.exit_code = 128 + signum
