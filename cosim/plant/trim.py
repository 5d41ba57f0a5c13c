"""The equilibrium of a plant FMU: its inputs and every state, the ones outside the contract too.

A vehicle from another tool has states the contract does not name (surge, roll, the propeller's
speed, the servos): to start a run or a linearisation at an equilibrium, all of them must start
at their equilibrium values, which the user would otherwise find by hand. :func:`trim_fmu`
solves

.. math::

    f_i(x, u) = 0 \\quad \\text{for every state } i \\text{ that some derivative depends on}

for the contract states and inputs not fixed by ``at`` and the plant's other states, with the
state derivative ``f`` estimated from probe steps (:class:`~cosim.plant.probe.PlantProbe`) and
:func:`scipy.optimize.root` (Powell's hybrid method; :func:`scipy.optimize.least_squares` when
there are more conditions than unknowns).

* The plant's other states are its outputs that have an initial-state parameter
  (:func:`~cosim.plant.candidates.initial_names`: ``nu0[0]`` for ``nu[0]``) with the same unit.
* First, simulation: the other states relax from their start values over rounds of a few
  seconds, each round restarted with the contract states at their first guess (so an unstable
  vertical plane cannot run away meanwhile), until they settle. That is the root finding's
  first guess.
* States no derivative depends on (north and east position, and then yaw, which only they
  depended on) are not conditions: their derivative is a speed, not zero, at any equilibrium.
  They are found from the Jacobian's zero columns and keep their start values.
* Last, simulation again: from the equilibrium found, with the inputs held, every state must
  stay put; how far each moves over the check time is reported.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.contract import FIN, STATES
from cosim.errors import InputError
from cosim.fmu.ref import FmuRef, locate_fmu
from cosim.numbers import positive_number
from cosim.plant.candidates import initial_names
from cosim.plant.differences import DEFAULT_TAU
from cosim.plant.linearize import CONTRACT_INPUTS, contract_names, initial_state_signals, mapped_inputs, operating_point
from cosim.plant.mapping import REAL_TYPES, MappedSignal, PlantMapping, variable_unit
from cosim.plant.probe import PlantProbe

__all__ = ["Trim", "trim_fmu"]

#: The relaxation's rounds [s], and its total time.
_ROUND, _SETTLE = 2.0, 30.0


@dataclass(frozen=True)
class Trim:
    """An equilibrium of a plant FMU.

    Attributes
    ----------
    x, u
        Contract states and inputs at the equilibrium (contract names and units).
    other
        The plant's other states at the equilibrium, by output name (the FMU's units).
    held
        States that no derivative depends on, kept at their start values (by name).
    start_values
        The FMU's start values that start the plant at this equilibrium: the initial-state
        parameters of every state and the mapped inputs, by the FMU's names.
    descriptions
        Output name -> the FMU's description, for the other and held states.
    residual
        The largest state derivative left at the solution, per state (same names as ``x`` and
        ``other``), in the state's unit per second.
    drift
        How far each state moved over ``check`` seconds of simulation from the equilibrium.
    check
        That time [s].
    evaluations
        Derivative estimates the solution took.
    fmu
        The FMU file.
    other_parameters
        Output name -> the parameter that sets its initial value, for the other states.
    fixed
        What ``at`` held fixed.
    unknowns, method
        How many unknowns were solved for, and how.
    warnings
        What the caller should know.
    """

    x: Mapping[str, float]
    u: Mapping[str, float]
    other: Mapping[str, float]
    held: Mapping[str, float]
    start_values: Mapping[str, float]
    descriptions: Mapping[str, str]
    residual: Mapping[str, float]
    drift: Mapping[str, float]
    check: float
    evaluations: int
    fmu: str
    other_parameters: Mapping[str, str] = field(default_factory=dict)  # output -> its initial-state parameter
    fixed: Mapping[str, float] = field(default_factory=dict)
    unknowns: int = 0
    method: str = ""
    warnings: tuple[str, ...] = field(default=())
    #: Contract name -> (the FMU's variable, scale: FMU value = scale * contract value), for the
    #: fin and the states: what an operating point in ``plant.map`` is written with.
    signals: Mapping[str, tuple[str, float]] = field(default_factory=dict)

    @property
    def operating_point(self) -> dict[str, dict[str, Any]]:
        """``plant.map`` entries that put the loop's zero at this equilibrium: the fin's and each
        state's offset (FMU value = scale * contract value + offset)."""
        values = {FIN: self.u.get(FIN, 0.0), **self.x}
        entries = {}
        for contract, (name, scale) in self.signals.items():
            entry: dict[str, Any] = {"name": name}
            if scale != 1.0:
                entry["scale"] = scale
            entry["offset"] = scale * float(values[contract])
            entries[contract] = entry
        return entries

    @property
    def at(self) -> dict[str, float]:
        """The equilibrium as a linearisation's trim point (contract states and inputs)."""
        return {**self.x, **self.u}

    def other_start_values(self) -> dict[str, float]:
        """The start values of the states outside the contract: what a linearisation or a run
        at this equilibrium adds to ``plant.parameters``."""
        values = {**self.other, **self.held}
        return {parameter: values[output] for output, parameter in self.other_parameters.items() if output in values}

    def to_dict(self) -> dict[str, Any]:
        return {
            "fmu": self.fmu,
            "x": dict(self.x),
            "u": dict(self.u),
            "other": dict(self.other),
            "held": dict(self.held),
            "start_values": dict(self.start_values),
            "residual": dict(self.residual),
            "drift": dict(self.drift),
            "check": self.check,
            "evaluations": self.evaluations,
            "fixed": dict(self.fixed),
            "unknowns": self.unknowns,
            "method": self.method,
            "warnings": list(self.warnings),
        }


