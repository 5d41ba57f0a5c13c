"""Map the plant contract (:mod:`cosim.contract`, ``docs/contract.md``) onto an FMU's own variables.

The contract names are the inputs ``delta_s, F_w, F_q, F_theta, F_z`` and the outputs
``w, q, theta, z``. A scenario's ``plant.map`` says what the FMU calls each of them::

    map:
      delta_s: fin_angle                  # another name
      theta: {name: pitch_deg, unit: deg} # another name and unit (or scale: 57.29...)
      F_theta: null                       # no such input: leave the channel unconnected

and ``plant.disturbance_inputs`` can instead drive FMU inputs with combinations of the four wave
channels (``heave_force: [31.2, 0, 0, 0]`` means heave_force = 31.2 F_w). Everything is checked
against the model description before any FMU is instantiated: names, causality, type,
variability and declared units, every problem reported at once with the closest names.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from fmpy.model_description import ModelDescription, ScalarVariable

from cosim.contract import CONTRACT, DISTURBANCES, FIN, INITIAL_STATES, STATES
from cosim.errors import InputError
from cosim.numbers import is_number
from cosim.spelling import closest_hint

# FMU unit per contract unit: the factor from the contract value to the FMU value.
CONVERSIONS = {
    ("rad", "deg"): 180.0 / math.pi,
    ("rad/s", "deg/s"): 180.0 / math.pi,
    ("rad/s2", "deg/s2"): 180.0 / math.pi,
    ("m", "cm"): 100.0,
    ("m", "mm"): 1000.0,
}
#: Spellings of the contract's units by other exporters (pint, as PythonFMU writes them: ``radian``,
#: ``meter / second ** 2``; Modelica's ``deg``), word by word; :func:`normalized_unit` reads the
#: rest (Modelica's ``rad.s-1``, ``m.s-2``, ``N.m``).
UNIT_WORDS = {
    "meter": "m",
    "meters": "m",
    "metre": "m",
    "metres": "m",
    "centimeter": "cm",
    "millimeter": "mm",
    "radian": "rad",
    "radians": "rad",
    "degree": "deg",
    "degrees": "deg",
    "second": "s",
    "seconds": "s",
    "kilogram": "kg",
    "newton": "N",
}
REAL_TYPES = ("Real", "Float64")  # FMI 2.0 and 3.0 names of a double
#: The wave loads' units, and the FMU units a load may be given in: (load unit, FMU unit) -> the
#: FMU value per N or N m.
LOAD_UNITS = {"heave_force": "N", "pitch_moment": "N.m"}
LOAD_FACTORS = {("N", "N"): 1.0, ("N", "kN"): 1e-3, ("N.m", "N.m"): 1.0, ("N.m", "kN.m"): 1e-3}
#: One factor of a unit: a symbol and an optional integer exponent (``s``, ``s2``, ``s-1``, ``s^2``).
_FACTOR = re.compile(r"(?P<symbol>[A-Za-z_%\u00b0\u00b5]+)\^?(?P<exponent>[+-]?\d+)?")


def normalized_unit(text: str | None) -> str | None:
    """A unit in the contract's spelling, whatever the exporter's: ``radian / second``, Modelica's
    ``rad.s-1`` and ``rad/s`` are all ``rad/s``; ``meter / second ** 2`` and ``m.s-2`` are ``m/s2``;
    ``newton * meter`` and ``N.m`` are ``N.m``.

    The unit is read as a product of symbols with integer exponents (``.``, ``*`` or a space
    multiply, ``/`` divides what follows, Modelica and pint exponents), each symbol's exponents
    added up, and written back as the numerator's factors, sorted, then ``/`` and the
    denominator's. A spelling that is no such product is only cleaned of spaces.
    """
    if not text:
        return None
    words = re.split(r"(\s*[/*.]\s*|\s+)", text.strip())
    spelled = "".join(UNIT_WORDS.get(w, w) for w in words)
    spelled = re.sub(r"\s*(\*\*|\^)\s*", "^", spelled)  # pint's "s ** 2", "s^2"
    exponents: dict[str, int] = {}
    for index, part in enumerate(spelled.split("/")):
        for factor in filter(None, re.split(r"[.*\s]+", part.strip())):
            if factor == "1":  # the numerator of "1/s"
                continue
            match = _FACTOR.fullmatch(factor)
            if match is None:
                return re.sub(r"\s+", "", spelled).replace("^", "")
            power = int(match["exponent"] or 1) * (-1 if index else 1)
            exponents[match["symbol"]] = exponents.get(match["symbol"], 0) + power

    def product(factors: list[tuple[str, int]]) -> str:
        return ".".join(symbol + (str(power) if power != 1 else "") for symbol, power in sorted(factors))

    numerator = product([(s, e) for s, e in exponents.items() if e > 0])
    denominator = product([(s, -e) for s, e in exponents.items() if e < 0])
    return (numerator or "1") + (f"/{denominator}" if denominator else "") if exponents else "1"


def _at(where: str, key: str) -> str:
    """A map entry in a message: ``plant.map.theta`` in a scenario, ``--map theta`` on the command line."""
    return f"{where} {key}" if where.startswith("-") else f"{where}.{key}"


def _article(word: str) -> str:
    return "an" if word[:1].lower() in "aeiou" else "a"


def variable_unit(variable: ScalarVariable) -> str | None:
    """The unit an FMU declares for a variable, directly or through its declared type."""
    unit = variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)
    return normalized_unit(unit)


@dataclass(frozen=True)
class MappedSignal:
    contract: str
    name: str  # the FMU's variable name
    scale: float  # FMU value = scale * contract value + offset
    offset: float = 0.0  # the FMU's value where the contract's is zero (the operating point)


@dataclass
class PlantMapping:
    """The resolved map: which FMU variable carries each contract signal, and how scaled."""

    fin: MappedSignal
    states: list[MappedSignal]
    disturbances: list[MappedSignal]  # the wave channels the FMU takes directly
    disturbance_matrix: dict[str, list[float]]  # FMU input -> coefficients on [F_w, F_q, F_theta, F_z]
    initial_states: dict[str, MappedSignal]
    warnings: list[str] = field(default_factory=list)
    #: FMU input -> (the wave load it takes, FMU value per N or N m): rows of disturbance_matrix
    #: once the vehicle is known (:mod:`cosim.waves.loads`).
    loads: dict[str, tuple[str, float]] = field(default_factory=dict)

    def scales(self) -> dict[str, float]:
        """FMU variable name -> scale, for the signals that are not 1:1."""
        signals = [self.fin, *self.states, *self.disturbances]
        return {s.name: s.scale for s in signals if s.scale != 1.0}

    def offsets(self) -> dict[str, float]:
        """FMU variable name -> offset, for the signals whose operating point is not the FMU's zero."""
        return {s.name: s.offset for s in [self.fin, *self.states] if s.offset != 0.0}


