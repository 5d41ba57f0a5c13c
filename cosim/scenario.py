"""Scenario files: the YAML schema, loading, and resolution of defaults.

A scenario describes one run (SPEC section 4). Loading checks everything before any FMU is
touched and reports every problem at once, each naming the file, the dotted key and what was
expected; unknown keys are errors so typos are caught. Relative paths resolve against the
scenario file's directory.
"""

from __future__ import annotations

import copy
import difflib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import yaml

from cosim.errors import ScenarioError

NUMBER = {"type": "number"}
MATRIX = {"type": "array", "items": {"type": "array", "items": NUMBER}}
VECTOR = {"type": "array", "items": NUMBER}
COMPLEX_LIST = {
    "type": "array",
    "items": {"anyOf": [NUMBER, {"type": "array", "items": NUMBER, "minItems": 2, "maxItems": 2}]},
}
CONTROLLER_TYPES = ("odrc", "lqr", "regulator", "none")
DISTURBANCE = {
    "type": ["object", "null"],
    "additionalProperties": False,
    "properties": {
        "fmu": {"type": "string", "minLength": 1},
        "G": MATRIX,
        "H": MATRIX,
        "xi0": VECTOR,
        "spectrum": {"type": "object"},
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
                "parameters": {"type": "object", "additionalProperties": {"type": ["number", "boolean", "string"]}},
                "map": {
                    "type": "object",
                    "additionalProperties": {
                        "anyOf": [
                            {"type": "string", "minLength": 1},
                            {"type": "null"},
                            {
                                "type": "object",
                                "additionalProperties": False,
                                "required": ["name"],
                                "properties": {"name": {"type": "string"}, "unit": {"type": "string"}, "scale": NUMBER},
                            },
                        ]
                    },
                },
                "disturbance_inputs": {"type": "object", "additionalProperties": {"type": "array", "items": NUMBER, "minItems": 4, "maxItems": 4}},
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
                                    "properties": {"process_noise": {}, "measurement_noise": {}},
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
            },
        },
        "master": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "algorithm": {"enum": ["jacobi", "gauss-seidel"]},
                "divergence_limit": {"type": "number", "exclusiveMinimum": 0},
            },
        },
        "output": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "csv": {"type": "string", "minLength": 1},
                "every": {"type": "integer", "minimum": 1},
            },
        },
    },
}

PAPER_H = [[1.1, 0.0], [0.8, 0.0], [1.3, 0.0], [1.5, 0.0]]


def _dotted(path: Any) -> str:
    parts = []
    for part in path:
        if isinstance(part, int):
            parts.append(f"[{part}]")
        else:
            parts.append(("." if parts else "") + str(part))
    return "".join(parts) or "(top level)"


def _known_keys(schema: Mapping[str, Any]) -> list[str]:
    return list(schema.get("properties", {}))


def _schema_at(path: list[Any]) -> Mapping[str, Any]:
    schema: Mapping[str, Any] = SCHEMA
    for part in path:
        properties = schema.get("properties", {})
        if isinstance(part, str) and part in properties:
            schema = properties[part]
        else:
            return {}
    return schema


def _describe(error: jsonschema.ValidationError) -> str:
    """One schema error as 'key: expected ..., found ...', with a suggestion for typos."""
    path = list(error.absolute_path)
    if error.validator == "additionalProperties":
        known = _known_keys(_schema_at(path))
        unknown = sorted(set(error.instance) - set(known))
        lines = []
        for key in unknown:
            hint = difflib.get_close_matches(key, known, n=1)
            suggestion = f" (did you mean {hint[0]!r}?)" if hint else ""
            lines.append(f"{_dotted(path + [key])}: unknown key{suggestion}; expected one of {', '.join(known)}")
        return "\n".join(lines)
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        return f"{_dotted(path + [missing])}: required key is missing"
    if error.validator == "enum":
        return f"{_dotted(path)}: expected one of {', '.join(map(str, error.validator_value))} but found {error.instance!r}"
    if error.validator == "type":
        return f"{_dotted(path)}: expected {_type_name(error.validator_value)} but found {error.instance!r}"
    if error.validator == "anyOf" and path[-1:] == ["observer"]:
        return f"{_dotted(path)}: expected 'ideal', null or a mapping with poles or kalman, found {error.instance!r}"
    return f"{_dotted(path)}: {error.message}"


def _type_name(value: Any) -> str:
    names = {"number": "a number", "integer": "an integer", "string": "a string", "object": "a mapping",
             "array": "a list", "null": "null", "boolean": "true or false"}
    if isinstance(value, list):
        return " or ".join(names.get(v, v) for v in value)
    return names.get(value, value)


