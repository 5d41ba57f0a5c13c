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

from cosim.contract import DEPTH_ROW
from cosim.control.observer import (
    DiscreteObserver,
    discrete_kalman_observer,
    discrete_observer_from_poles,
    observer_gain,
    zoh_observer,
)
from cosim.control.synthesis import Design, design_lqr, design_odrc, design_regulator
from cosim.errors import InputError
from cosim.fmu.ref import FmuRef, locate_fmu
from cosim.plant.mapping import PlantMapping, resolve_plant_map
from cosim.scenario.model import ControllerSpec, DesignModelSpec, DisturbanceSpec, PlantSpec, Scenario
from cosim.sim.result_size import size_problem
from cosim.waves.wave_fmu import wave_fmu_for

if TYPE_CHECKING:
    from cosim.sim.loop import ClosedLoop

__all__ = ["DesignCache", "Exosystem", "Locator", "Prepared", "prepare"]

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

    @property
    def estimates(self) -> int:
        """How many observer states the control law reads (0: no observer in the loop)."""
        if self.design is None or self.observer is None or self.scenario.controller.type == "lqr":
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


def _design_model(
    model: DesignModelSpec, plant: PlantSpec, plant_fmu: FmuRef, source: str
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """A, B for the synthesis and a record of where they came from."""
    if model.model == "matrices":
        assert model.A is not None and model.B is not None
        return np.array(model.A), np.array(model.B), {"source": "scenario A, B"}
    from cosim.plant.design_models import paper_model, remus_model

    if model.model == "paper":
        A, B = paper_model()
        return A, B, {"source": "paper eq. 31"}
    if model.model == "linearize":
        from cosim.fmu.linearize import DEFAULT_EPSILON, DEFAULT_TAU, linearize_fmu

        found = linearize_fmu(
            plant_fmu,
            parameters=plant.parameters,
            name_map=plant.name_map,
            at=model.at,
            tau=model.tau if model.tau is not None else DEFAULT_TAU,
            epsilon=model.epsilon if model.epsilon is not None else DEFAULT_EPSILON,
            source=f"{source}: controller.design_model",
        )
        record = {**found.to_dict(), "source": f"linearised from the plant FMU {plant_fmu.name}"}
        return np.array(found.A), np.array(found.B), record
    assert model.u is not None
    A, B = remus_model(u=model.u, coefficients=model.coefficients)
    origin = str(model.coefficients) if model.coefficients is not None else "REMUS coefficients (Prestero 2001)"
    return A, B, {"source": f"linearised from {origin} at u = {model.u} m/s"}


def _synthesise(controller: ControllerSpec, A: np.ndarray, B: np.ndarray, G: np.ndarray | None, H: np.ndarray | None) -> Design:
    common: dict[str, Any] = {"alpha": controller.alpha, "G": G, "H": H}
    if controller.type == "lqr":
        return design_lqr(A, B, controller.Q, controller.R, **common)
    if controller.type == "odrc":
        return design_odrc(A, B, controller.Q, controller.R, **common)
    return design_regulator(A, B, controller.Q, controller.R, C=np.array([DEPTH_ROW]), **common)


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
    G, H = designed_for.designed_on if designed_for is not None else (None, None)
    if designed_for is not None and designed_for.design is not None and controller.feedforward == "ideal":
        raise InputError(
            f"{source}: disturbance.spectrum.design_components: the ideal feedforward reads the true state of the whole "
            "sea, which a design on some of its components cannot use; give the observer poles or kalman"
        )
    design = observer = None
    model_info: dict[str, Any] = {}
    design_plant = None
    cache = designs if designs is not None else DesignCache()
    try:
        if controller.type != "none":
            spec = controller.design_model
            assert spec is not None
            # A linearisation depends on the plant FMU and its start values and map too; its
            # messages name the scenario, so a failure is not remembered for other runs.
            plant_inputs = (plant_fmu.sha256, scenario.plant.parameters, scenario.plant.name_map) if spec.model == "linearize" else ()
            A, B, model_info = cache.get(
                ("design model", spec, plant_inputs),
                partial(_design_model, spec, scenario.plant, plant_fmu, source),
                remember_errors=False,
            )
            synthesis = (controller.type, controller.alpha, controller.Q, controller.R)
            design = cache.get(("design", synthesis, A, B, G, H), partial(_synthesise, controller, A, B, G, H))
            design_plant = (A, B)
            if G is not None and H is not None:
                observer = cache.get(
                    ("observer", controller.type, controller.observer, G, H, scenario.time.step),
                    partial(_observer, controller, G, H, scenario.time.step),
                )
    except InputError as error:
        if error.problems and error.problems[0].startswith(source):
            raise
        raise InputError(f"{source}: controller: {error}") from None
    waves = None
    if scenario.disturbance is not None:
        assert exosystem is not None
        waves = locate(wave_fmu_for(scenario.disturbance.fmu, exosystem.G.shape[0]), what=f"{source}: disturbance.fmu")
    prepared = Prepared(scenario, plant_fmu, waves, plant_map, exosystem, design, model_info, observer, wave_info, design_plant)
    _check_signals(prepared)
    too_big = size_problem(steps=scenario.time.steps, every=scenario.output.every, columns=len(prepared.written_columns))
    if too_big:
        raise InputError(f"{source}: {too_big}")
    return prepared


def _check_signals(prepared: Prepared) -> None:
    """Every name in ``output.signals`` must be a column this run records."""
    wanted = prepared.scenario.output.signals or ()
    recorded = prepared.columns
    problems = [
        f"{prepared.source}: output.signals[{i}]: {name!r} is not recorded by this run; expected some of {', '.join(recorded)}"
        for i, name in enumerate(wanted)
        if name not in recorded
    ]
    if problems:
        raise InputError(problems)
