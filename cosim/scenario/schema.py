"""The scenario schema, and one way to turn schema violations into messages.

The schema (JSON Schema 2020-12, checked with ``jsonschema``) fixes the keys and value types of a
scenario file (``docs/scenarios.md``); consistency between sections is checked afterwards by
:mod:`cosim.scenario.semantics`. :func:`describe_errors` is shared with the batch schema, so that
both files report a problem the same way: ``dotted.key: expected ..., found ...``, with a "did
you mean" hint for a mistyped key.
"""

from __future__ import annotations

import functools
import pickle
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import jsonschema

from cosim.scenario.model import CONTROLLER_TYPES
from cosim.spelling import closest_hint

__all__ = ["SCHEMA", "describe_errors", "dotted", "nul_problems", "schema_problems", "shown_text"]

NUMBER = {"type": "number"}
MATRIX = {"type": "array", "items": {"type": "array", "items": NUMBER}}
VECTOR = {"type": "array", "items": NUMBER}
NUMBER_OR_MATRIX = {"anyOf": [NUMBER, MATRIX]}
COMPLEX_LIST = {
    "type": "array",
    "items": {"anyOf": [NUMBER, {"type": "array", "items": NUMBER, "minItems": 2, "maxItems": 2}]},
}
#: A map of contract names onto an FMU's variables (``plant.map``, ``controller.map``).
SIGNAL_MAP = {
    "type": "object",
    "additionalProperties": {
        "anyOf": [
            {"type": "string", "minLength": 1},
            {"type": "null"},
            {
                "type": "object",
                "additionalProperties": False,
                "required": ["name"],
                "properties": {"name": {"type": "string"}, "unit": {"type": "string"}, "scale": NUMBER, "offset": NUMBER},
            },
        ]
    },
}
#: FMU start values by variable name.
START_VALUES = {"type": "object", "additionalProperties": {"type": ["number", "boolean", "string"]}}
DISTURBANCE = {
    "type": ["object", "null"],
    "additionalProperties": False,
    "properties": {
        "fmu": {"type": "string", "minLength": 1},
        "tolerance": {"type": "number", "exclusiveMinimum": 0},
        "G": MATRIX,
        "H": MATRIX,
        "xi0": VECTOR,
        "spectrum": {"type": "object"},  # its keys are checked by cosim.waves.sea_state
        "depth": {"type": "number", "minimum": 0},
        "speed": NUMBER,
        "heading": NUMBER,
    },
}