def read_yaml(path: Path) -> Any:
    """Parse a YAML file, with syntax errors reported as a ScenarioError naming the line."""
    if not path.is_file():
        raise ScenarioError(f"{path}: file not found")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or str(error)
        raise ScenarioError(f"{path}:{where}: invalid YAML: {problem}") from None


def schema_problems(data: Any) -> list[str]:
    """Every schema violation of a scenario mapping, as 'dotted.key: what was expected'."""
    if not isinstance(data, dict):
        return [f"(top level): expected a mapping of scenario keys but found {type(data).__name__}"]
    validator = jsonschema.Draft202012Validator(SCHEMA)
    errors = sorted(validator.iter_errors(data), key=lambda e: [str(p) for p in e.absolute_path])
    return [line for error in errors for line in _describe(error).splitlines()]


def _shape(value: Any) -> tuple[int, ...] | None:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return array.shape


def _expect_shape(problems: list[str], key: str, value: Any, shape: tuple[int, ...]) -> None:
    found = _shape(value)
    if found != shape:
        shown = " x ".join(map(str, shape))
        got = "a ragged list" if found is None else (" x ".join(map(str, found)) or "a scalar")
        problems.append(f"{key}: expected a {shown} {'matrix' if len(shape) == 2 else 'vector'} but found {got}")


def _non_finite(value: Any, path: list[Any]) -> list[str]:
    """Every NaN or infinity in a YAML tree (YAML's .nan and .inf are numbers to the schema)."""
    if isinstance(value, float) and not math.isfinite(value):
        return [f"{_dotted(path)}: expected a finite number but found {value!r}"]
    if isinstance(value, dict):
        return [p for key, item in value.items() for p in _non_finite(item, path + [key])]
    if isinstance(value, list):
        return [p for i, item in enumerate(value) for p in _non_finite(item, path + [i])]
    return []


def semantic_problems(data: dict[str, Any]) -> list[str]:
    """Problems that the schema cannot express: shapes, consistency between sections."""
    problems: list[str] = _non_finite(data, [])
    time = data.get("time", {})
    start, stop, step = time.get("start", 0.0), time.get("stop"), time.get("step")
    if all(isinstance(v, (int, float)) for v in (start, stop, step)) and step > 0:
        ratio = (stop - start) / step
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            problems.append(f"time: expected stop - start to be a positive multiple of step, found (stop - start) / step = {ratio:.12g}")
    disturbance = data.get("disturbance")
    nxi = _disturbance_problems(problems, disturbance, "disturbance")
    controller = data.get("controller")
    if isinstance(controller, dict):
        kind = controller.get("type")
        model = controller.get("design_model", {})
        if isinstance(model, dict):
            if ("A" in model) != ("B" in model):
                problems.append("controller.design_model: expected both A and B")
            if "A" in model:
                _expect_shape(problems, "controller.design_model.A", model["A"], (4, 4))
            if "B" in model:
                _expect_shape(problems, "controller.design_model.B", model["B"], (4, 1))
            chosen = [k for k in ("A", "model", "coefficients") if k in model]
            if len(chosen) > 1:
                problems.append(f"controller.design_model: expected one of A/B, model or coefficients, found {chosen}")
            if "u" in model and not (model.get("model") == "remus" or "coefficients" in model):
                problems.append("controller.design_model.u: only used with model: remus or coefficients")
            for key in ("at", "tau", "epsilon"):
                if key in model and model.get("model") != "linearize":
                    problems.append(f"controller.design_model.{key}: only used with model: linearize")
        if "Q" in controller:
            _expect_shape(problems, "controller.Q", controller["Q"], (4, 4))
        if "R" in controller:
            _expect_shape(problems, "controller.R", controller["R"], (1, 1))
        observer = controller.get("observer")
        if "design_disturbance" in controller:
            if not isinstance(disturbance, dict):
                problems.append("controller.design_disturbance: needs a disturbance section to run in")
            designed = controller["design_disturbance"]
            nxi = _disturbance_problems(problems, designed, "controller.design_disturbance") if designed else None
            if designed is None and kind in ("odrc", "regulator"):
                problems.append(f"controller.design_disturbance: null (no feedforward) contradicts controller.type {kind}; use lqr")
            if designed is not None and observer == "ideal":
                problems.append("controller.observer: 'ideal' feeds the true sea's state, which a design for another sea cannot use; give poles or kalman")
        if kind in ("odrc", "regulator"):
            if not isinstance(disturbance, dict):
                problems.append(f"controller.type: {kind} needs a disturbance section (its feedforward acts on xi)")
            if observer is None:
                problems.append(f"controller.observer: required for {kind}: 'ideal' or {{poles: [...]}} or {{kalman: ...}}")
        elif observer is not None and kind in ("lqr", "none"):
            problems.append(f"controller.observer: not used by controller type {kind}")
        if isinstance(observer, dict):
            if ("poles" in observer) == ("kalman" in observer):
                problems.append("controller.observer: expected exactly one of poles or kalman")
            if nxi is not None and "poles" in observer and len(observer["poles"]) != nxi:
                problems.append(f"controller.observer.poles: expected {nxi} poles (one per exosystem state) but found {len(observer['poles'])}")
            if nxi is not None and "xi0" in observer and len(observer["xi0"]) != nxi:
                problems.append(f"controller.observer.xi0: expected {nxi} values but found {len(observer['xi0'])}")
    return problems