def _listing(names: list[str]) -> str:
    """Variable names for a message, indexed arrays collapsed: ``xi[1..32]`` for 32 names."""
    arrays: dict[str, list[int]] = {}
    plain: list[str] = []
    for name in names:
        base, _, rest = name.partition("[")
        if rest.endswith("]") and rest[:-1].isdigit():
            arrays.setdefault(base, []).append(int(rest[:-1]))
        else:
            plain.append(name)

    def span(base: str, index: list[int]) -> str:
        whole = len(set(index)) == max(index) - min(index) + 1
        return f"{base}[{min(index)}..{max(index)}]" + ("" if whole else f" ({len(index)} of them)")

    shown = sorted(plain) + [span(base, index) for base, index in sorted(arrays.items())]
    return ", ".join(shown) or "none"


def _entry(key: str, value: Any, where: str, problems: list[str]) -> tuple[str | None, float | None, str | None, float]:
    """(FMU name, explicit scale, declared unit, offset) of one map entry."""
    if value is None:
        return None, None, None, 0.0
    if isinstance(value, str):
        return value, None, None, 0.0
    if isinstance(value, Mapping):
        unknown = set(value) - {"name", "scale", "unit", "offset"}
        if unknown or not isinstance(value.get("name"), str):
            problems.append(
                f"{_at(where, key)}: expected a variable name or {{name: ..., unit: ... | scale: ..., offset: ...}}, found {dict(value)!r}"
            )
            return None, None, None, 0.0
        scale = value.get("scale")
        if scale is not None and not (is_number(scale) and scale != 0):
            problems.append(f"{_at(where, key)}.scale: expected a finite non-zero number, found {scale!r}")
            scale = None
        offset = value.get("offset", 0.0)
        if not is_number(offset):
            problems.append(f"{_at(where, key)}.offset: expected a finite number, found {offset!r}")
            offset = 0.0
        return value["name"], scale, normalized_unit(value.get("unit")), float(offset)
    problems.append(f"{_at(where, key)}: expected a variable name, a mapping or null, found {value!r}")
    return None, None, None, 0.0


