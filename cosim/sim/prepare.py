"""A scenario prepared for running: controller and observer designed, FMUs located and mapped.

:func:`prepare` does everything that can fail on bad input (design synthesis, FMU files and
variable names) without instantiating an FMU, so ``cosim validate`` and the batch runner can
refuse a scenario before anything runs; :mod:`cosim.sim.closed_loop` then runs it. A
:class:`DesignCache` passed to :func:`prepare` remembers designs by their inputs, so that a batch
of thousands of runs designs each distinct controller and observer once.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from cosim.contract import DEPTH_ROW, DISTURBANCES, FIN_APPLIED, REFERENCE, STATES, UNITS, exosystem_states
from cosim.control.bias_observer import BiasObserver, design_bias_observer
from cosim.control.law import LawSpec
from cosim.control.observer import (
    DiscreteObserver,
    discrete_kalman_observer,
    discrete_observer_from_poles,
    observer_gain,
    zoh_observer,
)
from cosim.control.plugins import ControllerContext, FactoryRef, load_controller, signal_names
from cosim.control.synthesis import Design, design_lqr, design_odrc, design_regulator
from cosim.control.tracking import Feedforward, bias_feedforward, integral_model, reference_feedforward
from cosim.errors import InputError
from cosim.fmu.ref import FmuRef, locate_fmu
from cosim.numbers import is_number
from cosim.plant.mapping import ControllerMapping, PlantMapping, resolve_controller_map, resolve_plant_map
from cosim.scenario.model import ControllerSpec, DesignModelSpec, DisturbanceSpec, PlantSpec, Scenario
from cosim.sim.result_size import size_problem
from cosim.spelling import closest_hint
from cosim.waves.loads import VEHICLE_KEYS, VehicleLoads, load_rows, remus_vehicle
from cosim.waves.wave_fmu import wave_fmu_for

if TYPE_CHECKING:
    from cosim.sim.loop import ClosedLoop

__all__ = ["DesignCache", "Exosystem", "FmuController", "Law", "Locator", "Prepared", "PythonController", "prepare"]

#: Finds an FMU by what a scenario names: :func:`cosim.fmu.ref.locate_fmu`, or a batch's cache.
Locator = Callable[..., FmuRef]


_T = TypeVar("_T")


def _frozen(value: Any) -> Any:
    """A hashable stand-in for a design input that is equal exactly when the input is: arrays by
    shape, type and bytes, mappings and sequences by their items, dataclasses by their fields."""
    if isinstance(value, np.ndarray):
        return ("array", value.shape, value.dtype.str, value.tobytes())
    if isinstance(value, Mapping):
        return ("mapping", tuple(sorted(((str(k), _frozen(v)) for k, v in value.items()), key=lambda item: item[0])))
    if isinstance(value, (list, tuple)):
        return ("sequence", tuple(_frozen(v) for v in value))
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (type(value).__name__, tuple(_frozen(getattr(value, f.name)) for f in dataclasses.fields(value)))
    if isinstance(value, Path):
        return ("path", str(value))
    return (type(value).__name__, value)


class DesignCache:
    """Designs, observers and design models remembered by their inputs.

    The runs of a batch mostly differ in what is not designed (a wave phase, an initial state), so
    thousands of runs share a few designs: each distinct one is computed once, and a design that
    fails fails once, with the same message for every run that needs it.
    """

    def __init__(self) -> None:
        self._done: dict[Any, tuple[bool, Any]] = {}
        self.computed = 0  # how many distinct inputs were designed (for tests and benchmarks)

    def get(self, key: tuple[Any, ...], compute: Callable[[], _T], *, remember_errors: bool = True) -> _T:
        """``compute()``, or its remembered result (or InputError) for the same ``key``."""
        frozen = _frozen(key)
        if frozen in self._done:
            ok, value = self._done[frozen]
            if ok:
                return value
            raise InputError(value)
        self.computed += 1
        try:
            result = compute()
        except InputError as error:
            if remember_errors:
                self._done[frozen] = (False, error.problems)
            raise
        self._done[frozen] = (True, result)
        return result


@dataclass(frozen=True)
class Exosystem:
    """G, H, xi0 of a disturbance, explicit or built from a sea state, and where they came from."""

    G: np.ndarray
    H: np.ndarray
    xi0: np.ndarray
    record: dict[str, Any] = field(default_factory=dict)  # the sea state's components, for the metadata
    design: tuple[np.ndarray, np.ndarray] | None = None  # G, H to design on, if not G, H (spectrum.design_components)

    @property
    def designed_on(self) -> tuple[np.ndarray, np.ndarray]:
        """The G, H a controller and observer designed for this sea use."""
        return self.design if self.design is not None else (self.G, self.H)


@dataclass(frozen=True)
class PythonController:
    """A ``type: python`` controller: its factory, the context it is made with, the signals it
    reports. The object itself is made again for each run, in the run's process."""

    factory: FactoryRef
    context: ControllerContext
    signals: tuple[str, ...]


