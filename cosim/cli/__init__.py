"""The ``cosim`` command (``docs/cli.md``).

Every failure the user can cause ends in one clear message on stderr and a non-zero exit
code, never a traceback: 2 for bad input (:class:`~cosim.errors.InputError`: a scenario, a
result file, an FMU file, an option), 1 for a run that could not complete (its rows are still
written, marked incomplete). The commands live in one module per group, each registering its
own subcommands.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from cosim import __version__
from cosim.cli import batch, export, fmus, plants, post, scenarios
from cosim.cli.arguments import VERBOSE_HELP
from cosim.cli.console import ForgivingOutput
from cosim.errors import EXIT_BAD_INPUT, EXIT_OK, EXIT_RUN_FAILED, CosimError, Stopped

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_RUN_FAILED", "build_parser", "main"]

#: Exit code of an interrupted command (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130

# The command groups, in the order their commands appear in ``cosim --help``.
COMMAND_GROUPS = (scenarios, batch, fmus, plants, export, post)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description="FMI 2.0 co-simulation of AUV depth control under waves")
    parser.add_argument("--version", action="version", version=f"cosim {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help=VERBOSE_HELP)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in COMMAND_GROUPS:
        group.register(commands)
    return parser


def _raise_stopped(signum: int, frame: object) -> None:
    raise Stopped(signum)


@contextlib.contextmanager
def _command_environment() -> Iterator[ForgivingOutput]:
    """While a command runs: stdout that cannot end it, and SIGTERM and SIGHUP stopping it as
    Ctrl-C does (runs keep their rows, temporary files go); both put back afterwards."""
    output = ForgivingOutput(sys.stdout)
    previous_stdout, sys.stdout = sys.stdout, output
    handlers = {}
    if threading.current_thread() is threading.main_thread():
        handlers = {signum: signal.signal(signum, _raise_stopped) for signum in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield output
    finally:
        output.flush()
        sys.stdout = previous_stdout
        for signum, handler in handlers.items():
            signal.signal(signum, handler)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    if not args.verbose:
        logging.getLogger("cosim.fmu.slave").setLevel(logging.CRITICAL)  # FMU errors reach the user in the message
    with _command_environment() as output:
        try:
            code = int(args.handler(args))
        except CosimError as error:
            print(f"error: {error}", file=sys.stderr)
            code = error.exit_code
        except KeyboardInterrupt as stop:
            print("stopped" if isinstance(stop, Stopped) else "interrupted", file=sys.stderr)
            code = stop.exit_code if isinstance(stop, Stopped) else EXIT_INTERRUPTED
    if output.worth_telling:
        assert output.lost is not None
        print(
            f"warning: standard output could not be written ({output.lost.strerror or output.lost}); the results are in their files",
            file=sys.stderr,
        )
    return code