SCHEMA: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "time", "plant"],
    "properties": {
        "name": {"type": "string", "minLength": 1},
        "description": {"type": "string"},
        "time": {
            "type": "object",
            "additionalProperties": False,
            "required": ["stop", "step"],
            "properties": {
                "start": NUMBER,
                "stop": NUMBER,
                "step": {"type": "number", "exclusiveMinimum": 0},
            },
        },
        "plant": {
            "type": "object",
            "additionalProperties": False,
            "required": ["fmu"],
            "properties": {
                "fmu": {"type": "string", "minLength": 1},
                # For an FMU with its own solver; default its DefaultExperiment tolerance.
                "tolerance": {"type": "number", "exclusiveMinimum": 0},
                "parameters": START_VALUES,
                "map": SIGNAL_MAP,
                "disturbance_inputs": {
                    "type": "object",
                    "additionalProperties": {
                        "anyOf": [
                            {"type": "array", "items": NUMBER, "minItems": 4, "maxItems": 4},
                            {
                                "type": "object",
                                "additionalProperties": False,
                                "required": ["load"],
                                "properties": {"load": {"enum": ["heave_force", "pitch_moment"]}},
                            },
                        ]
                    },
                },
                # The hull the wave loads act on: numbers, or names of FMU parameters holding them.
                "vehicle": {
                    "type": "object",
                    "additionalProperties": False,
                    "properties": {
                        key: {"anyOf": [NUMBER, {"type": "string", "minLength": 1}]}
                        for key in ("volume", "added_mass_heave", "added_mass_pitch")
                    },
                },
            },
        },
        "disturbance": DISTURBANCE,
        "controller": {
            "type": "object",
            "additionalProperties": False,
            "required": ["type"],
            "properties": {
                "type": {"enum": list(CONTROLLER_TYPES)},
                "design_model": {
                    "type": "object",
                    "additionalProperties": False,
                    "properties": {
                        "A": MATRIX,
                        "B": MATRIX,
                        "model": {"enum": ["paper", "remus", "linearize"]},
                        "coefficients": {"type": "string"},
                        "u": {"type": "number", "exclusiveMinimum": 0},
                        # model: linearize: finite differences of the plant FMU itself
                        "at": {"type": "object", "additionalProperties": NUMBER},
                        "tau": {"type": "number", "exclusiveMinimum": 0},
                        "epsilon": {"type": "number", "exclusiveMinimum": 0},
                    },
                },
                "Q": MATRIX,
                "R": MATRIX,
                "alpha": {"type": "number", "minimum": 0},
                "observer": {
                    "anyOf": [
                        {"const": "ideal"},
                        {"type": "null"},  # no observer (lqr, none): lets a batch case unset the base's
                        {
                            "type": "object",
                            "additionalProperties": False,
                            "properties": {
                                "poles": COMPLEX_LIST,
                                "kalman": {
                                    "type": "object",
                                    "additionalProperties": False,
                                    "properties": {"process_noise": NUMBER_OR_MATRIX, "measurement_noise": NUMBER_OR_MATRIX},
                                },
                                "method": {"enum": ["predictor", "zoh"]},
                                "xi0": VECTOR,
                            },
                        },
                    ]
                },
                "fin_limit": {"type": ["number", "null"], "exclusiveMinimum": 0},
                # The sea the controller is designed for, when it differs from the one it meets
                # (null: designed for no disturbance, i.e. no feedforward).
                "design_disturbance": DISTURBANCE,
                # type: python: a factory FILE.py:NAME or module:NAME; type: fmu: a controller FMU.
                "factory": {"type": "string", "minLength": 1},
                "fmu": {"type": "string", "minLength": 1},
                "map": SIGNAL_MAP,
                # The factory's keyword arguments (python) or the FMU's start values (fmu).
                "parameters": {"type": "object"},
                # type: mpc: the constrained MPC's horizon, sample time and prediction model.
                "mpc": {
                    "type": "object",
                    "additionalProperties": False,
                    "properties": {
                        "horizon": {"type": "integer", "minimum": 1},
                        "sample_time": {"type": "number", "exclusiveMinimum": 0},
                        "prediction": {"enum": ["linear", "nonlinear"]},
                        "fallback": {"enum": ["shift", "lqr"]},
                        "deadline": {"type": ["number", "null"], "exclusiveMinimum": 0},
                        "iteration_limit": {"type": "integer", "minimum": 1},
                    },
                },
                # The fastest the fin may move [rad/s] (null: no limit).
                "fin_rate_limit": {"type": ["number", "null"], "exclusiveMinimum": 0},
                # The designed types: integral action on the depth error, how the wave
                # feedforward yields when the fin saturates, and the constant-force estimate.
                "integral": {
                    "type": "object",
                    "additionalProperties": False,
                    "required": ["weight"],
                    "properties": {
                        "weight": {"type": "number", "exclusiveMinimum": 0},
                        "anti_windup": {"enum": ["conditional", "back_calculation", "none"]},
                        "tracking_time": {"type": "number", "exclusiveMinimum": 0},
                    },
                },
                "anti_windup": {"anyOf": [{"type": "boolean"}, {"enum": ["none", "drop", "priority", "scale", "back_calculation"]}]},
                "tracking_time": {"type": "number", "exclusiveMinimum": 0},
                # true: the default variances; a mapping: some of them given.
                "bias_estimate": {
                    "type": ["object", "boolean", "null"],
                    "additionalProperties": False,
                    "properties": {
                        "process_noise": {"type": "number", "exclusiveMinimum": 0},
                        "bias_noise": {"type": "number", "exclusiveMinimum": 0},
                        "measurement_noise": {"type": "number", "exclusiveMinimum": 0},
                    },
                },
            },
        },
        "master": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "algorithm": {"enum": ["jacobi", "gauss-seidel"]},
                "divergence_limit": {"type": "number", "exclusiveMinimum": 0},
                "engine": {"enum": ["auto", "native", "python"]},
            },
        },
        "reference": {
            "type": ["object", "null"],
            "additionalProperties": False,
            "required": ["z"],
            "properties": {
                # Depths held (step) or interpolated (linear) from each time on: [[t0, z0], ...].
                "z": {"type": "array", "minItems": 1, "items": {"type": "array", "items": NUMBER, "minItems": 2, "maxItems": 2}},
                "interpolation": {"enum": ["step", "linear"]},
                "prefilter": {
                    "type": "object",
                    "additionalProperties": False,
                    "required": ["omega"],
                    "properties": {"omega": {"type": "number", "exclusiveMinimum": 0}, "zeta": {"type": "number", "exclusiveMinimum": 0}},
                },
            },
        },
        "output": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "csv": {"type": "string", "minLength": 1},
                "every": {"type": "integer", "minimum": 1},
                # The columns to write after time (default: all); which exist depends on the run.
                "signals": {"type": "array", "items": {"type": "string", "minLength": 1}, "minItems": 1, "uniqueItems": True},
            },
        },
    },
}


