"""A scenario prepared for running: controller and observer designed, FMUs located and mapped.

:func:`prepare` does everything that can fail on bad input (design synthesis, FMU files and
variable names) without instantiating an FMU, so ``cosim validate`` and the batch runner can
refuse a scenario before anything runs; :mod:`cosim.sim.closed_loop` then runs it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.contract import DEPTH_ROW, DISTURBANCES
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

__all__ = ["Exosystem", "Locator", "Prepared", "prepare", "recorded_columns"]

#: Finds an FMU by what a scenario names: :func:`cosim.fmu.ref.locate_fmu`, or a batch's cache.
Locator = Callable[..., FmuRef]


@dataclass(frozen=True)
class Exosystem:
    """G, H, xi0 of a disturbance, explicit or built from a sea state, and where they came from."""

    G: np.ndarray
    H: np.ndarray
    xi0: np.ndarray
    record: dict[str, Any] = field(default_factory=dict)  # the sea state's components, for the metadata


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

    @property
    def source(self) -> str:
        return self.scenario.source


def _exosystem(disturbance: DisturbanceSpec, source: str, key: str = "disturbance") -> Exosystem:
    """G, H, xi0 of a disturbance block, explicit or built from a sea state."""
    if disturbance.sea_state is None:
        assert disturbance.G is not None and disturbance.H is not None
        xi0 = disturbance.xi0 if disturbance.xi0 is not None else np.zeros(disturbance.G.shape[0])  # a design-only sea
        return Exosystem(disturbance.G, disturbance.H, xi0)
    from cosim.waves.sea_state import exosystem_from_sea_state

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
    return Exosystem(exo.G, exo.H, exo.xi0, {"exosystem": exo.to_dict()})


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


def prepare(scenario: Scenario, *, locate: Locator = locate_fmu) -> Prepared:
    """Design the controller and observer and locate the FMUs; no FMU is instantiated.

    Parameters
    ----------
    scenario
        From :func:`cosim.scenario.load_scenario`.
    locate
        How FMU references become :class:`~cosim.fmu.ref.FmuRef` (a batch passes a cache, so
        that each distinct FMU is read and hashed once).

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
            designed_for.record.get("exosystem")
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
    G = designed_for.G if designed_for is not None else None
    H = designed_for.H if designed_for is not None else None
    design = observer = None
    model_info: dict[str, Any] = {}
    try:
        if controller.type != "none":
            assert controller.design_model is not None
            A, B, model_info = _design_model(controller.design_model, scenario.plant, plant_fmu, source)
            design = _synthesise(controller, A, B, G, H)
            if G is not None and H is not None:
                observer = _observer(controller, G, H, scenario.time.step)
    except InputError as error:
        if error.problems and error.problems[0].startswith(source):
            raise
        raise InputError(f"{source}: controller: {error}") from None
    waves = None
    if scenario.disturbance is not None:
        waves = locate(scenario.disturbance.fmu, what=f"{source}: disturbance.fmu")
    prepared = Prepared(scenario, plant_fmu, waves, plant_map, exosystem, design, model_info, observer, wave_info)
    too_big = size_problem(steps=scenario.time.steps, every=scenario.output.every, columns=recorded_columns(prepared))
    if too_big:
        raise InputError(f"{source}: {too_big}")
    return prepared


def recorded_columns(prepared: Prepared) -> int:
    """The number of CSV columns the run records: ``time``, the states, the fin, the forces and
    exosystem states, the estimates (the columns :func:`cosim.sim.closed_loop.build_components`
    names and the master records)."""
    count = 1 + len(prepared.plant_map.states)
    design = prepared.design
    if design is not None:
        count += 1
    if prepared.exosystem is not None:
        count += len(DISTURBANCES) + prepared.exosystem.G.shape[0]
    if design is not None and prepared.scenario.controller.type != "lqr" and prepared.observer is not None:
        count += design.K_xi.shape[1]
    return count