@dataclass(frozen=True)
class FmuController:
    """A ``type: fmu`` controller: its FMU and how the contract signals meet its variables."""

    fmu: FmuRef
    mapping: ControllerMapping


@dataclass
class Prepared:
    """A scenario checked and designed, ready to run."""

    scenario: Scenario
    plant: FmuRef
    waves: FmuRef | None
    plant_map: PlantMapping
    exosystem: Exosystem | None
    design: Design | None
    design_model: dict[str, Any]
    observer: DiscreteObserver | None
    wave_info: dict[str, Any] = field(default_factory=dict)
    design_plant: tuple[np.ndarray, np.ndarray] | None = None  # the design model's A, B
    plugin: PythonController | FmuController | None = None  # a controller of one's own
    law: Law | None = None  # a designed controller's law, when more than the plain state feedback

    @property
    def source(self) -> str:
        return self.scenario.source

    @functools.cached_property
    def loop(self) -> ClosedLoop:
        """The closed loop this scenario runs: blocks, connections, recorded columns
        (:func:`cosim.sim.loop.describe_loop`)."""
        from cosim.sim.loop import describe_loop

        return describe_loop(self)

    @property
    def columns(self) -> list[str]:
        """Every signal the run records, in the result's standard order (``time`` not included)."""
        return self.loop.columns

    @functools.cached_property
    def applied_fin(self) -> str | None:
        """The plant FMU's output of the fin it applies (:data:`~cosim.contract.FIN_APPLIED`, a
        Real in rad or without a unit), recorded as ``delta_s_applied``; None: it reports none."""
        for variable in self.plant.description.modelVariables:
            if variable.name == FIN_APPLIED and variable.causality == "output" and variable.type in ("Real", "Float64"):
                return variable.name if (variable.unit or "rad") == "rad" else None
        return None

    @property
    def estimates(self) -> int:
        """How many observer states the control law reads (0: no observer in the loop)."""
        if self.design is None or self.observer is None or self.scenario.controller.feedforward != "observer":
            return 0
        return int(self.design.K_xi.shape[1])

    @property
    def written_columns(self) -> list[str]:
        """The result's columns: ``time``, then ``output.signals`` (default all of :attr:`columns`)."""
        return ["time", *(self.scenario.output.signals or self.columns)]


def _exosystem(disturbance: DisturbanceSpec, source: str, key: str = "disturbance") -> Exosystem:
    """G, H, xi0 of a disturbance block, explicit or built from a sea state."""
    if disturbance.sea_state is None:
        assert disturbance.G is not None and disturbance.H is not None
        xi0 = disturbance.xi0 if disturbance.xi0 is not None else np.zeros(disturbance.G.shape[0])  # a design-only sea
        return Exosystem(disturbance.G, disturbance.H, xi0)
    from cosim.waves.sea_state import design_exosystem, exosystem_from_sea_state

    try:
        exo = exosystem_from_sea_state(
            disturbance.sea_state,
            depth=disturbance.depth,
            speed=disturbance.speed,
            heading=disturbance.heading,
            where=f"{key}.spectrum",
        )
    except InputError as error:
        raise InputError([f"{source}: {p}" for p in error.problems]) from None
    design = design_exosystem(disturbance.sea_state, exo)
    if design is exo:
        return Exosystem(exo.G, exo.H, exo.xi0, {"exosystem": exo.to_dict()})
    return Exosystem(exo.G, exo.H, exo.xi0, {"exosystem": exo.to_dict(), "design_exosystem": design.to_dict()}, (design.G, design.H))


