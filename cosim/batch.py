"""Batch files: expansion into runs, run ids, the summary table, and the resumable run loop.

A batch YAML names a base scenario and how to vary it (SPEC section 4)::

    base: ../paper/paper-case1-odrc.yaml     # relative to the batch file
    description: alpha sweep, LQR vs ODRC     # optional
    set: {time.stop: 10.0}                    # applied to every run
    cases:                                    # named variants, each a mapping of dotted keys
      calm: {disturbance.xi0: [0.5, 0]}
      rough: {disturbance.xi0: [2, 0]}
    sweep:                                    # cartesian product, last key varies fastest
      controller.type: [lqr, odrc]
      controller.alpha: [0.3, 0.6]
    zip:                                      # lists of equal length, taken together
      controller.Q[3][3]: [1, 10, 100]
      controller.R[0][0]: [1, 0.1, 0.01]
    monte_carlo:                              # N draws from a batch seed
      runs: 50
      seed: 2015
      draw:
        disturbance.xi0: {phase: {amplitude: 1.0, omega: 1.0}}   # wave phase uniform on [0, 2 pi)
        disturbance.spectrum.seed: {integers: [0, 1000000]}      # or: uniform, normal, choice
    output: {dir: ../../results/batch/alpha-sweep}  # summary.csv, one CSV + JSON per run

The runs are the product cases x sweep x zip x Monte Carlo draws, in that nesting order (the
Monte Carlo index varies fastest). A factor that is absent counts once. Overrides apply in the
order set, case, sweep, zip, draw, so a sweep of ``controller.Q[3][3]`` refines a case's Q.

Dotted keys are scenario keys joined by ``.``, with ``[i]`` (from 0) indexing into lists:
``controller.alpha``, ``disturbance.xi0[1]``, ``controller.Q[3][3]``. Under
``plant.parameters`` and ``plant.map`` the rest of the key is one FMU variable name
(``plant.parameters.A[2,1]``); a name containing a dot is written in double quotes
(``plant.parameters."body.mass"``). A key the base leaves to a default (``controller.Q``) is
filled from the default first, so its entries can be swept. Values that are paths (keys ending in
``fmu`` or ``coefficients``) are relative to the batch file.

Monte Carlo draws are common random numbers: draw i of a key depends only on (seed, key, i), so
every case and sweep point meets the same waves (paired comparisons), adding a key leaves the
other keys' draws unchanged, and raising ``runs`` keeps the draws already made. Distributions:
``uniform: [low, high]``, ``normal: [mean, std]``, ``integers: [low, high]`` (high exclusive),
``choice: [v1, v2, ...]`` and ``phase: {amplitude: L, omega: w}``, which gives the exosystem
state of a wave component with a uniform random phase eps, xi0 = [L cos eps, L w sin eps] (paper
eq. 3-4: v = L cos(-w t + eps) with G = [[0, 1], [-w^2, 0]]); lists of L and w give several
components, concatenated.

A run whose ``controller.type`` the batch sets to ``lqr`` or ``none`` drops the base's
``controller.observer``: those types use no observer and the scenario schema refuses one, and
the contract's own example sweeps ``controller.type: [lqr, odrc]`` over an ODRC base.

Every expanded scenario is validated and prepared (controller designed, FMUs located) before
anything runs; all problems of all runs are reported at once, each naming the batch file, the
run and the dotted key. Each run has a stable id, a hash of its resolved scenario without output
paths and of its FMU files' content, so re-running a batch skips the runs whose CSV and JSON are
complete with the same id and redoes the others.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import os
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pandas as pd

from cosim.errors import CosimError, ScenarioError
from cosim.metrics import HEADLINE_METRICS

__all__ = [
    "BATCH_SCHEMA",
    "Batch",
    "BatchOutcome",
    "Run",
    "RunSpec",
    "SUMMARY_FIXED",
    "draw_samples",
    "expand",
    "load_batch",
    "parse_key",
    "read_batch",
    "run_batch",
    "summary_frame",
]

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

#: Columns every summary row starts with (the contract of cosim.report).
SUMMARY_FIXED: tuple[str, ...] = ("run_id", "name", "status", "error", "wall_time_s", "csv")
#: Summary column holding the Monte Carlo draw index (dotted, so reports treat it as a parameter).
SAMPLE_COLUMN = "monte_carlo.sample"
#: Mappings keyed by FMU variable names, whose keys may contain brackets and commas.
LITERAL_PARENTS = {("plant", "parameters"), ("plant", "map")}
#: A run name longer than this is shortened and made unique by a hash.
MAX_NAME = 150
RUN_ID_LENGTH = 16


# ------------------------------------------------------------------------------- dotted keys

KeyPath = list[str | int]
_NAME = re.compile(r'"([^"]+)"|([^.\[\]"]+)')
_INDEX = re.compile(r"\[(\d+)\]")


def parse_key(key: str) -> KeyPath:
    """Split a dotted key into names and list indices.

    ``controller.Q[3][3]`` gives ``['controller', 'Q', 3, 3]``; under ``plant.parameters`` and
    ``plant.map`` the rest is one name (``plant.parameters.A[2,1]`` gives
    ``['plant', 'parameters', 'A[2,1]']``); ``"..."`` quotes a name containing dots.

    Raises
    ------
    ValueError
        If the key is empty or malformed, with what was expected.
    """
    parts: KeyPath = []
    position = 0
    while True:
        if tuple(parts) in LITERAL_PARENTS and position < len(key) and key[position] != '"':
            parts.append(key[position:])
            return parts
        match = _NAME.match(key, position)
        if not match:
            raise ValueError(
                f"not a dotted key: expected names separated by '.', each optionally followed by [index], "
                f"e.g. controller.Q[3][3], at character {position + 1} of {key!r}"
            )
        parts.append(match.group(1) if match.group(1) is not None else match.group(2))
        position = match.end()
        while (index := _INDEX.match(key, position)) is not None:
            parts.append(int(index.group(1)))
            position = index.end()
        if position == len(key):
            return parts
        if key[position] != ".":
            raise ValueError(
                f"not a dotted key: expected '.' or [index] after {format_key(parts)!r} in {key!r}"
            )
        position += 1


def format_key(path: Sequence[str | int]) -> str:
    """The dotted form of a parsed key (inverse of :func:`parse_key`)."""
    text = ""
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            name = f'"{part}"' if "." in part else part
            text += ("." if text else "") + name
    return text


def _scenario_key_problem(path: KeyPath) -> str | None:
    """Whether a parsed key names a scenario key, judged against the scenario schema."""
    from cosim.scenario import SCHEMA

    schema: Mapping[str, Any] = SCHEMA
    for depth, part in enumerate(path):
        if not isinstance(schema, Mapping) or "anyOf" in schema or "oneOf" in schema:
            return None  # the schema branches here; per-run validation judges the value
        kinds = schema.get("type")
        kinds = [kinds] if isinstance(kinds, str) else list(kinds or [])
        here = format_key(path[:depth]) or "(top level)"
        if isinstance(part, int):
            if kinds and "array" not in kinds:
                return f"{here} is not a list (expected {' or '.join(kinds)}), so [{part}] cannot index it"
            schema = schema.get("items", {})
            continue
        if kinds and "object" not in kinds:
            return f"{here} is not a mapping (expected {' or '.join(kinds)}), so it has no key {part!r}"
        properties = schema.get("properties", {})
        if part in properties:
            schema = properties[part]
        elif schema.get("additionalProperties") is False:
            known = list(properties)
            hint = difflib.get_close_matches(part, known, n=1)
            prefix = format_key(path[:depth])
            suggestion = f" (did you mean {format_key([*path[:depth], hint[0]])!r}?)" if hint else ""
            return f"unknown scenario key {part!r}{' under ' + prefix if prefix else ''}{suggestion}; expected one of {', '.join(known)}"
        else:
            return None  # a free-form mapping (FMU parameters, a spectrum)
    return None


class _KeyError(Exception):
    """A dotted key that cannot be applied to a scenario (message names the key)."""


def _set_path(data: dict[str, Any], defaults: Any, path: KeyPath, value: Any, key: str) -> None:
    """Set ``data`` at ``path``, filling missing intermediate keys from ``defaults`` or {}."""
    node: Any = data
    default: Any = defaults
    for depth, part in enumerate(path):
        last = depth == len(path) - 1
        where = format_key(path[:depth]) or "the scenario"
        if isinstance(part, int):
            if not isinstance(node, list):
                raise _KeyError(f"{key}: {where} is {_kind(node)}, not a list, so [{part}] cannot index it")
            if part >= len(node):
                raise _KeyError(f"{key}: index [{part}] out of range: {where} has {len(node)} entr{'y' if len(node) == 1 else 'ies'}")
        else:
            if not isinstance(node, dict):
                raise _KeyError(f"{key}: {where} is {_kind(node)}, not a mapping, so it has no key {part!r}")
        if last:
            node[part] = copy.deepcopy(value)
            return
        child_default = _child(default, part)
        if isinstance(part, str) and node.get(part) is None:
            if isinstance(child_default, (dict, list)):
                node[part] = copy.deepcopy(child_default)
            elif isinstance(path[depth + 1], str):
                node[part] = {}
            else:
                raise _KeyError(f"{key}: the base scenario has no list at {format_key(path[:depth + 1])} to index")
        node, default = node[part], child_default


def _child(node: Any, part: str | int) -> Any:
    if isinstance(part, int):
        return node[part] if isinstance(node, list) and part < len(node) else None
    return node.get(part) if isinstance(node, dict) else None


def _get_path(data: Any, path: KeyPath) -> Any:
    for part in path:
        data = _child(data, part)
        if data is None:
            return None
    return data


def _kind(value: Any) -> str:
    names = {dict: "a mapping", list: "a list", str: "a string", bool: "true/false", type(None): "null"}
    return names.get(type(value), "a number")


# ---------------------------------------------------------------------------- batch file


def _describe(error: jsonschema.ValidationError) -> list[str]:
    """One schema error of a batch file as 'key: expected ..., found ...'."""
    path = list(error.absolute_path)
    where = ".".join(str(p) if isinstance(p, str) else f"[{p}]" for p in path).replace(".[", "[") or "(top level)"
    if error.validator == "additionalProperties":
        known = list(error.schema.get("properties", {}))
        lines = []
        for key in sorted(set(error.instance) - set(known)):
            hint = difflib.get_close_matches(key, known, n=1)
            suggestion = f" (did you mean {hint[0]!r}?)" if hint else ""
            lines.append(f"{where + '.' if path else ''}{key}: unknown key{suggestion}; expected one of {', '.join(known)}")
        return lines
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        return [f"{where + '.' if path else ''}{missing}: required key is missing"]
    if error.validator == "type":
        expected = {"object": "a mapping", "array": "a list of values", "string": "a string",
                    "integer": "an integer", "number": "a number"}
        kinds = error.validator_value if isinstance(error.validator_value, list) else [error.validator_value]
        return [f"{where}: expected {' or '.join(expected.get(k, k) for k in kinds)} but found {error.instance!r}"]
    if error.validator in ("minItems", "maxItems") and path[-1:] and path[-1] in ("uniform", "normal", "integers"):
        return [f"{where}: expected [a, b] but found {error.instance!r}"]
    if error.validator in ("minItems", "minProperties"):
        plural = "y" if error.validator_value == 1 else "ies"
        return [f"{where}: expected at least {error.validator_value} entr{plural}, found {len(error.instance)}"]
    if error.validator in ("maxProperties",) and "draw" in path:
        return [f"{where}: expected one distribution ({', '.join(DISTRIBUTIONS)}), found {', '.join(error.instance)}"]
    if error.validator == "pattern" and path[:1] == ["cases"]:
        return [f"cases: case name {error.instance!r} must match {CASE_NAME} (letters, digits, . _ + = -)"]
    if error.validator == "anyOf":
        return [f"{where}: expected a number or a list of numbers but found {error.instance!r}"]
    return [f"{where}: {error.message}"]


def _schema_problems(data: Any) -> list[str]:
    if not isinstance(data, dict):
        return [f"(top level): expected a mapping of batch keys (base, sweep, ...) but found {_kind(data)}"]
    validator = jsonschema.Draft202012Validator(BATCH_SCHEMA)
    errors = sorted(validator.iter_errors(data), key=lambda e: [str(p) for p in e.absolute_path])
    return [line for error in errors for line in _describe(error)]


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
        problem = _scenario_key_problem(path)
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
    for key, spec in data.get("monte_carlo", {}).get("draw", {}).items():
        (kind, args), = spec.items()
        where = f"monte_carlo.draw.{key}.{kind}"
        if kind == "uniform" and args[0] > args[1]:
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
    """Read and check a batch file's own keys; raise one ScenarioError naming every problem."""
    from cosim.scenario import read_yaml

    path = Path(path)
    data = read_yaml(path)
    problems = _schema_problems(data)
    if not problems:
        problems = _semantic_problems(data)
    if problems:
        raise ScenarioError([f"{path}: {p}" for p in problems])
    return data