def _value_problems(key: str, variable: ScalarVariable, value: Any) -> list[str]:
    """A start value against the variable's type and declared range."""
    if variable.type in ("Real", "Integer", "Enumeration"):
        if not is_number(value):
            return [f"{key}: expected a finite number for the {variable.type} {variable.name!r}, found {value!r}"]
        if variable.type != "Real" and value != int(value):
            return [f"{key}: expected an integer for the {variable.type} {variable.name!r}, found {value!r}"]
        low = float(variable.min) if variable.min is not None else -math.inf
        high = float(variable.max) if variable.max is not None else math.inf
        if not low <= value <= high:
            return [f"{key}: expected a value in [{low:g}, {high:g}] (declared by the FMU) but found {value!r}"]
    elif variable.type == "Boolean" and not isinstance(value, bool):
        return [f"{key}: expected true or false for the Boolean {variable.name!r}, found {value!r}"]
    return []


def _shared_variables(
    fin: MappedSignal | None,
    states: list[MappedSignal | None],
    disturbances: list[MappedSignal],
    matrix: dict[str, Any],
    where: str,
) -> list[str]:
    """Two contract signals on one FMU variable: the CSV would repeat it and one scale serve two."""
    users: dict[str, list[str]] = {}
    for signal in [fin, *states, *disturbances]:
        if signal is not None:
            users.setdefault(signal.name, []).append(signal.contract)
    for name in matrix:
        users.setdefault(name, []).append(f"disturbance_inputs.{name}")
    return [
        f"{where}: {', '.join(contracts)} are all mapped onto the FMU variable {name!r}; each contract signal needs its own variable"
        for name, contracts in users.items()
        if len(contracts) > 1
    ]