# A special-case message for a schema error, or None for the general one.
Special = Callable[[jsonschema.ValidationError, list[Any]], "list[str] | None"]


def dotted(path: Any) -> str:
    """``['controller', 'Q', 3, 3]`` as ``controller.Q[3][3]``."""
    parts = []
    for part in path:
        if isinstance(part, int):
            parts.append(f"[{part}]")
        else:
            parts.append(("." if parts else "") + str(part))
    return "".join(parts) or "(top level)"


def shown_text(text: str, *, limit: int = 60) -> str:
    """``text`` quoted for a message, cut after ``limit`` characters with its length said (a
    message quotes what it refuses, not the 100,000 characters of it)."""
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text):,} characters)"


def nul_problems(value: Any, path: list[Any]) -> list[str]:
    """Every text in a tree of YAML values that holds a NUL character (YAML's ``"\\0"``): no file
    name, FMI string or C library takes one, each would cut it short or refuse it."""
    if isinstance(value, str):
        return [f"{dotted(path)}: expected text without NUL characters (\\0) but found {shown_text(value)}"] if "\0" in value else []
    if isinstance(value, dict):
        return [p for key, item in value.items() for p in nul_problems(item, [*path, key])]
    if isinstance(value, list):
        return [p for i, item in enumerate(value) for p in nul_problems(item, [*path, i])]
    return []


_TYPE_NAMES = {
    "number": "a number",
    "integer": "an integer",
    "string": "a string",
    "object": "a mapping",
    "array": "a list",
    "null": "null",
    "boolean": "true or false",
}


def _type_name(value: Any) -> str:
    if isinstance(value, list):
        return " or ".join(_TYPE_NAMES.get(v, str(v)) for v in value)
    return _TYPE_NAMES.get(value, str(value))


def _describe(error: jsonschema.ValidationError, special: Special | None, at: Sequence[Any] = ()) -> list[str]:
    """One schema error as 'key: expected ..., found ...', with a suggestion for typos; ``at`` is
    where in the document the validated value lies."""
    path = [*at, *error.absolute_path]
    instance: Any = error.instance
    schema: Any = error.schema
    if special is not None:
        lines = special(error, path)
        if lines is not None:
            return lines
    if error.validator == "additionalProperties":
        known = list(schema.get("properties", {}))
        lines = []
        for key in sorted(set(instance) - set(known), key=str):
            lines.append(f"{dotted(path + [key])}: unknown key{closest_hint(key, known)}; expected one of {', '.join(known)}")
        return lines
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        return [f"{dotted(path + [missing])}: required key is missing"]
    if error.validator == "enum":
        choices: Any = error.validator_value
        return [f"{dotted(path)}: expected one of {', '.join(map(str, choices))} but found {instance!r}"]
    if error.validator == "type":
        return [f"{dotted(path)}: expected {_type_name(error.validator_value)} but found {error.instance!r}"]
    if error.validator in ("minItems", "minProperties"):
        plural = "y" if error.validator_value == 1 else "ies"
        return [f"{dotted(path)}: expected at least {error.validator_value} entr{plural}, found {len(instance)}"]
    return [f"{dotted(path)}: {error.message}"]