def _disturbance_problems(problems: list[str], disturbance: Any, key: str) -> int | None:
    """Shape problems of a disturbance block; returns its number of states when known."""
    nxi = None
    if not isinstance(disturbance, dict):
        return None
    has_matrices = any(k in disturbance for k in ("G", "H", "xi0"))
    if has_matrices and "spectrum" in disturbance:
        problems.append(f"{key}: expected either G, H, xi0 or spectrum, not both")
    elif has_matrices:
        for name in ("G", "H", "xi0"):
            if name not in disturbance:
                problems.append(f"{key}.{name}: required with G, H, xi0")
        G_shape = _shape(disturbance.get("G"))
        if G_shape and len(G_shape) == 2:
            nxi = G_shape[0]
            _expect_shape(problems, f"{key}.G", disturbance["G"], (nxi, nxi))
            if "H" in disturbance:
                _expect_shape(problems, f"{key}.H", disturbance["H"], (4, nxi))
            if "xi0" in disturbance:
                _expect_shape(problems, f"{key}.xi0", disturbance["xi0"], (nxi,))
            if nxi > 32:
                problems.append(f"{key}.G: the WaveExosystem FMU holds at most 32 states, found {nxi}")
    elif "spectrum" not in disturbance:
        problems.append(f"{key}: expected G, H, xi0 or spectrum")
    else:
        spectrum = disturbance["spectrum"]
        if isinstance(spectrum, dict) and isinstance(spectrum.get("components"), int):
            nxi = 2 * spectrum["components"]
    for name in ("depth", "speed", "heading"):
        if name in disturbance and "spectrum" not in disturbance:
            problems.append(f"{key}.{name}: only used with spectrum")
    return nxi


def resolve(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """Fill in defaults and make paths absolute, giving the scenario the metadata records."""
    resolved = copy.deepcopy(data)
    resolved["time"].setdefault("start", 0.0)
    plant = resolved["plant"]
    plant.setdefault("parameters", {})
    plant.setdefault("map", {})
    if plant["fmu"].endswith(".fmu"):
        plant["fmu"] = str((base_dir / plant["fmu"]).resolve())
    disturbance = resolved.get("disturbance")
    if isinstance(disturbance, dict):
        disturbance.setdefault("fmu", "WaveExosystem")
        if disturbance["fmu"].endswith(".fmu"):
            disturbance["fmu"] = str((base_dir / disturbance["fmu"]).resolve())
    controller = resolved.setdefault("controller", {"type": "none"})
    if controller["type"] != "none":
        controller.setdefault("design_model", {"model": "paper"})
        model = controller["design_model"]
        if not model:
            model["model"] = "paper"
        if "coefficients" in model:
            model["coefficients"] = str((base_dir / model["coefficients"]).resolve())
        controller.setdefault("Q", np.eye(4).tolist())
        controller.setdefault("R", [[1.0]])
        controller.setdefault("alpha", 0.0)
    controller.setdefault("fin_limit", None)
    master = resolved.setdefault("master", {})
    master.setdefault("algorithm", "jacobi")
    master.setdefault("divergence_limit", 1e6)
    output = resolved.setdefault("output", {})
    output.setdefault("csv", f"results/{resolved['name']}.csv")
    output["csv"] = str((base_dir / output["csv"]).resolve())
    output.setdefault("every", 1)
    return resolved


def validate(data: Any, *, source: str, base_dir: Path) -> dict[str, Any]:
    """Check a scenario mapping and return it resolved; raise one ScenarioError listing all problems."""
    problems = schema_problems(data)
    if isinstance(data, dict):
        try:
            problems += [p for p in semantic_problems(data) if p not in problems]
        except (TypeError, AttributeError, KeyError):
            pass  # a section of the wrong type, already reported by the schema
    if problems:
        raise ScenarioError([f"{source}: {p}" for p in problems])
    return resolve(data, base_dir)


def load_scenario(path: Path | str) -> dict[str, Any]:
    """Read, check and resolve a scenario file."""
    path = Path(path)
    return validate(read_yaml(path), source=str(path), base_dir=path.resolve().parent)