class _Mapper:
    """The map entries of one FMU resolved into :class:`MappedSignal`, every problem collected.

    Parameters
    ----------
    raw_map
        Contract name -> the FMU's name, ``{name, unit | scale}`` or None, as the scenario gives it.
    where
        How messages name the map (``plant.map``, ``controller.map``, ``--map``).
    problems
        Where the problems go.
    """

    def __init__(
        self, description: ModelDescription, *, fmu_name: str, raw_map: Mapping[str, Any], where: str, problems: list[str]
    ) -> None:
        self.variables = {v.name: v for v in description.modelVariables}
        self.by_causality: dict[str, list[str]] = {}
        for v in description.modelVariables:
            self.by_causality.setdefault(v.causality, []).append(v.name)
        self.fmu_name, self.raw_map, self.where, self.problems = fmu_name, raw_map, where, problems

    def signal(self, contract: str, causality: str, *, required: bool, unit: str | None, needed: bool) -> MappedSignal | None:
        """The FMU variable that carries ``contract`` (its map entry, else the same name), checked:
        it exists (when ``required`` or mapped), has ``causality`` and a real type, and its unit
        converts to ``unit`` (None: not checked). ``needed``: a null entry is a problem."""
        raw_map, where, problems = self.raw_map, self.where, self.problems
        present = contract in raw_map
        name, scale, given_unit, offset = _entry(contract, raw_map.get(contract, contract), where, problems)
        if name is None:
            if present and raw_map[contract] is None and needed:
                problems.append(f"{_at(where, contract)}: null, but the controller needs it: map it to the FMU's {causality}")
            return None
        variable = self.variables.get(name)
        if variable is None:
            if required or present:
                available = sorted(self.by_causality.get(causality, []))
                problems.append(
                    f"{_at(where, contract)}: the FMU {self.fmu_name} has no variable {name!r}{closest_hint(name, list(self.variables))}; "
                    f"its {causality}s are {_listing(available)}"
                )
            return None
        if variable.causality != causality or variable.type not in REAL_TYPES:
            kind = f"{variable.type} {variable.causality}"
            problems.append(f"{_at(where, contract)}: {name!r} must be a Real {causality} but is {_article(kind)} {kind}")
            return None
        if causality == "parameter" and variable.variability not in ("fixed", "tunable"):
            problems.append(f"{_at(where, contract)}: {name!r} must be a fixed or tunable parameter but is {variable.variability}")
        declared = variable_unit(variable)
        if given_unit is not None and declared is not None and given_unit != declared:
            problems.append(f"{_at(where, contract)}: the map says unit {given_unit!r} but the FMU declares {declared!r} for {name!r}")
        fmu_unit = given_unit or declared
        if scale is None:
            if unit is None or fmu_unit is None or fmu_unit == unit:
                scale = 1.0
            elif (unit, fmu_unit) in CONVERSIONS:
                if given_unit is None:  # declared by the FMU only: a conversion the user must ask for
                    problems.append(
                        f"{_at(where, contract)}: the FMU declares unit {fmu_unit!r} for {name!r} but the contract expects "
                        f"{unit!r}; declare the conversion: {contract}: {{name: {name}, unit: {fmu_unit}}}"
                    )
                scale = CONVERSIONS[(unit, fmu_unit)]
            else:
                problems.append(
                    f"{_at(where, contract)}: unit {fmu_unit!r} of {name!r} does not match the contract's {unit!r} "
                    f"and there is no known conversion; give an explicit scale (FMU value = scale * contract value)"
                )
                scale = 1.0
        return MappedSignal(contract, name, float(scale), offset)


def _start_value_problems(
    start_values: Mapping[str, Any], variables: Mapping[str, ScalarVariable], *, key: str, fmu_name: str
) -> list[str]:
    """Start values by the FMU's variable names: each variable settable, each value of its type and range."""
    problems = []
    for name in start_values:
        variable = variables.get(name)
        if variable is None:
            problems.append(f"{key}.{name}: the FMU {fmu_name} has no variable {name!r}{closest_hint(name, list(variables))}")
        elif variable.causality not in ("parameter", "input") or variable.variability == "constant":
            kind = f"{variable.variability} {variable.causality}"
            problems.append(f"{key}.{name}: {name!r} is {_article(kind)} {kind} and cannot be set")
        else:
            problems += _value_problems(f"{key}.{name}", variable, start_values[name])
    return problems