def _vehicle(scenario: Scenario, plant_fmu: FmuRef) -> tuple[VehicleLoads, dict[str, str]]:
    """The hull the wave loads act on, and where each value came from: ``plant.vehicle`` (a
    number, or an FMU parameter's value by name), else the REMUS coefficients'."""
    source = scenario.source
    remus = remus_vehicle()
    starts = {v.name: v for v in plant_fmu.description.modelVariables}
    values, origins, problems = {}, {}, []
    for key in VEHICLE_KEYS:
        given = scenario.plant.vehicle.get(key)
        if given is None:
            values[key], origins[key] = getattr(remus, key), "the REMUS coefficients"
            continue
        if isinstance(given, str):
            variable = starts.get(given)
            value = scenario.plant.parameters.get(given, variable.start if variable is not None else None)
            try:  # FMPy gives a start value as written in the model description
                value = float(value) if isinstance(value, str) else value
            except ValueError:
                pass
            if variable is None or variable.causality != "parameter" or not is_number(value):
                hint = closest_hint(given, [n for n, v in starts.items() if v.causality == "parameter"])
                problems.append(f"{source}: plant.vehicle.{key}: {plant_fmu.name} has no numeric parameter {given!r}{hint}")
                continue
            values[key], origins[key] = float(value), f"{plant_fmu.name}'s parameter {given}"
        else:
            values[key], origins[key] = float(given), "plant.vehicle"
    if "volume" in values and not values["volume"] > 0.0:
        problems.append(f"{source}: plant.vehicle.volume: expected a displaced volume > 0 m3, found {values['volume']!r}")
    if problems:
        raise InputError(problems)
    return VehicleLoads(**values), origins


def _wave_loads(scenario: Scenario, plant_fmu: FmuRef, plant_map: PlantMapping) -> dict[str, Any]:
    """The rows of the inputs that take a wave load (:mod:`cosim.waves.loads`), added to the
    plant map's disturbance matrix; their record for the metadata."""
    disturbance = scenario.disturbance
    sea = disturbance.sea_state if disturbance is not None else None
    if sea is None or sea.gains is not None:
        name = next(iter(plant_map.loads))
        raise InputError(
            f"{scenario.source}: plant.disturbance_inputs.{name}: a wave load in newtons comes from the water's motion, which "
            "only a sea state with force_model: long_wave describes; expected disturbance.spectrum.force_model: long_wave"
        )
    vehicle, origins = _vehicle(scenario, plant_fmu)
    factors = {name: factor for name, (_, factor) in plant_map.loads.items()}
    rows = load_rows({name: load for name, (load, _) in plant_map.loads.items()}, vehicle, factors=factors)
    plant_map.disturbance_matrix.update(rows)
    return {
        "vehicle": {**vars(vehicle), "from": origins},
        "inputs": {name: {"load": load, "row": rows[name]} for name, (load, _) in plant_map.loads.items()},
    }


def _design_model(
    model: DesignModelSpec, plant: PlantSpec, plant_fmu: FmuRef, plant_map: PlantMapping, source: str
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """A, B for the synthesis and a record of where they came from (``plant_map``: the plant's
    map, resolved once for the run and the linearisation)."""
    if model.model == "matrices":
        assert model.A is not None and model.B is not None
        return np.array(model.A), np.array(model.B), {"source": "scenario A, B"}
    from cosim.plant.design_models import paper_model, remus_model

    if model.model == "paper":
        A, B = paper_model()
        return A, B, {"source": "paper eq. 31"}
    if model.model == "linearize":
        from cosim.plant.linearize import DEFAULT_EPSILON, DEFAULT_TAU, linearize_fmu

        found = linearize_fmu(
            plant_fmu,
            parameters=plant.parameters,
            mapping=plant_map,
            at=model.at,
            tau=model.tau if model.tau is not None else DEFAULT_TAU,
            epsilon=model.epsilon if model.epsilon is not None else DEFAULT_EPSILON,
            source=f"{source}: controller.design_model",
        )
        if not found.predicts:
            # A design on B that does not predict the plant fails later, far from the cause.
            def rows(M: np.ndarray) -> str:
                return "[" + ", ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]" for row in M) + "]"

            raise InputError(
                f"{source}: controller.design_model: model: linearize: {found.refusal()}. The design model x = [w, q, theta, z] "
                f"has no state for the input's dynamics; to design with them neglected, give the matrices instead: "
                f"controller.design_model: {{A: {rows(found.A)}, B: {rows(found.B)}}} (cosim linearize {plant_fmu.name} "
                f"prints them with the fits)"
            )
        record = {**found.to_dict(), "source": f"linearised from the plant FMU {plant_fmu.name}"}
        return np.array(found.A), np.array(found.B), record
    speed, speed_from = model.u, "controller.design_model.u"
    if speed is None:
        # No speed given: the plant's own forward speed, if it has one by the contract's name.
        variable = next((v for v in plant_fmu.description.modelVariables if v.name == "u"), None)
        if "u" in plant.parameters:
            speed, speed_from = float(plant.parameters["u"]), "plant.parameters.u"
        elif variable is not None and variable.start is not None:
            speed, speed_from = float(variable.start), f"the start value of {plant_fmu.name}'s u"
        else:
            raise InputError(
                f"{source}: controller.design_model.u: model: remus linearises the coefficients at a forward speed, and "
                f"the plant FMU {plant_fmu.name} has no variable u to take it from; expected controller.design_model.u "
                f"(the plant's forward speed in m/s, e.g. u: 1.54)"
            )
    A, B = remus_model(u=speed, coefficients=model.coefficients)
    origin = str(model.coefficients) if model.coefficients is not None else "REMUS coefficients (Prestero 2001)"
    return A, B, {"source": f"linearised from {origin} at u = {speed} m/s", "u": speed, "u_from": speed_from}


