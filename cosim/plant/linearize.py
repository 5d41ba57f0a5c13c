"""Linear design model of a plant FMU, found by finite differences about a trim point.

A co-simulation FMU gives no derivatives, only its outputs after a step. For a plant whose
outputs are its states (the plant contract, ``docs/contract.md``: outputs ``w, q, theta, z``, initial-state parameters
``w0 .. z0``), the state derivative at (x, u) is estimated from two very short steps and the
Jacobians ``A = df/dx``, ``B = df/du`` by central differences:

.. math::

    f(x, u) \\approx \\frac{4\\,(y(\\tau) - y(0)) - (y(2\\tau) - y(0))}{2\\tau}
    = 2 D(\\tau) - D(2\\tau),\\qquad D(h) = \\frac{y(h) - y(0)}{h},

    A_{:,j} \\approx \\frac{f(x^* + \\epsilon e_j, u^*) - f(x^* - \\epsilon e_j, u^*)}{2\\epsilon},
    \\qquad B_{:,j} \\approx \\frac{f(x^*, u^* + \\epsilon e_j) - f(x^*, u^* - \\epsilon e_j)}{2\\epsilon}.

``D(h) = f + h x''/2 + h^2 x'''/6 + ...``, so the Richardson combination ``2 D(tau) - D(2 tau)``
cancels the O(tau) term and leaves ``-tau^2 x'''/3``. (The combination ``(4 D(tau) - D(2 tau))/3``
is the one for an O(h^2) leading error, such as a central difference; applied to the one-sided
D it leaves ``tau x''/3``.) The central difference in x and u removes every term that does not
depend on the perturbed variable, such as the net buoyancy of the nonlinear model, which makes
straight and level flight a trim point but not an equilibrium; ``f(x*, u*)`` is reported.

A state perturbation needs the FMU re-initialised with other initial-state parameters: fmi2Reset,
start values, initialisation (cheaper than a new instance; a new instance if fmi2Reset fails).
An input perturbation starts from the trim state: when the FMU can get and set its state, the
state after initialisation is saved once and restored for each input perturbation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.contract import DISTURBANCES, FIN, STATES
from cosim.control.controllability import Controllability, controllability
from cosim.errors import FMUError, InputError
from cosim.fmu.ref import FmuRef, locate_fmu
from cosim.numbers import positive_integer, positive_number
from cosim.plant.candidates import initial_names
from cosim.plant.differences import (
    DEFAULT_AMPLITUDES,
    DEFAULT_EPSILON,
    DEFAULT_HORIZON,
    DEFAULT_SAMPLES,
    DEFAULT_TAU,
    DEFAULT_TOLERANCE,
)
from cosim.plant.mapping import REAL_TYPES, MappedSignal, PlantMapping, resolve_plant_map, variable_unit
from cosim.plant.probe import PlantProbe
from cosim.plant.responses import InputModel, classify_input, grid_integrals, linear_range, predicted_range, state_errors, unchecked_input
from cosim.spelling import closest_hint

__all__ = [
    "DEFAULT_AMPLITUDES",
    "DEFAULT_EPSILON",
    "DEFAULT_HORIZON",
    "DEFAULT_SAMPLES",
    "DEFAULT_TAU",
    "DEFAULT_TOLERANCE",
    "Controllability",
    "Linearization",
    "controllability",
    "linearize_fmu",
]


CONTRACT_INPUTS = (FIN,) + DISTURBANCES


def _read_only(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Linearization:
    """``x' ~ f(x*, u*) + A (x - x*) + B (u - u*)`` of a plant FMU, in contract names and units.

    Attributes
    ----------
    A, B
        (n, n) and (n, m), read-only. A column of B is the probe steps' where
        ``x' = A x + B u`` predicts the input's response over the horizon; otherwise the one
        the identified input dynamics multiply (see ``input_models``).
    states, inputs
        Contract names of the rows/columns of A and the columns of B.
    x_trim, u_trim
        The trim point.
    f_trim
        The state derivative at the trim point (zero at an equilibrium).
    fmu
        The FMU file; ``fmu_sha256`` its hash.
    variables
        Contract name -> ``{"name": FMU name, "scale": FMU value per contract value}`` of every
        signal used (states, inputs, initial-state parameters).
    parameters
        Start values set on the FMU, by the FMU's names.
    method
        The difference scheme.
    perturbation
        How input perturbations start from the trim state: ``"fmu-state"`` (saved and
        restored with fmi2Get/SetFMUstate) or ``"reinitialise"``.
    reinitialisation
        How state perturbations restart the FMU: ``"fmi2Reset"`` or ``"new instance"``.
    tau, epsilon
        Probe step [s] and perturbation (contract units).
    evaluations
        Number of derivative evaluations (two doSteps each).
    warnings
        Things the caller should know (initial-state parameters in ``parameters`` overridden...).
    input_models
        How each input acts on the states, from its step responses over the horizon
        (:class:`~cosim.plant.responses.InputModel`): directly, or through a lag, a delay, a
        rate limit, or nothing the models explain.
    state_errors
        For each contract state, how far the response to a perturbation of its initial value
        strays from ``e^{A t}`` (a fraction of the peak response; NaN when not checked).
    horizon, horizon_requested
        How long the responses were checked [s], and how long they were measured (shorter
        where the free response leaves the linear model; 0 when not checked).
    sample_step, amplitudes, tolerance
        The responses' sampling step [s] and step amplitudes, and the largest deviation (a
        fraction of each state's peak response) that counts as predicted.
    """

    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    x_trim: np.ndarray
    u_trim: np.ndarray
    f_trim: np.ndarray
    fmu: str
    fmu_sha256: str
    variables: Mapping[str, Mapping[str, Any]]
    parameters: Mapping[str, Any]
    method: str
    perturbation: str
    reinitialisation: str
    tau: float
    epsilon: float
    evaluations: int
    warnings: tuple[str, ...] = field(default=())
    input_models: tuple[InputModel, ...] = field(default=())
    state_errors: np.ndarray = field(default_factory=lambda: np.full(len(STATES), np.nan))
    horizon: float = 0.0
    horizon_requested: float = 0.0
    sample_step: float = 0.0
    amplitudes: tuple[float, ...] = field(default=())
    tolerance: float = DEFAULT_TOLERANCE

    def __post_init__(self) -> None:
        for name in ("A", "B", "x_trim", "u_trim", "f_trim", "state_errors"):
            object.__setattr__(self, name, _read_only(getattr(self, name)))

    @property
    def predicts(self) -> bool:
        """Whether ``x' = A x + B u`` on these states predicts the plant's responses (within the
        tolerance, over the horizon checked): the condition for designing on it."""
        states_ok = bool(np.all(np.isnan(self.state_errors) | (self.state_errors <= self.tolerance)))
        return states_ok and all(m.predicts for m in self.input_models)

    def problems(self) -> list[str]:
        """Why ``x' = A x + B u`` does not predict the plant, one line each (empty when it does)."""
        lines = []
        for state, error in zip(STATES, self.state_errors):
            if error > self.tolerance:
                lines.append(
                    f"the response to a perturbation of the initial {state} strays from e^(A t) by {error:.1%} of its peak "
                    f"within {self.horizon:.3g} s (more than the tolerance {self.tolerance:.1%}): the plant has dynamics its "
                    f"outputs {', '.join(self.states)} do not show"
                )
        for model in self.input_models:
            if model.predicts:
                continue
            direct = model.fit("direct")
            deviation = direct.error if direct is not None else model.probe_error
            if model.kind == "unexplained":
                lines.append(f"{model.describe()}; x' = A x + B {model.input} deviates from the response by {deviation:.1%}")
            else:
                lines.append(
                    f"{model.describe()}, with B[:, {model.input}] = {_vector_text(model.B)}; without it x' = A x + B "
                    f"{model.input} deviates from the response by {deviation:.1%} of its peak within {self.horizon:.3g} s "
                    f"(more than the tolerance {self.tolerance:.1%}) even with the best-fitting B (the probe steps of tau = {self.tau:g} s "
                    f"give {_vector_text(model.probe_B)})"
                )
        return lines

    def refusal(self) -> str:
        """Why these A, B cannot be a design model, in one sentence (for :attr:`predicts` False)."""
        return f"x' = A x + B u on x = [{', '.join(self.states)}] does not predict the plant's responses: " + "; ".join(self.problems())

    def controllability(self, *, tol: float | None = None) -> Controllability:
        """:func:`controllability` of (A, B) (meaningful only where :attr:`predicts`)."""
        return controllability(self.A, self.B, tol=tol)

    def augmented(self) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]] | None:
        """The model with a state for each input's first-order lag, when every input acts
        directly or through a lag (and at least one through a lag): ``d_j' = (u_j - d_j) / T_j``,
        ``x' = A x + B d``; its (A, B) and state names. None otherwise."""
        lagged = [k for k, m in enumerate(self.input_models) if m.kind == "lag" and not m.predicts]
        if not lagged or any(not m.predicts and m.kind != "lag" for m in self.input_models):
            return None
        n, m = self.A.shape[0], self.B.shape[1]
        A = np.zeros((n + len(lagged), n + len(lagged)))
        B = np.zeros((n + len(lagged), m))
        A[:n, :n] = self.A
        for column in range(m):
            if column not in lagged:
                B[:n, column] = self.B[:, column]
        for extra, column in enumerate(lagged):
            T = self.input_models[column].parameter
            assert T is not None
            A[:n, n + extra] = self.B[:, column]
            A[n + extra, n + extra] = -1.0 / T
            B[n + extra, column] = 1.0 / T
        names = tuple(self.states) + tuple(f"{self.inputs[k]}_applied" for k in lagged)
        return A, B, names

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, floats, strings) for JSON and result metadata."""
        return {
            "source": "linearised from the plant FMU",
            "fmu": self.fmu,
            "fmu_sha256": self.fmu_sha256,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "states": list(self.states),
            "inputs": list(self.inputs),
            "trim": {
                "x": dict(zip(self.states, map(float, self.x_trim))),
                "u": dict(zip(self.inputs, map(float, self.u_trim))),
            },
            "f_trim": dict(zip(self.states, map(float, self.f_trim))),
            "variables": {k: dict(v) for k, v in self.variables.items()},
            "parameters": dict(self.parameters),
            "method": self.method,
            "perturbation": self.perturbation,
            "reinitialisation": self.reinitialisation,
            "tau": self.tau,
            "epsilon": self.epsilon,
            "evaluations": self.evaluations,
            "warnings": list(self.warnings),
            "predicts": self.predicts,
            "input_dynamics": {m.input: m.to_dict() for m in self.input_models},
            "validation": {
                "horizon": self.horizon,
                "horizon_requested": self.horizon_requested,
                "sample_step": self.sample_step,
                "amplitudes": list(self.amplitudes),
                "tolerance": self.tolerance,
                "state_errors": {s: (None if math.isnan(e) else float(e)) for s, e in zip(STATES, self.state_errors)},
            },
        }


def _vector_text(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"


# ---------------------------------------------------------------------------- argument checks


def contract_names(values: Sequence[str], allowed: Sequence[str], what: str) -> tuple[str, ...]:
    """``values`` checked to be distinct names among ``allowed``, at least one."""
    names = (values,) if isinstance(values, str) else tuple(values)
    problems = [
        f"{what}: {n!r} is not a contract name{closest_hint(n, allowed)}; expected one of {', '.join(allowed)}"
        for n in names
        if n not in allowed
    ]
    if not names:
        problems.append(f"{what}: expected at least one of {', '.join(allowed)}")
    if len(set(names)) != len(names):
        problems.append(f"{what}: names given twice in {list(names)}")
    if problems:
        raise InputError(problems)
    return names


def initial_state_signals(
    mapping: PlantMapping,
    description: Any,
    path: Path,
    states: Sequence[str],
    source: str,
    *,
    purpose: str = "Linearising perturbs each state by re-initialising the FMU at another initial state",
) -> dict[str, MappedSignal]:
    """The initial-state parameter of every contract state in ``states``: mapped, contract-named
    or found from the output's name (:func:`~cosim.plant.candidates.initial_names`) with the
    output's unit; an InputError naming the parameters to map, and why (``purpose``), if one
    is missing."""
    variables = {v.name: v for v in description.modelVariables}
    parameters = sorted(
        v.name
        for v in description.modelVariables
        if v.causality == "parameter" and v.type in REAL_TYPES and v.variability in ("fixed", "tunable")
    )
    settable = set(parameters)
    by_state = {s.contract: s for s in mapping.states}
    found: dict[str, MappedSignal] = {}
    missing: list[str] = []
    for state in states:
        key = f"{state}0"
        if key in mapping.initial_states:
            found[state] = mapping.initial_states[key]
            continue
        output = by_state[state]
        tried = list(dict.fromkeys([key, *initial_names(output.name)]))
        for candidate in tried:
            if candidate in settable and variable_unit(variables[candidate]) == variable_unit(variables[output.name]):
                # Same declared unit as the output, so the output's scale applies.
                found[state] = MappedSignal(key, candidate, output.scale)
                break
        else:
            missing.append(f"{state} (output {output.name}; tried {', '.join(tried[:3])}, ...{closest_hint(output.name, parameters)})")
    if missing:
        shown = ", ".join(parameters[:20]) + (f", ... ({len(parameters)} in all)" if len(parameters) > 20 else "")
        keys = ", ".join(f"{m.split()[0]}0" for m in missing)
        raise InputError(
            f"{source}: {path.name} has no initial-state parameter for {'; '.join(missing)}. {purpose}, "
            f"so every state needs the parameter that sets it: map them as {keys} (plant.map.{keys.split(',')[0]}: NAME, or --map {keys.split(',')[0]}=NAME). "
            f"Its Real parameters: {shown or 'none'}"
        )
    return found


def mapped_inputs(
    fmu: FmuRef,
    mapping: PlantMapping | None,
    *,
    name_map: Mapping[str, Any],
    parameters: Mapping[str, Any],
    inputs: Sequence[str],
    source: str,
    map_key: str,
    parameters_key: str,
) -> tuple[PlantMapping, dict[str, MappedSignal]]:
    """The plant map (``mapping``, or ``name_map`` resolved against the FMU) and the signal of each
    contract input in ``inputs``; an InputError for an input the map leaves unconnected."""
    if mapping is None:
        mapping = resolve_plant_map(
            fmu.description,
            fmu_name=fmu.name,
            name_map=name_map,
            parameters=parameters,
            source=source,
            with_disturbance=any(i in DISTURBANCES for i in inputs),
            map_key=map_key,
            parameters_key=parameters_key,
        )
    signals = {mapping.fin.contract: mapping.fin} | {s.contract: s for s in mapping.disturbances}
    missing = [i for i in inputs if i not in signals]
    if missing:
        raise InputError(f"{source}: inputs {', '.join(missing)} are unmapped (null in the map) and cannot be perturbed or set")
    return mapping, signals


def operating_point(at: Mapping[str, Any] | None, source: str) -> dict[str, float]:
    """``at`` (contract states and inputs -> values) checked: known names, finite numbers."""
    at = dict(at or {})
    unknown = [k for k in at if k not in STATES + CONTRACT_INPUTS]
    if unknown:
        raise InputError(
            [
                f"{source}: at: {k!r} is not a contract state or input{closest_hint(k, STATES + CONTRACT_INPUTS)}; expected one of "
                f"{', '.join(STATES + CONTRACT_INPUTS)}"
                for k in unknown
            ]
        )
    point: dict[str, float] = {}
    for key, value in at.items():
        try:
            point[key] = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{source}: at.{key}: expected a number but found {value!r}") from None
        if not math.isfinite(point[key]):
            raise InputError(f"{source}: at.{key}: expected a finite number but found {value!r}")
    return point


# ---------------------------------------------------------------------------- linearisation


def linearize_fmu(
    fmu: FmuRef | Path | str,
    *,
    inputs: Sequence[str] = (FIN,),
    states: Sequence[str] = STATES,
    initial_state_parameters: Mapping[str, str] | None = None,
    parameters: Mapping[str, Any] | None = None,
    at: Mapping[str, float] | None = None,
    name_map: Mapping[str, Any] | None = None,
    mapping: PlantMapping | None = None,
    tau: float = DEFAULT_TAU,
    epsilon: float = DEFAULT_EPSILON,
    horizon: float = DEFAULT_HORIZON,
    samples: int = DEFAULT_SAMPLES,
    amplitudes: Sequence[float] = DEFAULT_AMPLITUDES,
    tolerance: float = DEFAULT_TOLERANCE,
    use_fmu_state: bool | None = None,
    start_time: float = 0.0,
    source: str | None = None,
    map_key: str = "plant.map",
    parameters_key: str = "plant.parameters",
) -> Linearization:
    """Linearise a plant FMU about a trim point by finite differences of its state derivative.

    .. math::

        x' = f(x, u) \\approx f(x^*, u^*) + A (x - x^*) + B (u - u^*),\\qquad
        A = \\partial f / \\partial x,\\ B = \\partial f / \\partial u,

    with f from two probe steps of ``tau`` (Richardson, error O(tau^2)) and A, B by central
    differences of ``+-epsilon`` (see the module docstring).

    Parameters
    ----------
    fmu
        A Co-Simulation FMI 2.0 ``.fmu`` whose outputs are the contract states: its ref, or its
        path.
    inputs, states
        Contract names of the columns of B and the states of A (default ``delta_s`` and
        ``w, q, theta, z``); disturbance inputs ``F_w .. F_z`` may be added to ``inputs``.
    initial_state_parameters
        Contract state (``"w"`` or ``"w0"``) -> the FMU parameter that sets its initial value;
        the same as ``name_map["w0"]``. Unmapped, the contract name ``w0`` and the output name
        with a suffix (``heave_velocity_0``, ``..0``, ``.._start``) are tried.
    parameters
        Start values by the FMU's variable names (as ``plant.parameters``). Initial-state
        parameters among them are overridden by the trim point.
    at
        The trim point by contract name, states and inputs, in contract units (default 0).
    name_map
        Contract name -> FMU variable, exactly as ``plant.map``: a name, or ``{name: ...,
        unit: ...}`` / ``{name: ..., scale: ...}`` with FMU value = scale * contract value
        (pitch in degrees: ``{"theta": {"name": "pitch_deg", "unit": "deg"}}``). A and B come
        out in contract units; an initial-state parameter takes the scale of its output unless
        mapped with its own.
    mapping
        The map already resolved against this FMU (:func:`~cosim.plant.mapping.resolve_plant_map`
        with these ``parameters``), as a prepared scenario has it; instead of ``name_map`` and
        ``initial_state_parameters``.
    tau, epsilon
        Probe step [s] and perturbation (contract units); the defaults and their error budget
        are explained beside :data:`DEFAULT_TAU`.
    use_fmu_state
        Start input perturbations from a saved FMU state (True), by re-initialising (False), or
        whichever the FMU supports (None).
    start_time
        Time of the trim point.
    source
        Prefix of error messages (default the FMU's file name).
    map_key, parameters_key
        How messages name ``name_map`` and ``parameters``: the scenario keys by default; the
        command line passes ``--map`` and ``--param``.

    Returns
    -------
    Linearization

    Raises
    ------
    InputError
        Unknown or mis-typed names, a missing initial-state parameter, an initial-state
        parameter that does not set its output, ``use_fmu_state=True`` for an FMU that cannot
        get and set its state, bad tau or epsilon; all before the FMU is instantiated where
        the model description tells.
    FMUError
        An FMI call failed.
    """
    if not isinstance(fmu, FmuRef):
        where = source or Path(fmu).name
        if not Path(fmu).is_file():
            raise InputError(f"{where}: FMU file not found: {fmu}")
        fmu = locate_fmu(fmu, what=where)
    path = fmu.path
    source = source or path.name
    tau = positive_number(tau, f"{source}: tau")
    epsilon = positive_number(epsilon, f"{source}: epsilon")
    horizon = positive_number(horizon, f"{source}: horizon")
    samples = positive_integer(samples, f"{source}: samples")
    tolerance = positive_number(tolerance, f"{source}: tolerance")
    amplitudes = tuple(positive_number(a, f"{source}: amplitudes[{k}]") for k, a in enumerate(amplitudes))
    if not amplitudes:
        raise InputError(f"{source}: amplitudes: expected at least one step amplitude > 0")
    states = contract_names(states, STATES, f"{source}: states")
    inputs = contract_names(inputs, CONTRACT_INPUTS, f"{source}: inputs")
    trim = operating_point(at, source)

    raw_map = dict(name_map or {})
    for state, name in (initial_state_parameters or {}).items():
        key = state if state.endswith("0") else f"{state}0"
        if key[:-1] not in STATES:
            raise InputError(f"{source}: initial_state_parameters: {state!r} is not a contract state; expected one of {', '.join(STATES)}")
        raw_map[key] = name
    if mapping is not None and raw_map:
        raise TypeError("linearize_fmu: give mapping, or name_map and initial_state_parameters, not both")
    parameters = dict(parameters or {})
    description = fmu.description
    used_inputs = tuple(dict.fromkeys(inputs + tuple(k for k in CONTRACT_INPUTS if k in trim)))
    mapping, input_signals = mapped_inputs(
        fmu,
        mapping,
        name_map=raw_map,
        parameters=parameters,
        inputs=used_inputs,
        source=source,
        map_key=map_key,
        parameters_key=parameters_key,
    )
    state_signals = {s.contract: s for s in mapping.states}
    initial = initial_state_signals(mapping, description, path, states, source)
    # States outside ``states`` still start at the trim point, when the FMU lets us say so.
    for state in STATES:
        if state not in initial and f"{state}0" in mapping.initial_states:
            initial[state] = mapping.initial_states[f"{state}0"]

    unsettable = [k for k in trim if k in STATES and k not in initial and trim[k] != 0.0]
    if unsettable:
        raise InputError(
            f"{source}: at: {', '.join(unsettable)} cannot be set: map the initial-state parameter(s) "
            f"{', '.join(k + '0' for k in unsettable)} or linearise in these states too"
        )

    can_save = bool(description.coSimulation.canGetAndSetFMUstate)
    if use_fmu_state and not can_save:
        raise InputError(
            f"{source}: use_fmu_state: {path.name} does not declare canGetAndSetFMUstate; re-initialise instead "
            "(use_fmu_state=False or None)"
        )
    save = can_save if use_fmu_state is None else bool(use_fmu_state)

    warnings: list[str] = list(mapping.warnings)
    overridden = sorted(n for n in parameters if n in {s.name for s in initial.values()})
    if overridden:
        warnings.append(f"initial-state parameter(s) {', '.join(overridden)} in parameters are set from the trim point instead")
    base = {k: v for k, v in parameters.items() if k not in overridden}

    x_trim = np.array([trim.get(s, 0.0) for s in STATES])
    u_names = tuple(used_inputs)
    u_trim_all = np.array([trim.get(i, 0.0) for i in u_names])
    outputs = [state_signals[s] for s in STATES]
    index = {s: k for k, s in enumerate(STATES)}
    input_index = {i: k for k, i in enumerate(u_names)}
    probe = PlantProbe(
        fmu,
        states=outputs,
        initial=initial,
        inputs=[input_signals[i] for i in u_names],
        parameters=base,
        start_time=start_time,
        source=source,
    )
    validate = tuple(states) == STATES  # a subset of the states cannot predict responses the others take part in
    h = horizon / samples
    rows = [index[s] for s in states]
    A = np.zeros((len(states), len(states)))
    B = np.zeros((len(states), len(inputs)))
    B_2tau = np.zeros_like(B)
    input_responses = np.zeros((len(inputs), len(amplitudes), samples + 1, len(STATES)))
    state_responses = np.zeros((len(STATES), samples + 1, len(STATES)))
    free = np.zeros((samples + 1, len(STATES)))

    def stepped(u: np.ndarray) -> np.ndarray:
        """From the trim state with the inputs stepped to u at the start: the states read."""
        if saved is not None:
            return probe.restore(saved, u)
        return probe.start_then_set(x_trim, u_trim_all, u)

    saved = None
    try:
        y0 = probe.start(x_trim, u_trim_all, check=epsilon)
        if save:
            try:
                saved = probe.save()
            except FMUError as error:
                if use_fmu_state:
                    raise
                # Declared but refused: re-initialising gives the same numbers, only slower.
                save = False
                warnings.append(f"fmi2GetFMUstate failed ({error}); input perturbations re-initialise instead")
        f_trim = probe.derivative(y0, tau)
        # Inputs first, while the saved trim state belongs to the current instance. Each is a
        # step from the trim state (never a start value, which a plant's actuator would start
        # settled at, hiding its dynamics).
        for column, name in enumerate(inputs):
            for target, probe_tau in ((B, tau), (B_2tau, 2.0 * tau)):
                plus, minus = u_trim_all.copy(), u_trim_all.copy()
                plus[input_index[name]] += epsilon
                minus[input_index[name]] -= epsilon
                difference = probe.derivative(stepped(plus), probe_tau) - probe.derivative(stepped(minus), probe_tau)
                target[:, column] = difference[rows] / (2.0 * epsilon)
            if validate:
                for a, amplitude in enumerate(amplitudes):
                    plus, minus = u_trim_all.copy(), u_trim_all.copy()
                    plus[input_index[name]] += amplitude
                    minus[input_index[name]] -= amplitude
                    up = probe.run(stepped(plus), h=h, steps=samples)
                    down = probe.run(stepped(minus), h=h, steps=samples)
                    input_responses[column, a] = (up - down) / (2.0 * amplitude)
        if validate:
            free = probe.run(stepped(u_trim_all), h=h, steps=samples)
        if saved is not None:
            probe.free(saved)
            saved = None
        for column, state in enumerate(states):
            plus, minus = x_trim.copy(), x_trim.copy()
            plus[index[state]] += epsilon
            minus[index[state]] -= epsilon
            difference = probe.derivative(probe.start(plus, u_trim_all, check=epsilon), tau) - probe.derivative(
                probe.start(minus, u_trim_all, check=epsilon), tau
            )
            A[:, column] = difference[rows] / (2.0 * epsilon)
        if validate:
            amplitude = min(amplitudes)
            for j in range(len(STATES)):
                plus, minus = x_trim.copy(), x_trim.copy()
                plus[j] += amplitude
                minus[j] -= amplitude
                up = probe.run(probe.start(plus, u_trim_all), h=h, steps=samples)
                down = probe.run(probe.start(minus, u_trim_all), h=h, steps=samples)
                state_responses[j] = (up - down) / (2.0 * amplitude)
    finally:
        if saved is not None:
            try:
                probe.free(saved)
            except FMUError:
                pass  # the instance is freed next, and its states with it
        probe.close()

    if validate:
        integrals = grid_integrals(A, h=h, steps=samples)
        valid = linear_range(free, x=x_trim, f=f_trim, integrals=integrals, tolerance=tolerance)
        if valid < samples:
            # Away from an equilibrium a nonlinear plant drifts out of the range of its
            # linearisation: the responses count as long as the free and the state responses
            # follow the linear model (the latter within half the tolerance, leaving the other
            # half to the inputs).
            valid = min(valid, predicted_range(state_responses[:, : valid + 1], integrals, limit=tolerance / 2.0))
            warnings.append(
                f"the responses are checked over {valid * h:.3g} s, not {horizon:g} s: after that the plant drifts out of "
                f"its linear model (the trim point is not an equilibrium: x'(x*, u*) != 0; cosim trim finds one)"
            )
        errors = state_errors(state_responses[:, : valid + 1], integrals)
        models = tuple(
            classify_input(
                name,
                A=A,
                h=h,
                responses=input_responses[column, :, : valid + 1],
                amplitudes=amplitudes,
                probe_B=B[:, column],
                probe_B_2tau=B_2tau[:, column],
                tolerance=tolerance,
                integrals=integrals,
            )
            for column, name in enumerate(inputs)
        )
        checked = valid * h
        warnings += [
            f"the response to steps of {m.input} of {m.amplitude:g} strays from the linear model by {m.amplitude_error:.1%} of its "
            f"peak within {checked:.3g} s, and no rate limit explains it: the plant is nonlinear at that amplitude (the "
            f"model holds for smaller steps)"
            for m in models
            if m.amplitude is not None
        ]
    else:
        warnings.append("the responses over a horizon are checked only when all four states are linearised")
        errors = np.full(len(STATES), np.nan)
        models = tuple(unchecked_input(name, probe_B=B[:, column], probe_B_2tau=B_2tau[:, column]) for column, name in enumerate(inputs))
        checked = 0.0

    variables = {s.contract: {"name": s.name, "scale": s.scale} for s in outputs if s.contract in states}
    variables |= {i: {"name": input_signals[i].name, "scale": input_signals[i].scale} for i in u_names}
    variables |= {f"{s}0": {"name": sig.name, "scale": sig.scale} for s, sig in initial.items()}
    return Linearization(
        A=A,
        B=np.column_stack([m.B for m in models]),
        states=states,
        inputs=inputs,
        x_trim=x_trim[rows],
        u_trim=np.array([trim.get(i, 0.0) for i in inputs]),
        f_trim=f_trim[rows],
        fmu=str(path),
        fmu_sha256=fmu.sha256,
        variables=variables,
        parameters=dict(base),
        method="central differences of a Richardson-extrapolated derivative 2 D(tau) - D(2 tau)",
        perturbation="fmu-state" if save else "reinitialise",
        reinitialisation=probe.reinitialisation,
        tau=tau,
        epsilon=epsilon,
        evaluations=probe.evaluations,
        warnings=tuple(warnings),
        input_models=models,
        state_errors=errors,
        horizon=checked,
        horizon_requested=horizon if validate else 0.0,
        sample_step=h,
        amplitudes=tuple(amplitudes),
        tolerance=tolerance,
    )