def resolve_plant_map(
    description: ModelDescription,
    *,
    fmu_name: str,
    name_map: Mapping[str, Any] | None = None,
    parameters: Mapping[str, Any] | None = None,
    disturbance_inputs: Mapping[str, Any] | None = None,
    source: str,
    with_disturbance: bool,
    map_key: str = "plant.map",
    parameters_key: str = "plant.parameters",
) -> PlantMapping:
    """Check ``plant.map``, ``plant.disturbance_inputs`` and ``plant.parameters`` against an FMU.

    Parameters
    ----------
    description
        The plant FMU's model description.
    fmu_name
        Its file name, for messages.
    name_map, parameters, disturbance_inputs
        As in a scenario's ``plant`` section.
    source
        The scenario file (or a label) that messages start with.
    with_disturbance
        Whether the scenario has a wave disturbance (the F_* inputs are then mapped).
    map_key, parameters_key
        How messages name the map and the parameters: the scenario keys by default, the
        command-line options (``--map``, ``--param``) for ``cosim linearize``.

    Raises
    ------
    InputError
        Every problem at once, each naming the key, the FMU's variable and what was expected.
    """
    raw_map = dict(name_map or {})
    matrix = {str(k): v for k, v in (disturbance_inputs or {}).items()}
    start_values = dict(parameters or {})
    problems: list[str] = []
    warnings: list[str] = []
    where = map_key
    contract_names = (FIN,) + STATES + DISTURBANCES + INITIAL_STATES
    for key in raw_map:
        if key not in contract_names:
            problems.append(
                f"{_at(where, key)}: not a contract name{closest_hint(key, list(contract_names))}; expected one of {', '.join(contract_names)}"
            )

    mapper = _Mapper(description, fmu_name=fmu_name, raw_map=raw_map, where=where, problems=problems)
    variables, by_causality = mapper.variables, mapper.by_causality

    def resolve(contract: str, causality: str, *, required: bool) -> MappedSignal | None:
        # Only a wave channel may be left out: the loop needs the fin and every state.
        return mapper.signal(contract, causality, required=required, unit=CONTRACT[contract][1], needed=contract in (FIN, *STATES))

    fin = resolve(FIN, "input", required=True)
    states = [resolve(s, "output", required=True) for s in STATES]
    disturbances: list[MappedSignal] = []
    if with_disturbance:
        for channel in DISTURBANCES:
            if channel in raw_map and raw_map[channel] is None:
                warnings.append(f"{_at(where, channel)} is null: the wave channel {channel} is not connected to the plant")
                continue
            if matrix and channel not in raw_map:
                continue  # the matrix drives the FMU's inputs instead
            signal = resolve(channel, "input", required=True)
            if signal is not None:
                disturbances.append(signal)
    loads: dict[str, tuple[str, float]] = {}
    for name, row in list(matrix.items()):
        key = f"plant.disturbance_inputs.{name}"
        variable = variables.get(name)
        if variable is None or variable.causality != "input" or variable.type not in REAL_TYPES:
            available = sorted(by_causality.get("input", []))
            problems.append(
                f"{key}: expected a Real input of {fmu_name}{closest_hint(name, available)}; its inputs are {_listing(available)}"
            )
            variable = None
        unit = variable_unit(variable) if variable is not None else None
        if isinstance(row, Mapping):
            # A wave load in newtons: the input's unit must be the load's (or a multiple of it).
            load = row.get("load")
            del matrix[name]
            if set(row) != {"load"} or load not in LOAD_UNITS:
                problems.append(f"{key}: expected {{load: {' | '.join(LOAD_UNITS)}}}, found {dict(row)!r}")
                continue
            factor = LOAD_FACTORS.get((LOAD_UNITS[load], unit or LOAD_UNITS[load]))
            if factor is None:
                problems.append(
                    f"{key}: the {load} is in {LOAD_UNITS[load]}, but {fmu_name}'s {name} is in {unit}; expected an input in "
                    f"{' or '.join(u for (base, u) in LOAD_FACTORS if base == LOAD_UNITS[load])}"
                )
                continue
            loads[name] = (load, factor)
        elif not (isinstance(row, (list, tuple)) and len(row) == 4 and all(is_number(c) for c in row)):
            problems.append(f"{key}: expected 4 coefficients on [F_w, F_q, F_theta, F_z] or {{load: ...}}, found {row!r}")
        elif unit is not None and any(unit == u for (_, u) in LOAD_FACTORS):
            # Coefficients on accelerations cannot make a force without the vehicle's masses.
            load = "heave_force" if unit in ("N", "kN") else "pitch_moment"
            problems.append(
                f"{key}: {fmu_name}'s {name} is a load in {unit}, and the coefficients act on the wave channels, which are "
                f"accelerations; expected {{load: {load}}} (the wave's {load.replace('_', ' ')} on this vehicle, plant.vehicle)"
            )
    if (matrix or loads) and not with_disturbance:
        problems.append("plant.disturbance_inputs: given but the scenario has no disturbance")
    initial = {}
    for contract in INITIAL_STATES:
        if contract in raw_map or contract in variables:
            signal = resolve(contract, "parameter", required=False)
            if signal is not None:
                initial[contract] = signal
    problems += _start_value_problems(start_values, variables, key=parameters_key, fmu_name=fmu_name)
    problems += _shared_variables(fin, states, disturbances, {**matrix, **loads}, where)
    if problems:
        raise InputError([f"{source}: {p}" for p in problems])
    assert fin is not None and all(s is not None for s in states)
    rows = {k: list(map(float, v)) for k, v in matrix.items()}
    return PlantMapping(fin, [s for s in states if s is not None], disturbances, rows, initial, warnings, loads)