def _synthesise(controller: ControllerSpec, A: np.ndarray, B: np.ndarray, G: np.ndarray | None, H: np.ndarray | None) -> Design:
    """The design of a designed type; with ``controller.integral``, on the model augmented with the
    depth error's integral (:func:`cosim.control.tracking.integral_model`): its K is then ``[K, k_i]``."""
    assert controller.alpha is not None and controller.Q is not None  # a designed type always has them (defaults)
    Q, C = controller.Q, np.array([DEPTH_ROW])
    if controller.integral is not None:
        A, B, Q = integral_model(A, B, Q, weight=controller.integral.weight)
        H = None if H is None else np.vstack([H, np.zeros((1, H.shape[1]))])
        C = np.hstack([C, np.zeros((1, 1))])
    common: dict[str, Any] = {"alpha": controller.alpha, "G": G, "H": H}
    if controller.type == "lqr":
        return design_lqr(A, B, Q, controller.R, **common)
    if controller.type == "odrc":
        return design_odrc(A, B, Q, controller.R, **common)
    return design_regulator(A, B, Q, controller.R, C=C, **common)


@dataclass(frozen=True, eq=False)
class Law:
    """A designed controller's law with its tracking parts (:class:`cosim.control.law.LawSpec`):
    the reference and bias feedforwards it uses and the bias observer that feeds the latter."""

    spec: LawSpec
    reference: Feedforward | None
    bias: Feedforward | None
    bias_observer: BiasObserver | None

    def to_dict(self) -> dict[str, Any]:
        spec = self.spec
        record: dict[str, Any] = {
            "K": np.ravel(spec.K).tolist(),
            "k_i": spec.k_i,
            "anti_windup": spec.feedforward_mode,
            "integral_anti_windup": spec.integral_mode if spec.k_i else None,
            "fin_rate_limit": spec.rate,
        }
        if self.reference is not None:
            record["reference_feedforward"] = self.reference.to_dict()
        if self.bias is not None:
            record["bias_feedforward"] = self.bias.to_dict()
        if self.bias_observer is not None:
            record["bias_observer"] = self.bias_observer.to_dict()
        return record


def _law(scenario: Scenario, design: Design, design_plant: tuple[np.ndarray, np.ndarray], taken: tuple[bool, ...] | None) -> Law | None:
    """The law of a designed controller, when it is more than the plain saturated state feedback:
    a reference to track, integral action, anti-windup, a fin rate limit or a bias estimate."""
    controller = scenario.controller
    if not (
        scenario.reference is not None
        or controller.integral is not None
        or controller.anti_windup != "none"
        or controller.fin_rate_limit is not None
        or controller.bias_estimate is not None
    ):
        return None
    A, B = design_plant
    K = design.K[:, :4]
    k_i = float(design.K[0, 4]) if controller.integral is not None else 0.0
    n_ff = design.K_xi.shape[1] if controller.feedforward != "none" else 0
    tracking: list[np.ndarray] = []
    reference = bias = observer = None
    if scenario.reference is not None:
        reference = reference_feedforward(A, B, K)
        tracking.append(reference.K_w.ravel())
    if controller.bias_estimate is not None:
        bias = bias_feedforward(A, B, K)
        tracking.append(bias.K_w.ravel())
        noise = controller.bias_estimate
        observer = design_bias_observer(
            A,
            B,
            h=scenario.time.step,
            process_noise=noise.process_noise,
            bias_noise=noise.bias_noise,
            measurement_noise=noise.measurement_noise,
            taken=taken,
        )
    integral = controller.integral
    spec = LawSpec(
        K=K.ravel().copy(),
        K_ff=np.ravel(design.K_xi)[:n_ff].copy(),
        K_track=np.concatenate(tracking) if tracking else np.zeros(0),
        k_i=k_i,
        limit=controller.fin_limit,
        rate=controller.fin_rate_limit,
        h=scenario.time.step,
        feedforward_mode=controller.anti_windup,
        integral_mode="none" if integral is None else integral.anti_windup,
        tracking_time=controller.tracking_time
        if integral is None or controller.anti_windup == "back_calculation"
        else integral.tracking_time,
        reference_index=0 if reference is not None else None,
    )
    return Law(spec, reference, bias, observer)


