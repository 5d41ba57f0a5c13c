"""The batch file's own keys: its schema and the checks between them (``docs/batches.md``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np

from cosim.batch.expansion import MAX_RUNS, run_count
from cosim.batch.keys import format_key, kind_of, parse_key, scenario_key_problem
from cosim.errors import InputError
from cosim.numbers import is_number
from cosim.scenario.schema import describe_errors, dotted, nul_problems
from cosim.sim.time_limits import timeout_problem

__all__ = ["BATCH_SCHEMA", "DISTRIBUTIONS", "read_batch"]

NUMBER = {"type": "number"}

PAIR = {"type": "array", "items": NUMBER, "minItems": 2, "maxItems": 2}

NUMBER_OR_LIST = {"anyOf": [NUMBER, {"type": "array", "items": NUMBER, "minItems": 1}]}

CASE_NAME = r"^[A-Za-z0-9][A-Za-z0-9._+=-]*$"

DISTRIBUTIONS = ("uniform", "normal", "integers", "choice", "phase")

DISTRIBUTION = {
    "type": "object",
    "additionalProperties": False,
    "minProperties": 1,
    "maxProperties": 1,
    "properties": {
        "uniform": PAIR,
        "normal": PAIR,
        "integers": {"type": "array", "items": {"type": "integer"}, "minItems": 2, "maxItems": 2},
        "choice": {"type": "array", "minItems": 1},
        "phase": {
            "type": "object",
            "additionalProperties": False,
            "required": ["omega"],
            "properties": {"amplitude": NUMBER_OR_LIST, "omega": NUMBER_OR_LIST},
        },
    },
}

VALUE_LISTS = {"type": "object", "minProperties": 1, "additionalProperties": {"type": "array", "minItems": 1}}

BATCH_SCHEMA: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "required": ["base", "output"],
    "properties": {
        "description": {"type": "string"},
        "base": {"type": "string", "minLength": 1},
        "timeout": NUMBER,  # its range: _semantic_problems (the schema lets NaN through)
        "set": {"type": "object"},
        "cases": {
            "type": "object",
            "minProperties": 1,
            "propertyNames": {"pattern": CASE_NAME},
            "additionalProperties": {"type": "object"},
        },
        "sweep": VALUE_LISTS,
        "zip": VALUE_LISTS,
        "monte_carlo": {
            "type": "object",
            "additionalProperties": False,
            "required": ["runs", "seed", "draw"],
            "properties": {
                "runs": {"type": "integer", "minimum": 1},
                "seed": {"type": "integer", "minimum": 0},
                "draw": {"type": "object", "minProperties": 1, "additionalProperties": DISTRIBUTION},
            },
        },
        "output": {
            "type": "object",
            "additionalProperties": False,
            "required": ["dir"],
            "properties": {"dir": {"type": "string", "minLength": 1}},
        },
    },
}


# A chain of (validator, where) -> message cases, like the scenario schema's own special cases:
# each file's wording for its particular keys, both handed to the one describe_errors.
def _batch_special(error: jsonschema.ValidationError, path: list[Any]) -> list[str] | None:
    """The batch file's own wording, where the general one of :func:`describe_errors` is vague."""
    where = dotted(path)
    instance: Any = error.instance
    if error.validator == "type" and error.validator_value == "array":
        return [f"{where}: expected a list of values but found {error.instance!r}"]
    if error.validator in ("minItems", "maxItems") and path[-1:] and path[-1] in ("uniform", "normal", "integers"):
        return [f"{where}: expected [a, b] but found {error.instance!r}"]
    if error.validator == "maxProperties" and "draw" in path:
        return [f"{where}: expected one distribution ({', '.join(DISTRIBUTIONS)}), found {', '.join(map(str, instance))}"]
    if error.validator == "pattern" and path[:1] == ["cases"]:
        return [f"cases: case name {error.instance!r} must match {CASE_NAME} (letters, digits, . _ + = -)"]
    if error.validator == "anyOf":
        return [f"{where}: expected a number or a list of numbers but found {error.instance!r}"]
    return None


def _schema_problems(data: Any) -> list[str]:
    if not isinstance(data, dict):
        return [f"(top level): expected a mapping of batch keys (base, sweep, ...) but found {kind_of(data)}"]
    if "base" not in data and {"time", "plant"} & set(data):
        return [
            "(top level): this is a scenario file (it has time: and plant:), not a batch: run it with 'cosim run', check it with 'cosim validate'"
        ]
    return describe_errors(data, BATCH_SCHEMA, special=_batch_special)