@dataclass
class ControllerMapping:
    """A controller FMU's variables for the contract signals it takes and gives."""

    fin: MappedSignal  # its output: the fin command
    inputs: list[MappedSignal]  # the contract signals it reads, in the loop's order
    warnings: list[str] = field(default_factory=list)

    def scales(self) -> dict[str, float]:
        """FMU variable name -> scale, for the signals that are not 1:1."""
        return {s.name: s.scale for s in [self.fin, *self.inputs] if s.scale != 1.0}


def resolve_controller_map(
    description: ModelDescription,
    *,
    fmu_name: str,
    name_map: Mapping[str, Any] | None,
    parameters: Mapping[str, Any] | None,
    candidates: Mapping[str, str | None],
    source: str,
) -> ControllerMapping:
    """Check ``controller.map`` and ``controller.parameters`` against a controller FMU.

    The FMU gives ``delta_s`` (an output, under its own name if the map says so) and takes any of
    the ``candidates`` (contract name -> its unit, None for no unit: the states, the wave
    channels, the exosystem states the loop offers) that the map names or that the FMU has an
    input of the same name for; a null entry leaves one out. The FMU's other inputs keep their
    start values, with a warning.

    Raises
    ------
    InputError
        Every problem at once, each naming the key, the FMU's variable and what was expected.
    """
    raw_map = dict(name_map or {})
    problems: list[str] = []
    where = "controller.map"
    mapper = _Mapper(description, fmu_name=fmu_name, raw_map=raw_map, where=where, problems=problems)
    known = [FIN, *candidates]
    for key in raw_map:
        if key not in known:
            problems.append(f"{_at(where, key)}: not a signal of this loop{closest_hint(key, known)}; expected one of {', '.join(known)}")
    fin = mapper.signal(FIN, "output", required=True, unit=CONTRACT[FIN][1], needed=True)
    inputs: list[MappedSignal] = []
    for contract, unit in candidates.items():
        if contract not in raw_map and contract not in mapper.variables:
            continue  # the FMU does not take it
        signal = mapper.signal(contract, "input", required=contract in raw_map, unit=unit, needed=False)
        if signal is not None:
            inputs.append(signal)
    problems += _start_value_problems(dict(parameters or {}), mapper.variables, key="controller.parameters", fmu_name=fmu_name)
    problems += _shared_variables(fin, [], inputs, {}, where)
    if problems:
        raise InputError([f"{source}: {p}" for p in problems])
    assert fin is not None
    connected = {s.name for s in inputs}
    left = sorted(name for name in mapper.by_causality.get("input", []) if name not in connected)
    warnings = [f"{where}: the controller FMU's inputs {_listing(left)} are not connected; they keep their start values"] if left else []
    return ControllerMapping(fin, inputs, warnings)