def _observer(controller: ControllerSpec, G: np.ndarray, H: np.ndarray, h: float) -> DiscreteObserver | None:
    spec = controller.observer
    if controller.type not in ("odrc", "regulator") or spec is None or spec.kind == "ideal":
        return None
    if spec.kind == "kalman":
        nxi, p = G.shape[0], H.shape[0]
        W, V = spec.process_noise, spec.measurement_noise
        # A scalar covariance means a multiple of the identity.
        W = np.eye(nxi) * W if isinstance(W, (int, float)) else np.array(W, dtype=float)
        V = np.eye(p) * V if isinstance(V, (int, float)) else np.array(V, dtype=float)
        return discrete_kalman_observer(G, H, h=h, process_noise=W, measurement_noise=V)
    if spec.method == "zoh":
        return zoh_observer(G, H, observer_gain(G, H, list(spec.poles)), h=h)
    return discrete_observer_from_poles(G, H, list(spec.poles), h=h)


def _python_controller(scenario: Scenario, design_plant: tuple[np.ndarray, np.ndarray], designed_for: Exosystem | None) -> PythonController:
    """The context of a ``type: python`` controller, and the controller made once from it: its
    file imports, its factory runs and returns a controller (``cosim validate`` says so now, not
    the run)."""
    controller = scenario.controller
    assert controller.factory is not None
    A, B = design_plant
    G, H = (None, None) if designed_for is None else designed_for.designed_on
    # A design on some of the sea's components has no initial state of its own.
    xi0 = None if designed_for is None or designed_for.design is not None else designed_for.xi0
    context = ControllerContext(
        h=scenario.time.step,
        start=scenario.time.start,
        stop=scenario.time.stop,
        A=A,
        B=B,
        G=G,
        H=H,
        xi0=xi0,
        fin_limit=controller.fin_limit,
        Q=controller.Q,
        R=controller.R,
        alpha=controller.alpha,
    )
    try:
        made = load_controller(controller.factory, context)
    except InputError as error:
        raise InputError([f"{scenario.source}: {p}" for p in error.problems]) from None
    return PythonController(controller.factory, context, signal_names(made) or ())


def _remembered_python_controller(
    scenario: Scenario, design_plant: tuple[np.ndarray, np.ndarray], designed_for: Exosystem | None, cache: DesignCache
) -> PythonController:
    """:func:`_python_controller`, once per distinct factory (its file's content), parameters and
    context in a batch; its messages name the scenario, so a failure is not remembered."""
    controller, time = scenario.controller, scenario.time
    key: tuple[Any, ...] = ("python controller", controller.factory, design_plant, designed_for, controller.fin_limit)
    key += (controller.Q, controller.R, controller.alpha, time.start, time.stop, time.step)
    return cache.get(key, partial(_python_controller, scenario, design_plant, designed_for), remember_errors=False)


def _fmu_controller(scenario: Scenario, locate: Locator, exosystem: Exosystem | None) -> FmuController:
    """A ``type: fmu`` controller: its FMU located and its map checked (the contract signals it
    takes from the loop, the fin command it gives)."""
    controller = scenario.controller
    assert controller.fmu is not None
    fmu = locate(controller.fmu, what=f"{scenario.source}: controller.fmu")
    candidates: dict[str, str | None] = {name: UNITS[name] for name in STATES}
    if exosystem is not None:
        candidates.update({name: UNITS[name] for name in DISTURBANCES})
        candidates.update(dict.fromkeys(exosystem_states(exosystem.G.shape[0])))
    if scenario.reference is not None:
        candidates[REFERENCE] = UNITS[REFERENCE]
    mapping = resolve_controller_map(
        fmu.description,
        fmu_name=fmu.name,
        name_map=controller.name_map,
        parameters=controller.parameters,
        candidates=candidates,
        source=scenario.source,
    )
    return FmuController(fmu, mapping)