def _other_states(
    description: Any, mapping: PlantMapping, wanted: Sequence[str] | None, source: str, fmu_name: str
) -> list[tuple[str, str]]:
    """(output, initial-state parameter) of every non-contract output with an initial-state
    parameter of its unit, or of the outputs ``wanted``."""
    variables = {v.name: v for v in description.modelVariables}
    contract_outputs = {s.name for s in mapping.states}
    parameters = {
        v.name
        for v in description.modelVariables
        if v.causality == "parameter" and v.type in REAL_TYPES and v.variability in ("fixed", "tunable")
    }
    found, problems = [], []
    names = (
        list(wanted)
        if wanted is not None
        else [v.name for v in description.modelVariables if v.causality == "output" and v.type in REAL_TYPES]
    )
    for name in names:
        variable = variables.get(name)
        if variable is None or variable.causality != "output" or variable.type not in REAL_TYPES:
            problems.append(f"{source}: --state {name}: expected a Real output of {fmu_name}")
            continue
        if name in contract_outputs:
            if wanted is not None:
                problems.append(f"{source}: --state {name}: a contract state (mapped as one): it is trimmed as such, leave it out")
            continue
        parameter = next(
            (p for p in initial_names(name) if p in parameters and variable_unit(variables[p]) == variable_unit(variable)), None
        )
        if parameter is None:
            if wanted is not None:
                problems.append(
                    f"{source}: --state {name}: no initial-state parameter found (tried {', '.join(initial_names(name)[:4])}, ...)"
                )
            continue
        found.append((name, parameter))
    if problems:
        raise InputError(problems)
    return found