_VALIDATORS: dict[int, tuple[Mapping[str, Any], jsonschema.Draft202012Validator]] = {}


def _validator(schema: Mapping[str, Any]) -> jsonschema.Draft202012Validator:
    # Building a validator costs as much as validating a small document; the schemas are the
    # modules' constants, so each is built once (the schema is kept, so its id stays its own).
    if id(schema) not in _VALIDATORS:
        _VALIDATORS[id(schema)] = (schema, jsonschema.Draft202012Validator(schema))
    return _VALIDATORS[id(schema)][1]


def describe_errors(data: Any, schema: Mapping[str, Any], *, special: Special | None = None, at: Sequence[Any] = ()) -> list[str]:
    """Every violation of ``schema`` by ``data``, one line each, sorted by key.

    Parameters
    ----------
    special
        Messages of the caller's own for particular errors: called with the error and its path,
        it returns the lines, or None to use the general message.
    at
        The path of ``data`` in the document, when it is a part of one (messages name the whole key).
    """
    errors = sorted(_validator(schema).iter_errors(data), key=lambda e: [str(p) for p in e.absolute_path])
    return [line for error in errors for line in _describe(error, special, at)]


def _scenario_special(error: jsonschema.ValidationError, path: list[Any]) -> list[str] | None:
    if error.validator == "anyOf" and path[-1:] == ["observer"]:
        # A mapping meant the mapping form: say what is wrong inside it, not that no form fits.
        inside = [e for e in error.context or () if e.schema_path and e.schema_path[0] == 2] if isinstance(error.instance, dict) else []
        if inside:
            at = path[: len(path) - len(error.absolute_path)]
            ordered = sorted(inside, key=lambda e: [str(p) for p in e.absolute_path])
            return [line for e in ordered for line in _describe(e, _scenario_special, at)]
        return [f"{dotted(path)}: expected 'ideal', null or a mapping with poles or kalman, found {error.instance!r}"]
    if error.validator == "anyOf" and path[-1:] in (["process_noise"], ["measurement_noise"]):
        return [f"{dotted(path)}: expected a number or a matrix (a list of lists of numbers) but found {error.instance!r}"]
    return None


# The top level alone (which keys, which are required), each section accepted as it is: the
# sections are checked one by one, so that a section seen before is not checked again.
_TOP_LEVEL = {**SCHEMA, "properties": dict.fromkeys(SCHEMA["properties"], True)}


def _checked_section(key: str, value: Any) -> list[str]:
    # Text with a NUL character is no type's concern for the schema, but as much a wrong value.
    return nul_problems(value, [key]) + describe_errors(value, SCHEMA["properties"][key], special=_scenario_special, at=[key])


@functools.lru_cache(maxsize=4096)
def _section_problems(key: str, pickled: bytes) -> tuple[str, ...]:
    return tuple(_checked_section(key, pickle.loads(pickled)))


def schema_problems(data: Any) -> list[str]:
    """Every schema violation of a scenario mapping, as 'dotted.key: what was expected', and
    every text of a known section with a NUL character (:func:`nul_problems`).

    Each top-level section's problems are remembered by the section's exact content (its pickle:
    types, values and key order), so the thousands of runs of a batch, which share most sections
    with their base, pay for the schema of what differs only.
    """
    if not isinstance(data, dict):
        return [f"(top level): expected a mapping of scenario keys but found {type(data).__name__}"]
    if "base" in data and not {"time", "plant"} & set(data):
        return [
            "(top level): this is a batch file (it has base:), not a scenario: run it with 'cosim batch', check it with 'cosim batch --dry-run'"
        ]
    problems = describe_errors(data, _TOP_LEVEL, special=_scenario_special)
    for key in sorted((k for k in data if k in SCHEMA["properties"]), key=str):  # the order describe_errors sorts by
        try:
            pickled = pickle.dumps(data[key], protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # a value of the Python API's that does not pickle: checked, not remembered
            problems += _checked_section(key, data[key])
            continue
        problems += _section_problems(key, pickled)
    return problems
