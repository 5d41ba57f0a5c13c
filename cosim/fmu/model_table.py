"""A model's variable table (``fmus/<model>/model.yaml``), parsed into scalar variables.

Arrays (``shape: [4, 4]``) become one scalar per element named ``A[1,1]`` .. ``A[4,4]``; value
references are numbered Reals first, then Integers, so that the C layer can index both from one
numbering. The generators of :mod:`cosim.fmu.generate` write the C header and the model
descriptions from this one table.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from cosim.errors import BuildError

__all__ = ["BASE_UNITS", "ModelSpec", "TableVariable", "load_model"]

CAUSALITIES = {"parameter", "calculatedParameter", "input", "output", "local"}


VARIABILITIES = {"constant", "fixed", "tunable", "discrete", "continuous"}


# Units used by the models, as SI base-unit exponents for modelDescription.xml.
BASE_UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "kg": {"kg": 1},
    "kg.m": {"kg": 1, "m": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
}


@dataclass(frozen=True)
class TableVariable:
    """One scalar variable of a model's variable table, as it appears in both the header and the XML."""

    name: str
    c_name: str  # identifier for the VR_ macro; array elements share their array's macro
    value_reference: int
    type: str  # "Real" | "Integer"
    causality: str
    variability: str
    start: float | int | None
    unit: str | None
    minimum: float | None
    maximum: float | None
    description: str


@dataclass(frozen=True)
class ModelSpec:
    """A model directory and its parsed variable table."""

    directory: Path
    identifier: str
    description: str
    integrator: str
    states: int
    can_interpolate_inputs: bool
    max_output_derivative_order: int
    can_handle_variable_step: bool  # canHandleVariableCommunicationStepSize: any step, or one only
    default_experiment: dict[str, float]
    variables: tuple[TableVariable, ...]
    arrays: dict[str, int]  # array name -> value reference of its first element

    @property
    def inputs(self) -> list[TableVariable]:
        return [v for v in self.variables if v.causality == "input"]


def _start_values(spec: Any, shape: tuple[int, ...], where: str) -> list[Any]:
    """Flatten a start value given as a nested list, a scalar, or ``{sparse: {"i,j": v}}``."""
    size = 1
    for n in shape:
        size *= n
    if isinstance(spec, dict) and set(spec) == {"sparse"}:
        values = [0.0] * size
        for key, value in spec["sparse"].items():
            index = [int(i) - 1 for i in str(key).split(",")]
            flat = 0
            for i, n in zip(index, shape):
                if not 0 <= i < n:
                    raise BuildError(f"{where}: index {key} outside the shape {shape}")
                flat = flat * n + i
            values[flat] = float(value)
        return values
    if isinstance(spec, list):
        flat_values: list[Any] = []

        def walk(item: Any) -> None:
            if isinstance(item, list):
                for element in item:
                    walk(element)
            else:
                flat_values.append(item)

        walk(spec)
        if len(flat_values) != size:
            raise BuildError(f"{where}: expected {size} start values for shape {shape} but found {len(flat_values)}")
        return flat_values
    return [spec] * size


def load_model(directory: Path) -> ModelSpec:
    """Parse ``model.yaml`` of one model directory into scalar variables with value references."""
    path = directory / "model.yaml"
    data = yaml.safe_load(path.read_text())
    variables: list[TableVariable] = []
    arrays: dict[str, int] = {}
    # Reals first, then integers, so that integer value references follow the reals and the C
    # layer can index both arrays from one numbering.
    entries = data["variables"]
    ordered = [e for e in entries if e.get("type", "Real") == "Real"] + [e for e in entries if e.get("type", "Real") == "Integer"]
    for entry in ordered:
        where = f"{path}: variable {entry.get('name')!r}"
        causality = entry["causality"]
        variability = entry.get("variability", "continuous" if causality in ("input", "output") else "fixed")
        if causality not in CAUSALITIES or variability not in VARIABILITIES:
            raise BuildError(f"{where}: unknown causality {causality!r} or variability {variability!r}")
        shape = tuple(entry.get("shape", ()))
        has_start = causality in ("input", "parameter")
        starts = _start_values(entry.get("start", 0.0), shape or (1,), where) if has_start else [None] * _size(shape)
        if shape:
            arrays[entry["name"]] = len(variables)
        for flat, start in enumerate(starts):
            index = _unravel(flat, shape)
            name = entry["name"] + ("[" + ",".join(str(i + 1) for i in index) + "]" if shape else "")
            variables.append(
                TableVariable(
                    name=name,
                    c_name=entry["name"],
                    value_reference=len(variables),
                    type=entry.get("type", "Real"),
                    causality=causality,
                    variability=variability,
                    start=start,
                    unit=entry.get("unit"),
                    minimum=entry.get("min"),
                    maximum=entry.get("max"),
                    description=entry.get("description", ""),
                )
            )
    for v in variables:
        if v.unit is not None and v.unit not in BASE_UNITS:
            raise BuildError(f"{path}: variable {v.name!r} has unit {v.unit!r}; known units: {sorted(BASE_UNITS)}")
    return ModelSpec(
        directory=directory,
        identifier=data["modelIdentifier"],
        description=data.get("description", ""),
        integrator=data["integrator"],
        states=int(data["states"]),
        can_interpolate_inputs=bool(data.get("canInterpolateInputs", False)),
        max_output_derivative_order=int(data.get("maxOutputDerivativeOrder", 0)),
        can_handle_variable_step=bool(data.get("canHandleVariableCommunicationStepSize", True)),
        default_experiment=dict(data.get("defaultExperiment", {})),
        variables=tuple(variables),
        arrays=arrays,
    )


def _size(shape: tuple[int, ...]) -> int:
    size = 1
    for n in shape:
        size *= n
    return size


def _unravel(flat: int, shape: tuple[int, ...]) -> tuple[int, ...]:
    index = []
    for n in reversed(shape):
        index.append(flat % n)
        flat //= n
    return tuple(reversed(index))