def prepare(scenario: Scenario, *, locate: Locator = locate_fmu, designs: DesignCache | None = None) -> Prepared:
    """Design the controller and observer and locate the FMUs; no FMU is instantiated.

    Parameters
    ----------
    scenario
        From :func:`cosim.scenario.load_scenario`.
    locate
        How FMU references become :class:`~cosim.fmu.ref.FmuRef` (a batch passes a cache, so
        that each distinct FMU is read and hashed once).
    designs
        Designs already made for other scenarios (a batch passes one for all its runs); None
        designs everything afresh.

    Raises
    ------
    InputError
        Anything that makes the scenario unrunnable, each line naming the file and the key.
    """
    source = scenario.source
    controller = scenario.controller
    exosystem = _exosystem(scenario.disturbance, source) if scenario.disturbance is not None else None
    wave_info = dict(exosystem.record) if exosystem is not None else {}
    # The controller may be designed for another sea than the one it meets (a mismatch study).
    designed_for = exosystem
    if controller.designed_for_other_sea:
        other = controller.design_disturbance
        designed_for = _exosystem(other, source, "controller.design_disturbance") if other is not None else None
        wave_info["design_exosystem"] = (
            designed_for.record.get("design_exosystem", designed_for.record.get("exosystem"))
            if designed_for and designed_for.record
            else (None if designed_for is None else {"G": designed_for.G.tolist(), "H": designed_for.H.tolist()})
        )
    plant_fmu = locate(scenario.plant.fmu, what=f"{source}: plant.fmu")
    plant_map = resolve_plant_map(
        plant_fmu.description,
        fmu_name=plant_fmu.name,
        name_map=scenario.plant.name_map,
        parameters=scenario.plant.parameters,
        disturbance_inputs=scenario.plant.disturbance_inputs,
        source=source,
        with_disturbance=exosystem is not None,
    )
    if plant_map.loads:
        wave_info["loads"] = _wave_loads(scenario, plant_fmu, plant_map)
    G, H = designed_for.designed_on if designed_for is not None else (None, None)
    if designed_for is not None and designed_for.design is not None and controller.feedforward == "ideal":
        raise InputError(
            f"{source}: disturbance.spectrum.design_components: the ideal feedforward reads the true state of the whole "
            "sea, which a design on some of its components cannot use; give the observer poles or kalman"
        )
    design = observer = law = None
    plugin: PythonController | FmuController | None = None
    model_info: dict[str, Any] = {}
    design_plant = None
    cache = designs if designs is not None else DesignCache()
    try:
        if controller.design_model is not None:  # a designed controller's, or a plug-in's context
            spec = controller.design_model
            assert spec is not None
            # A linearisation depends on the plant FMU and its start values and map too; its
            # messages name the scenario, so a failure is not remembered for other runs.
            plant_inputs: tuple[Any, ...] = ()
            if spec.model == "linearize":
                plant_inputs = (plant_fmu.sha256, scenario.plant.parameters, scenario.plant.name_map)
            elif spec.model == "remus" and spec.u is None:  # the speed is the plant's
                plant_inputs = (plant_fmu.sha256, scenario.plant.parameters.get("u"))
            A, B, model_info = cache.get(
                ("design model", spec, plant_inputs),
                partial(_design_model, spec, scenario.plant, plant_fmu, plant_map, source),
                remember_errors=False,
            )
            design_plant = (A, B)
        if controller.designed:
            assert design_plant is not None
            A, B = design_plant
            # The integral's weight augments the design model: a design of its own.
            integral_weight = None if controller.integral is None else controller.integral.weight
            synthesis = (controller.type, controller.alpha, controller.Q, controller.R, integral_weight)
            design = cache.get(("design", synthesis, A, B, G, H), partial(_synthesise, controller, A, B, G, H))
            if G is not None and H is not None:
                observer = cache.get(
                    ("observer", controller.type, controller.observer, G, H, scenario.time.step),
                    partial(_observer, controller, G, H, scenario.time.step),
                )
            taken = None if exosystem is None else tuple(c in {m.contract for m in plant_map.disturbances} for c in DISTURBANCES)
            law_inputs = (scenario.reference is not None, controller, scenario.time.step, taken)
            law = cache.get(("law", law_inputs, design, A, B), partial(_law, scenario, design, (A, B), taken))
    except InputError as error:
        if error.problems and error.problems[0].startswith(source):
            raise
        raise InputError(f"{source}: controller: {error}") from None
    if controller.factory is not None:  # python, mpc: an object made from the design context
        assert design_plant is not None
        plugin = _remembered_python_controller(scenario, design_plant, designed_for, cache)
    elif controller.type == "fmu":
        plugin = _fmu_controller(scenario, locate, exosystem)
    waves = None
    if scenario.disturbance is not None:
        assert exosystem is not None
        waves = locate(wave_fmu_for(scenario.disturbance.fmu, exosystem.G.shape[0]), what=f"{source}: disturbance.fmu")
    prepared = Prepared(
        scenario, plant_fmu, waves, plant_map, exosystem, design, model_info, observer, wave_info, design_plant, plugin, law
    )
    _check_signals(prepared)
    too_big = size_problem(steps=scenario.time.steps, every=scenario.output.every, columns=len(prepared.written_columns))
    if too_big:
        raise InputError(f"{source}: {too_big}")
    return prepared


