"""Command-line values: ``NAME=VALUE`` lists and positive numbers, checked like file input.

A bad value is an :class:`~cosim.errors.InputError` naming the option (exit code 2); argparse
types wrap the same checks so that argparse reports them in its usage line.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from typing import Any

from cosim.errors import InputError
from cosim.numbers import positive_integer, positive_number

__all__ = [
    "VERBOSE_HELP",
    "add_command",
    "output_path_type",
    "parse_assignments",
    "positive_float_type",
    "positive_int_type",
    "timeout_type",
]

VERBOSE_HELP = "show FMU log messages and progress details (log level INFO)"


def parse_assignments(items: Sequence[str] | None, option: str, *, kind: str = "number") -> dict[str, Any]:
    """``["name=value", ...]`` into a dict; ``kind`` is ``"number"``, ``"value"`` (number or
    true/false) or ``"name"`` (a non-empty string).

    Raises
    ------
    InputError
        Naming the option and the item, with what was expected.
    """
    result: dict[str, Any] = {}
    problems = []
    for item in items or ():
        name, sep, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not sep or not name or not text:
            problems.append(f"{option}: expected NAME=VALUE but found {item!r}")
            continue
        if name in result:
            problems.append(f"{option}: {name} given twice")
            continue
        if kind == "name":
            result[name] = text
            continue
        if kind == "value" and text.lower() in ("true", "false"):
            result[name] = text.lower() == "true"
            continue
        try:
            value: Any = int(text) if kind == "value" and text.lstrip("+-").isdigit() else float(text)
        except ValueError:
            problems.append(f"{option}: expected a number in {item!r} but found {text!r}")
            continue
        if isinstance(value, float) and not math.isfinite(value):
            problems.append(f"{option}: expected a finite number in {item!r} but found {text!r}")
            continue
        result[name] = value
    if problems:
        raise InputError(problems)
    return result


def output_path(value: str, name: str) -> str:
    """A path to write to, as given: not empty (``-o ''`` names no file, and would otherwise be
    taken for no option at all), else an InputError naming ``name``."""
    if not value.strip():
        raise InputError(f"{name}: expected a file or directory path but found {value!r}")
    return value


def _argparse_type(check: Any) -> Any:
    def convert(text: str) -> Any:
        try:
            return check(text, "value")
        except InputError as error:
            raise argparse.ArgumentTypeError(str(error).removeprefix("value: ")) from None

    return convert


def _time_limit(value: Any, name: str) -> float:
    from cosim.sim.time_limits import timeout_problem

    problem = timeout_problem(value, name)
    if problem:
        raise InputError(problem)
    return float(value)


#: argparse ``type=`` for a finite number > 0.
positive_float_type = _argparse_type(positive_number)
#: argparse ``type=`` for a whole number >= 1.
positive_int_type = _argparse_type(positive_integer)
#: argparse ``type=`` for an output path (``-o``): not empty.
output_path_type = _argparse_type(output_path)
#: argparse ``type=`` for a run's time limit (``--timeout``): seconds in [1 ms, 1e9 s], so that
#: it neither fires before anything can be measured nor overflows the timer.
timeout_type = _argparse_type(_time_limit)


def add_command(commands: Any, name: str, handler: Callable[[argparse.Namespace], int], *, summary: str) -> Any:
    """Add subcommand ``name``, run by ``handler``: ``summary`` in ``cosim --help``, the handler's
    docstring as the description of its own ``--help`` (so every command has one), and ``-v``.

    Returns the subcommand's parser, for its arguments.
    """
    if not handler.__doc__:
        raise TypeError(f"{handler.__name__}: a command handler's docstring is its --help description")
    parser = commands.add_parser(name, help=summary, description=" ".join(handler.__doc__.split()))
    parser.set_defaults(handler=handler)
    # Also after the command (cosim run -v x.yaml); SUPPRESS leaves cosim -v run's value alone.
    parser.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS, help=VERBOSE_HELP)
    return parser