def trim_fmu(
    fmu: FmuRef | Path | str,
    *,
    at: Mapping[str, float] | None = None,
    inputs: Sequence[str] = (FIN,),
    states: Sequence[str] | None = None,
    name_map: Mapping[str, Any] | None = None,
    mapping: PlantMapping | None = None,
    parameters: Mapping[str, Any] | None = None,
    tau: float = DEFAULT_TAU,
    check: float = 2.0,
    start_time: float = 0.0,
    source: str | None = None,
    map_key: str = "plant.map",
    parameters_key: str = "plant.parameters",
) -> Trim:
    """The equilibrium of a plant FMU with the contract states and inputs of ``at`` fixed.

    Parameters
    ----------
    fmu
        A Co-Simulation FMU whose outputs are its states (the plant contract, ``docs/contract.md``).
    at
        Contract states and inputs held at these values (contract units), e.g. ``{"z": 10.0}``.
    inputs
        The contract inputs solved for (default the fin, ``delta_s``); others are held at
        ``at`` or 0. Inputs outside the contract keep their start values (``parameters``).
    states
        The non-contract outputs to bring to equilibrium; default every output with an
        initial-state parameter of its unit.
    name_map, mapping, parameters, map_key, parameters_key
        As for :func:`~cosim.plant.linearize.linearize_fmu`.
    tau
        Probe step of the derivative estimate [s].
    check
        Simulated time [s] over which the equilibrium is checked to hold.

    Raises
    ------
    InputError
        Bad names or values; an initial-state parameter missing; no equilibrium found (the
        message gives the largest derivative left).
    """
    from scipy.optimize import least_squares, root

    if not isinstance(fmu, FmuRef):
        where = source or Path(fmu).name
        if not Path(fmu).is_file():
            raise InputError(f"{where}: FMU file not found: {fmu}")
        fmu = locate_fmu(fmu, what=where)
    source = source or fmu.name
    tau = positive_number(tau, f"{source}: tau")
    check = positive_number(check, f"{source}: check")
    fixed = operating_point(at, source)
    free_inputs = [i for i in contract_names(inputs, CONTRACT_INPUTS, f"{source}: inputs") if i not in fixed]
    parameters = dict(parameters or {})
    description = fmu.description
    used = tuple(dict.fromkeys([FIN, *free_inputs, *(k for k in CONTRACT_INPUTS if k in fixed)]))
    mapping, signals = mapped_inputs(
        fmu,
        mapping,
        name_map=dict(name_map or {}),
        parameters=parameters,
        inputs=used,
        source=source,
        map_key=map_key,
        parameters_key=parameters_key,
    )
    initial = initial_state_signals(
        mapping, description, fmu.path, STATES, source, purpose="Trimming starts the plant at trial states by its initial-state parameters"
    )
    others = _other_states(description, mapping, states, source, fmu.name)
    variables = {v.name: v for v in description.modelVariables}

    # The state vector: the contract's, then the others (FMU units); the inputs: the contract's used.
    labels = [*STATES, *(name for name, _ in others)]
    outputs = [*(s for s in mapping.states), *(MappedSignal(name, name, 1.0) for name, _ in others)]
    starts = dict(initial) | {name: MappedSignal(name, parameter, 1.0) for name, parameter in others}
    input_signals = [signals[i] for i in used]
    n = len(labels)
    x0 = np.array([fixed.get(s, 0.0) for s in STATES] + [_start(variables[p], parameters) for _, p in others])
    u0 = np.array([fixed.get(i, 0.0) for i in used])
    base = {k: v for k, v in parameters.items() if k not in {s.name for s in starts.values()}}
    probe = PlantProbe(fmu, states=outputs, initial=starts, inputs=input_signals, parameters=base, start_time=start_time, source=source)
    warnings: list[str] = []
    try:
        y = probe.start(x0, u0, check=1e-6)
        # Simulation: the other states relax with the contract states put back each round,
        # until each moves by as much as in the round before (not at all, or at a constant rate:
        # a position that integrates a speed, which is held below).
        start_others = x0[len(STATES) :].copy()
        if others:
            h = 0.01
            moved = np.full(len(others), np.inf)
            for _ in range(round(_SETTLE / _ROUND)):
                end = probe.run(y, h=h, steps=round(_ROUND / h))[-1]
                previous = x0[len(STATES) :].copy()
                x0[len(STATES) :] = end[len(STATES) :]
                if not np.all(np.isfinite(x0)):
                    raise InputError(f"{source}: the plant's states became infinite or NaN while settling from its start values")
                y = probe.start(x0, u0)
                change = x0[len(STATES) :] - previous
                if np.all(np.abs(change - moved) <= 1e-6 * (1.0 + np.abs(previous))):
                    break  # a first guess: the root finding does the rest
                moved = change

        def derivative(x: np.ndarray, u: np.ndarray) -> np.ndarray:
            return probe.derivative(probe.start(x, u), tau)

        # Which states some derivative depends on (the others are not conditions), and which are unknowns.
        unknown_states = [k for k, s in enumerate(labels) if s not in fixed]
        step = 1e-6 * (1.0 + np.abs(x0))
        columns = {}
        for k in unknown_states:
            plus, minus = x0.copy(), x0.copy()
            plus[k] += step[k]
            minus[k] -= step[k]
            columns[k] = (derivative(plus, u0) - derivative(minus, u0)) / (2.0 * step[k])
        rows = list(range(n))
        while True:
            scale = max((float(np.abs(c[rows]).max(initial=0.0)) for c in columns.values()), default=0.0)
            idle = [k for k in columns if float(np.abs(columns[k][rows]).max(initial=0.0)) <= 1e-7 * scale + 1e-9]
            if not idle:
                break
            for k in idle:
                del columns[k]
                if k >= len(STATES):
                    rows.remove(k)  # not a condition: its derivative is whatever the others make it
        held_other = [k for k in range(len(STATES), n) if k not in rows]
        x0[held_other] = start_others[[k - len(STATES) for k in held_other]]  # where they started, not where they drifted
        held_contract = [k for k in unknown_states if k < len(STATES) and k not in columns]
        for k in held_contract:
            warnings.append(f"no derivative depends on {labels[k]}: it is held at {x0[k]:g} (fix it with at {labels[k]}=...)")
        solve_states = [k for k in unknown_states if k in columns]
        solve_inputs = [used.index(i) for i in free_inputs]

        def unpack(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            x, u = x0.copy(), u0.copy()
            x[solve_states] = z[: len(solve_states)]
            u[solve_inputs] = z[len(solve_states) :]
            return x, u

        def conditions(z: np.ndarray) -> np.ndarray:
            return derivative(*unpack(z))[rows]

        z0 = np.concatenate([x0[solve_states], u0[solve_inputs]])
        if len(z0) == len(rows):
            method = "root finding (scipy.optimize.root, Powell's hybrid method)"
            z = root(conditions, z0, method="hybr", options={"xtol": 1e-13}).x
        else:
            method = "least squares (scipy.optimize.least_squares)"
            z = least_squares(conditions, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15, x_scale="jac").x
        x, u = unpack(z)
        f = derivative(x, u)
        size = 1.0 + np.abs(x)
        worst = int(np.argmax(np.where(np.isin(np.arange(n), rows), np.abs(f) / size, 0.0)))
        if abs(f[worst]) > 1e-7 * size[worst] or not np.all(np.isfinite(f)):
            fixed_text = ", ".join(f"{k} = {v:g}" for k, v in fixed.items()) or "nothing fixed"
            raise InputError(
                f"{source}: no equilibrium found with {fixed_text}: {len(rows)} conditions in {len(z0)} unknowns, and at the "
                f"closest point the derivative of {labels[worst]} is still {f[worst]:.3g} per s "
                f"({', '.join(f'{labels[k]} {x[k]:.4g}' for k in solve_states)}; "
                f"{', '.join(f'{used[k]} {u[k]:.4g}' for k in solve_inputs) or 'no input free'}). Fix fewer states, free an "
                f"input (--input), or start elsewhere (--param sets the start values)"
            )
        # Simulation again: from the equilibrium, every state must stay put.
        h = min(0.01, check)
        steps = max(1, round(check / h))
        run = probe.run(probe.start(x, u, check=1e-6), h=h, steps=steps)
        drift = np.abs(run - x).max(axis=0)
    finally:
        probe.close()

    def value(k: int) -> float:
        return float(x[k])

    start_values = {starts[labels[k]].name: starts[labels[k]].scale * value(k) for k in range(n) if labels[k] in starts}
    start_values |= {signals[i].name: signals[i].scale * float(u[k]) for k, i in enumerate(used)}
    descriptions = {name: (variables[name].description or "") for name, _ in others}
    result = Trim(
        x={s: value(k) for k, s in enumerate(STATES)},
        u={i: float(u[k]) for k, i in enumerate(used)},
        other={labels[k]: value(k) for k in range(len(STATES), n) if k in rows},
        held={labels[k]: value(k) for k in held_other},
        start_values=start_values,
        descriptions=descriptions,
        residual={labels[k]: float(f[k]) for k in rows},
        drift={labels[k]: float(drift[k]) for k in rows},
        check=h * steps,
        evaluations=probe.evaluations,
        fmu=str(fmu.path),
        other_parameters=dict(others),
        fixed=dict(fixed),
        unknowns=len(z0),
        method=method,
        warnings=tuple(warnings),
        signals={FIN: (signals[FIN].name, signals[FIN].scale), **{m.contract: (m.name, m.scale) for m in mapping.states}},
    )
    return result


def _start(variable: Any, parameters: Mapping[str, Any]) -> float:
    """A parameter's value: given, or its start value (0 without one)."""
    if variable.name in parameters:
        return float(parameters[variable.name])
    try:
        value = float(variable.start) if variable.start is not None else 0.0
    except (TypeError, ValueError):
        value = 0.0
    return value if math.isfinite(value) else 0.0