# ----------------------------------------------------------------------------- Monte Carlo


def _key_words(key: str) -> list[int]:
    # A process-independent hash (Python's hash() is salted per process).
    digest = hashlib.sha256(key.encode()).digest()
    return [int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4)]


def _draw(spec: Mapping[str, Any], rng: np.random.Generator) -> Any:
    (kind, args), = spec.items()
    if kind == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if kind == "normal":
        return float(rng.normal(args[0], args[1]))
    if kind == "integers":
        return int(rng.integers(args[0], args[1]))
    if kind == "choice":
        return copy.deepcopy(args[int(rng.integers(len(args)))])
    omega = np.atleast_1d(np.asarray(args["omega"], dtype=float))
    amplitude = np.broadcast_to(np.atleast_1d(np.asarray(args.get("amplitude", 1.0), dtype=float)), omega.shape)
    eps = rng.uniform(0.0, 2.0 * math.pi, size=omega.size)
    return [float(v) for L, w, e in zip(amplitude, omega, eps) for v in (L * math.cos(e), L * w * math.sin(e))]


def draw_samples(monte_carlo: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The Monte Carlo draws, one mapping of dotted key -> value per run.

    Draw i of a key comes from a generator seeded with (seed, hash of the key, i), so it
    depends on nothing else in the batch.
    """
    seed = int(monte_carlo["seed"])
    draws = monte_carlo["draw"]
    words = {key: _key_words(key) for key in draws}
    return [
        {key: _draw(spec, np.random.default_rng([seed, *words[key], i])) for key, spec in draws.items()}
        for i in range(int(monte_carlo["runs"]))
    ]


# ------------------------------------------------------------------------------- expansion


@dataclass
class RunSpec:
    """One expanded run before validation: its name and the overrides that make it.

    Parameters
    ----------
    index
        Position in the batch (0-based), the order of summary rows.
    name
        Base scenario name plus a readable suffix (case, swept values, Monte Carlo index).
    overrides
        (dotted key, value) in application order, including the batch's ``set``.
    parameters
        The varied dotted keys, for the summary columns (values are read from the resolved run).
    case
        The case name, if the batch has cases.
    sample
        The Monte Carlo draw index, if the batch has a Monte Carlo section.
    """

    index: int
    name: str
    overrides: list[tuple[str, Any]]
    parameters: list[str]
    case: str | None = None
    sample: int | None = None


def _is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, (str, int, float, bool))


def _format_value(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, str):
        return Path(value).stem if "/" in value else value
    return repr(value)


def _short_names(keys: Sequence[str]) -> dict[str, str]:
    """Last name of each key (with its indices), or the whole key where two would clash."""
    def short(key: str) -> str:
        path = parse_key(key)
        last = max(i for i, p in enumerate(path) if isinstance(p, str))
        return format_key(path[last:])

    shorts = {k: short(k) for k in keys}
    clashes = {s for s in shorts.values() if list(shorts.values()).count(s) > 1}
    return {k: (k if s in clashes else s) for k, s in shorts.items()}


_UNSAFE = re.compile(r"[^A-Za-z0-9._=+,@\[\]-]+")


def _safe(name: str) -> str:
    return _UNSAFE.sub("-", name).strip("-") or "run"


def parameter_keys(data: Mapping[str, Any]) -> list[str]:
    """The summary's parameter columns: sweep, zip, case and drawn keys, then the draw index."""
    keys = list(data.get("sweep", {})) + list(data.get("zip", {}))
    for case in data.get("cases", {}).values():
        keys += list(case)
    keys += list(data.get("monte_carlo", {}).get("draw", {}))
    if "monte_carlo" in data:
        keys.append(SAMPLE_COLUMN)
    return list(dict.fromkeys(keys))


def expand(data: Mapping[str, Any], *, base_name: str) -> list[RunSpec]:
    """Expand a checked batch mapping into runs: cases x sweep x zip x Monte Carlo draws.

    Nesting order is that of the loops, the Monte Carlo index innermost, the sweep's last key
    faster than its first (as ``itertools.product``). Pure: touches no file.
    """
    cases = list(data.get("cases", {}).items()) or [(None, {})]
    sweep = data.get("sweep", {})
    zipped = data.get("zip", {})
    zip_rows = range(len(next(iter(zipped.values())))) if zipped else [None]
    monte_carlo = data.get("monte_carlo")
    samples: list[dict[str, Any] | None] = draw_samples(monte_carlo) if monte_carlo else [None]
    width = len(str(len(samples) - 1))
    fixed = list(data.get("set", {}).items())
    parameters = parameter_keys(data)
    shorts = _short_names(list(sweep) + list(zipped))

    def label(key: str, values: Sequence[Any], i: int) -> str:
        value = values[i]
        return f"{shorts[key]}={_format_value(value)}" if _is_scalar(value) else f"{shorts[key]}@{i + 1}"

    runs: list[RunSpec] = []
    points = itertools.product(*(range(len(v)) for v in sweep.values()))
    for (case_name, case), point, row, (s, sample) in itertools.product(
        cases, list(points), zip_rows, enumerate(samples)
    ):
        overrides = list(fixed) + list(case.items())
        suffix = [case_name] if case_name else []
        for key, i in zip(sweep, point):
            overrides.append((key, sweep[key][i]))
            suffix.append(label(key, sweep[key], i))
        if row is not None:
            for key, values in zipped.items():
                overrides.append((key, values[row]))
                suffix.append(label(key, values, row))
        if sample is not None:
            overrides += list(sample.items())
            suffix.append(f"mc{s:0{width}d}")
        name = _safe("_".join([str(dict(overrides).get("name", base_name)), *suffix]))
        runs.append(RunSpec(len(runs), name, overrides, parameters, case_name, s if sample is not None else None))
    _unique_names(runs)
    return runs


def _unique_names(runs: list[RunSpec]) -> None:
    """Shorten over-long names and number repeated ones, so every run has its own files."""
    for run in runs:
        if len(run.name) > MAX_NAME:
            digest = hashlib.sha256(run.name.encode()).hexdigest()[:10]
            run.name = f"{run.name[:MAX_NAME - 11]}-{digest}"
    seen: dict[str, int] = {}
    for run in runs:
        seen[run.name] = seen.get(run.name, 0) + 1
    for run in runs:
        if seen[run.name] > 1:
            run.name = f"{run.name}-r{run.index}"


# ------------------------------------------------------------------------ validated runs


@dataclass
class Run:
    """A validated, prepared run of a batch.

    Parameters
    ----------
    spec
        What the batch file made of it.
    run_id
        Hash of the resolved scenario (without output paths) and of its FMU files' content.
    scenario
        The resolved scenario, as its metadata records it.
    prepared
        The designed closed loop, ready for an executor (``cosim.closed_loop.Prepared``).
    csv
        Where its CSV goes (complete runs; ``<stem>.incomplete.csv`` otherwise).
    """

    spec: RunSpec
    run_id: str
    scenario: dict[str, Any]
    prepared: Any
    csv: Path

    @property
    def name(self) -> str:
        return self.spec.name

    def parameter_values(self) -> dict[str, Any]:
        """Summary cells of the parameter columns, read from the resolved scenario."""
        values: dict[str, Any] = {}
        for key in self.spec.parameters:
            if key == SAMPLE_COLUMN:
                values[key] = self.spec.sample
                continue
            value = _get_path(self.scenario, parse_key(key))
            values[key] = value if _is_scalar(value) else json.dumps(value)
        return values


@dataclass
class Batch:
    """An expanded, validated batch.

    Parameters
    ----------
    path
        The batch file.
    base
        The base scenario file.
    output_dir
        Where summary.csv and the run files go.
    runs
        The runs in summary order.
    parameters
        The summary's parameter columns.
    has_cases
        Whether the summary has a ``case`` column.
    """

    path: Path
    base: Path
    output_dir: Path
    runs: list[Run]
    parameters: list[str]
    has_cases: bool
    description: str = ""

    @property
    def summary_path(self) -> Path:
        return self.output_dir / "summary.csv"


_PATH_KEYS = ("fmu", "coefficients")


def _absolute_paths(value: Any, last: str | int, base_dir: Path) -> Any:
    """Batch values that are paths, made absolute against the batch file's directory."""
    if isinstance(value, dict):
        return {k: _absolute_paths(v, k, base_dir) for k, v in value.items()}
    if isinstance(value, str) and last in _PATH_KEYS and (last != "fmu" or value.endswith(".fmu")):
        return str((base_dir / value).resolve())
    return value


def _apply(base: dict[str, Any], defaults: dict[str, Any] | None, spec: RunSpec, batch_dir: Path) -> tuple[dict[str, Any], list[str]]:
    data = copy.deepcopy(base)
    problems = []
    type_set = False
    for key, value in spec.overrides:
        path = parse_key(key)
        type_set |= path == ["controller", "type"]
        try:
            _set_path(data, defaults, path, _absolute_paths(value, path[-1], batch_dir), key)
        except _KeyError as error:
            problems.append(str(error))
    controller = data.get("controller")
    if type_set and isinstance(controller, dict) and controller.get("type") in ("lqr", "none"):
        controller.pop("observer", None)
    return data, problems


def _group_problems(source: Path, problems: list[tuple[str, str]], total: int) -> list[str]:
    """Problems of many runs, each message once with the runs it concerns."""
    by_message: dict[str, list[str]] = {}
    for run, message in problems:
        by_message.setdefault(message, []).append(run)
    lines = []
    for message, runs in by_message.items():
        if len(runs) == total and total > 1:
            who = f"every run ({total})"
        elif len(runs) > 3:
            who = f"runs {', '.join(runs[:3])} and {len(runs) - 3} more"
        else:
            who = f"run{'s' if len(runs) > 1 else ''} {', '.join(runs)}"
        lines.append(f"{source}: {who}: {message}")
    return lines


def _strip_source(line: str, source: str) -> str:
    return line[len(source) + 2:] if line.startswith(source + ": ") else line


class _FmuResolver:
    """Built-in FMU names to built files, and files to sha256, each once per batch.

    Within one batch the answers cannot change, so even ``ensure_fmu``'s stat of the sources
    and the sha256 of each file are done once for thousands of runs.
    """

    def __init__(self) -> None:
        self._names: list[str] | None = None
        self._built: dict[str, Path] = {}
        self._digests: dict[Path, str] = {}

    def builtin(self, reference: str) -> str:
        """The built file of a built-in FMU name; paths and unknown names unchanged."""
        from cosim.fmu_build import ensure_fmu, model_names

        if reference.endswith(".fmu"):
            return reference
        if self._names is None:
            self._names = model_names()
        if reference not in self._names:
            return reference  # prepare() reports the unknown name with the choices
        if reference not in self._built:
            self._built[reference] = ensure_fmu(reference)
        return str(self._built[reference])

    def sha256(self, path: Path) -> str:
        from cosim.closed_loop import sha256_of

        if path not in self._digests:
            self._digests[path] = sha256_of(path)
        return self._digests[path]


def _prepare(scenario: dict[str, Any], source: str, fmus: _FmuResolver) -> Any:
    from cosim.closed_loop import prepare

    located = dict(scenario)  # only the two FMU references differ: no deep copy of the rest
    for section in ("plant", "disturbance"):
        block = located.get(section)
        if isinstance(block, dict) and isinstance(block.get("fmu"), str):
            located[section] = {**block, "fmu": fmus.builtin(block["fmu"])}
    prepared = prepare(located, source=source)
    # The metadata records the scenario as written (built-in names), the paths beside it.
    return dataclasses.replace(prepared, scenario=scenario)


def run_id(scenario: Mapping[str, Any], fmu_sha256: Mapping[str, str]) -> str:
    """The stable id of a run: sha256 of its resolved scenario and FMU contents.

    The output path is left out (the same run written elsewhere is the same run), and FMU
    paths count by file name and content, not by where the file lies.
    """
    identity = copy.deepcopy(dict(scenario))
    if isinstance(identity.get("output"), dict):
        identity["output"].pop("csv", None)
    for section in ("plant", "disturbance"):
        block = identity.get(section)
        if isinstance(block, dict) and str(block.get("fmu", "")).endswith(".fmu"):
            block["fmu"] = Path(block["fmu"]).name
    text = json.dumps({"scenario": identity, "fmus": dict(fmu_sha256)}, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_LENGTH]


def load_batch(path: Path | str) -> Batch:
    """Read, expand, validate and prepare a batch; nothing runs and nothing is written.

    Raises
    ------
    ScenarioError
        Every problem of the batch file, of its base scenario, and of every expanded run at
        once, each naming the batch file, the run and the dotted key.
    """
    from cosim.scenario import read_yaml, validate

    path = Path(path)
    data = read_batch(path)
    batch_dir = path.resolve().parent
    base_path = (batch_dir / data["base"]).resolve()
    if not base_path.is_file():
        raise ScenarioError(f"{path}: base: scenario file not found: {base_path}")
    base = read_yaml(base_path)
    if not isinstance(base, dict):
        raise ScenarioError(f"{base_path}: (top level): expected a mapping of scenario keys but found {_kind(base)}")
    # Defaults of the base, so that a key left to its default can be indexed into. A base that
    # is incomplete on its own (the batch completes it) still expands, only without defaults.
    try:
        defaults = validate(copy.deepcopy(base), source=str(base_path), base_dir=base_path.parent)
    except ScenarioError:
        defaults = None
    output_dir = (batch_dir / data["output"]["dir"]).resolve()
    specs = expand(data, base_name=str(base.get("name", base_path.stem)))

    fmus = _FmuResolver()
    runs: list[Run] = []
    problems: list[tuple[str, str]] = []
    for spec in specs:
        source = f"{path} run {spec.name}"
        scenario, key_problems = _apply(base, defaults, spec, batch_dir)
        if key_problems:
            problems += [(spec.name, p) for p in key_problems]
            continue
        csv = output_dir / f"{spec.name}.csv"
        scenario["name"] = spec.name
        output = scenario.get("output") if isinstance(scenario.get("output"), dict) else {}
        scenario["output"] = {**output, "csv": str(csv)}
        try:
            resolved = validate(scenario, source=source, base_dir=base_path.parent)
            prepared = _prepare(resolved, source, fmus)
        except ScenarioError as error:
            problems += [(spec.name, _strip_source(p, source)) for p in error.problems]
            continue
        except CosimError as error:  # an FMU that cannot be built or read
            problems += [(spec.name, str(error))]
            continue
        digests = {"plant": fmus.sha256(Path(prepared.plant_fmu))}
        if prepared.wave_fmu is not None:
            digests["disturbance"] = fmus.sha256(Path(prepared.wave_fmu))
        runs.append(Run(spec, run_id(resolved, digests), resolved, prepared, csv))
    if problems:
        raise ScenarioError(_group_problems(path, problems, len(specs)))
    return Batch(path, base_path, output_dir, runs, parameter_keys(data), "cases" in data, data.get("description", ""))


# ------------------------------------------------------------------------------- summary


def summary_frame(batch: Batch, records: Mapping[str, Any]) -> pd.DataFrame:
    """The summary table: one row per run, pending where no record exists yet.

    Columns: :data:`SUMMARY_FIXED`, ``case`` (if the batch has cases), the parameter columns,
    then every key of :data:`cosim.metrics.HEADLINE_METRICS`.
    """
    rows = []
    for run in batch.runs:
        record = records.get(run.run_id)
        status = record.status if record else "pending"
        if record is None or status == "failed":
            csv = ""
        else:
            csv = run.csv.name if status == "complete" else _incomplete_csv(run.csv).name
        row: dict[str, Any] = {
            "run_id": run.run_id,
            "name": run.name,
            "status": status,
            "error": (record.error or "") if record else "",
            "wall_time_s": record.wall_time_s if record else math.nan,
            "csv": csv,
        }
        if batch.has_cases:
            row["case"] = run.spec.case
        row.update(run.parameter_values())
        metrics = (record.metrics if record else None) or {}
        row.update({m: metrics.get(m, math.nan) for m in HEADLINE_METRICS})
        rows.append(row)
    columns = list(SUMMARY_FIXED) + (["case"] if batch.has_cases else []) + batch.parameters + list(HEADLINE_METRICS)
    return pd.DataFrame(rows, columns=columns)


def _incomplete_csv(csv: Path) -> Path:
    from cosim.recorder import result_paths

    return result_paths(csv, complete=False)[0]


def _atomic_text(path: Path, text: str) -> None:
    """Write a file so that it is either absent, the old one, or complete: never half-written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        with open(partial, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def write_summary(batch: Batch, records: Mapping[str, Any]) -> Path:
    """Rewrite ``summary.csv`` atomically and return its path."""
    text = summary_frame(batch, records).to_csv(index=False, lineterminator="\n")
    _atomic_text(batch.summary_path, text)
    return batch.summary_path


# ------------------------------------------------------------------------------ run loop


def _result_files(run: Run, *, complete: bool) -> tuple[Path, Path]:
    from cosim.recorder import result_paths

    return result_paths(run.csv, complete=complete)


def existing_record(run: Run) -> Any:
    """The record of a run already complete on disk with the same run id, else None."""
    from cosim.executors import RunRecord

    csv, meta = _result_files(run, complete=True)
    if not (csv.is_file() and meta.is_file()):
        return None
    try:
        metadata = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    info = metadata.get("batch") if isinstance(metadata, dict) else None
    if metadata.get("status") != "complete" or not isinstance(info, dict) or info.get("run_id") != run.run_id:
        return None
    return RunRecord(run.run_id, "complete", "", float(info.get("wall_time_s", math.nan)), metrics=info.get("metrics") or {})


def write_record(batch: Batch, run: Run, record: Any) -> None:
    """Write a finished run's CSV, then its JSON (each atomically), as the recorder would."""
    from cosim.recorder import metadata_text

    if record.csv_text is None or record.metadata is None:
        return  # the run died or failed before it had rows: the summary holds the reason
    complete = record.status == "complete"
    metadata = dict(record.metadata)
    metadata["batch"] = {
        "run_id": run.run_id,
        "file": str(batch.path),
        "index": run.spec.index,
        "case": run.spec.case,
        "sample": run.spec.sample,
        "overrides": {k: v for k, v in run.spec.overrides},
        "wall_time_s": record.wall_time_s,
        "metrics": record.metrics or {},
    }
    csv, meta = _result_files(run, complete=complete)
    _atomic_text(csv, record.csv_text)
    _atomic_text(meta, metadata_text(metadata))
    if complete:  # an earlier failure of the same run is superseded
        for stale in _result_files(run, complete=False):
            stale.unlink(missing_ok=True)


@dataclass
class Progress:
    """What a progress display is told after each run.

    Parameters
    ----------
    done, total
        Runs finished (including skipped) and in the batch.
    run, record
        The run just finished and how it ended.
    skipped
        True if it was complete on disk from an earlier invocation.
    """

    done: int
    total: int
    run: Run
    record: Any
    skipped: bool


@dataclass
class BatchOutcome:
    """How a batch ended: records by run id, and counts."""

    batch: Batch
    records: dict[str, Any]
    executed: int
    skipped: int
    summary_path: Path
    wall_time_s: float
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(r.status == "complete" for r in self.records.values()) and len(self.records) == len(self.batch.runs)


def _remove_stale_partials(directory: Path) -> None:
    # A killed writer leaves '.<name>.<pid>.partial' behind; they never look complete, but clutter.
    if directory.is_dir():
        for stale in directory.glob(".*.partial"):
            stale.unlink(missing_ok=True)


def run_batch(
    batch: Batch,
    executor: Any,
    *,
    force: bool = False,
    progress: Callable[[Progress], None] | None = None,
    summary_every: int = 10,
    summary_interval_s: float = 10.0,
) -> BatchOutcome:
    """Run the runs of a batch that are not complete yet, writing results as they arrive.

    The summary is rewritten atomically every ``summary_every`` runs (less often when it is so
    long that rewriting it would take more than ~5 % of the time) or ``summary_interval_s``
    seconds, and at the end, also when interrupted (the runs not finished say ``pending``).

    Parameters
    ----------
    batch
        From :func:`load_batch`.
    executor
        A :class:`cosim.executors.Executor` (local pool or Dask), already entered.
    force
        Run every run again, even those complete on disk.
    progress
        Called after each run (skipped ones first).
    """
    from cosim.executors import RunTask

    began = time.perf_counter()
    batch.output_dir.mkdir(parents=True, exist_ok=True)
    _remove_stale_partials(batch.output_dir)
    records: dict[str, Any] = {}
    by_id = {run.run_id: run for run in batch.runs}
    todo: list[Run] = []
    done = 0
    for run in batch.runs:
        record = None if force else existing_record(run)
        if record is None:
            todo.append(run)
            continue
        records[run.run_id] = record
        done += 1
        if progress:
            progress(Progress(done, len(batch.runs), run, record, True))
    skipped = done
    write_summary(batch, records)
    last_write, since_write, cost = time.monotonic(), 0, 0.0
    try:
        for record in executor.map_unordered([RunTask(run.run_id, run.prepared) for run in todo]):
            run = by_id[record.run_id]
            write_record(batch, run, record)
            record.csv_text = None  # the text is on disk now; keep the batch's memory flat
            record.metadata = None
            records[run.run_id] = record
            done += 1
            since_write += 1
            if progress:
                progress(Progress(done, len(batch.runs), run, record, False))
            # Every few runs, but a summary of thousands of rows is not free: at most ~5 % of
            # the time goes into rewriting it, and at least every summary_interval_s.
            now = time.monotonic()
            if (since_write >= summary_every and now - last_write >= 20 * cost) or now - last_write >= summary_interval_s:
                write_summary(batch, records)
                last_write, since_write = time.monotonic(), 0
                cost = last_write - now
    finally:
        write_summary(batch, records)
    counts: dict[str, int] = {}
    for record in records.values():
        counts[record.status] = counts.get(record.status, 0) + 1
    return BatchOutcome(batch, records, done - skipped, skipped, batch.summary_path, time.perf_counter() - began, counts)