#: FMU variable types ``output.signals`` can record (as numbers).
RECORDABLE_TYPES = ("Real", "Float64", "Integer", "Int32", "Enumeration", "Boolean")


def _check_signals(prepared: Prepared) -> None:
    """Every name in ``output.signals`` must be a column this run records, or ``plant.<variable>``
    / ``waves.<variable>`` of a variable the FMU has."""
    wanted = prepared.scenario.output.signals or ()
    fmus = {"plant": prepared.plant, "waves": prepared.waves}
    variables = {block: [v.name for v in fmu.description.modelVariables] if fmu is not None else [] for block, fmu in fmus.items()}
    # FMU variables already recorded under a contract name: the mapped states and the applied fin,
    # the wave channels and the exosystem state.
    mapping = prepared.plant_map
    contract_names = {"plant": {m.name: m.contract for m in mapping.states}}
    if prepared.applied_fin is not None:
        contract_names["plant"][prepared.applied_fin] = FIN_APPLIED
    if prepared.exosystem is not None:
        contract_names["waves"] = {n: n for n in (*DISTURBANCES, *exosystem_states(prepared.exosystem.G.shape[0]))}
    problems = []
    for i, name in enumerate(wanted):
        block, _, variable = name.partition(".")
        if block not in fmus or not variable:
            continue
        fmu = fmus[block]
        if fmu is None:
            problems.append(f"{prepared.source}: output.signals[{i}]: {name!r}: this run has no {block} FMU (no disturbance)")
        elif variable not in variables[block]:
            hint = closest_hint(variable, variables[block])
            problems.append(
                f"{prepared.source}: output.signals[{i}]: {name!r}: the {block} FMU {fmu.name} has no variable {variable!r}{hint}"
            )
        elif variable in contract_names.get(block, {}):
            column = contract_names[block][variable]
            problems.append(
                f"{prepared.source}: output.signals[{i}]: {name!r}: the {block} FMU's {variable} is recorded as the contract's "
                f"{column} (in contract units, from the operating point); write {column}"
            )
        else:
            found = next(v for v in fmu.description.modelVariables if v.name == variable)
            if found.causality == "input" or found.type not in RECORDABLE_TYPES:
                problems.append(
                    f"{prepared.source}: output.signals[{i}]: {name!r}: {fmu.name}'s {variable} is {found.causality} of type "
                    f"{found.type}; expected an output, local or parameter of a numeric type ({', '.join(RECORDABLE_TYPES)})"
                )
    if problems:
        raise InputError(problems)
    recorded = prepared.columns
    for i, name in enumerate(wanted):
        if name in recorded:
            continue
        owner = next((block for block in fmus if name in variables[block]), None)
        advice = f"; to record the {owner} FMU's variable, write {owner}.{name}" if owner is not None else ""
        problems.append(
            f"{prepared.source}: output.signals[{i}]: {name!r} is not recorded by this run; expected some of {', '.join(recorded)}{advice}"
        )
    if problems:
        raise InputError(problems)
