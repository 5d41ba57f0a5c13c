"""The ``cosim`` command (``docs/cli.md``).

Every failure the user can cause ends in one clear message on stderr and a non-zero exit
code, never a traceback: 2 for bad input (:class:`~cosim.errors.InputError`: a scenario, a
result file, an FMU file, an option), 1 for a run that could not complete (its rows are still
written, marked incomplete). The commands live in one module per group, each registering its
own subcommands.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence

from cosim import __version__
from cosim.cli import batch, export, fmus, post, scenarios
from cosim.cli.arguments import VERBOSE_HELP
from cosim.errors import EXIT_BAD_INPUT, EXIT_OK, EXIT_RUN_FAILED, CosimError

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_RUN_FAILED", "build_parser", "main"]

#: Exit code of an interrupted command (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130

# The command groups, in the order their commands appear in ``cosim --help``.
COMMAND_GROUPS = (scenarios, batch, fmus, export, post)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description="FMI 2.0 co-simulation of AUV depth control under waves")
    parser.add_argument("--version", action="version", version=f"cosim {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help=VERBOSE_HELP)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in COMMAND_GROUPS:
        group.register(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    if not args.verbose:
        logging.getLogger("cosim.fmu.slave").setLevel(logging.CRITICAL)  # FMU errors reach the user in the message
    try:
        return int(args.handler(args))
    except CosimError as error:
        print(f"error: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader went away (cosim ... | head): stop quietly, and keep Python from
        # complaining again when it flushes stdout at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