def _factor_keys(data: Mapping[str, Any]) -> list[tuple[str, str]]:
    """(section, dotted key) of every key the batch sets, in application order."""
    keys = [("set", k) for k in data.get("set", {})]
    for name, case in data.get("cases", {}).items():
        keys += [(f"cases.{name}", k) for k in case]
    keys += [("sweep", k) for k in data.get("sweep", {})]
    keys += [("zip", k) for k in data.get("zip", {})]
    keys += [("monte_carlo.draw", k) for k in data.get("monte_carlo", {}).get("draw", {})]
    return keys


def _semantic_problems(data: Mapping[str, Any]) -> list[str]:
    problems: list[str] = []
    owner: dict[str, str] = {}
    for section, key in _factor_keys(data):
        try:
            path = parse_key(key)
        except ValueError as error:
            problems.append(f"{section}: {key}: {error}")
            continue
        problem = scenario_key_problem(path)
        if problem:
            problems.append(f"{section}: {key}: {problem}")
        canonical = format_key(path)
        group = "cases" if section.startswith("cases.") else section
        if canonical in owner and owner[canonical] != group:
            problems.append(f"{section}: {key}: also given under {owner[canonical]}; give each key in one place")
        owner.setdefault(canonical, group)
    lengths = {k: len(v) for k, v in data.get("zip", {}).items()}
    if len(set(lengths.values())) > 1:
        shown = ", ".join(f"{k} has {n}" for k, n in lengths.items())
        problems.append(f"zip: expected lists of equal length, found {shown}")
    else:  # counted before anything is expanded or drawn: a batch of 10^7 runs is refused at once
        count, factors = run_count(data)
        if count > MAX_RUNS:
            problems.append(
                f"the batch expands to {count:,} runs ({' x '.join(factors)}), more than the limit of {MAX_RUNS:,} runs "
                "per batch; split it into several batch files (each with its own output.dir)"
            )
    if "timeout" in data and (problem := timeout_problem(data["timeout"], "timeout")):
        problems.append(problem)
    for key, spec in data.get("monte_carlo", {}).get("draw", {}).items():
        ((kind, args),) = spec.items()
        where = f"monte_carlo.draw.{key}.{kind}"
        # Bounds, moments, amplitudes and frequencies (choice values are checked where they are set).
        if kind == "phase":
            numbers = [*np.atleast_1d(args.get("amplitude", 1.0)), *np.atleast_1d(args["omega"])]
        else:
            numbers = [] if kind == "choice" else list(args)
        if not all(is_number(v) for v in numbers):
            problems.append(f"{where}: expected finite numbers but found {args}")
        elif kind == "uniform" and not np.isfinite(float(args[1]) - float(args[0])):
            problems.append(f"{where}: expected high - low within the float range (about 1.8e308) but found {args}")
        elif kind == "uniform" and args[0] > args[1]:
            problems.append(f"{where}: expected low <= high but found {args}")
        elif kind == "normal" and args[1] < 0:
            problems.append(f"{where}: expected [mean, std] with std >= 0 but found {args}")
        elif kind == "integers" and args[0] >= args[1]:
            problems.append(f"{where}: expected [low, high] with low < high (high excluded) but found {args}")
        elif kind == "phase":
            omega, amplitude = np.atleast_1d(args["omega"]), np.atleast_1d(args.get("amplitude", 1.0))
            if amplitude.size not in (1, omega.size):
                problems.append(f"{where}.amplitude: expected 1 or {omega.size} values (one per omega) but found {amplitude.size}")
    return problems


def read_batch(path: Path | str) -> dict[str, Any]:
    """Read and check a batch file's own keys; raise one InputError naming every problem."""
    from cosim.yaml_files import read_yaml

    path = Path(path)
    data = read_yaml(path)
    # Text with a NUL character first: the paths among it (base, output.dir, an FMU) cannot even
    # be looked at, and a name with one would be made into a file name.
    problems = nul_problems(data, []) or _schema_problems(data)
    if not problems:
        problems = _semantic_problems(data)
    if problems:
        raise InputError([f"{path}: {p}" for p in problems])
    return data
