"""A scenario's closed loop as an SSP 1.0 archive: components ``plant``, ``waves``, ``controller``.

The archive holds ``SystemStructure.ssd`` and ``resources/plant.fmu``, ``resources/waves.fmu``
(absent without a disturbance) and ``resources/controller.fmu`` (the scenario's design,
:mod:`cosim.ssp.controller_fmu`). The SSD binds the scenario's start values (the plant's
``plant.parameters``, the exosystem's n, G, H, xi0, and the controller's delay choice and initial
state), connects

    waves.F_*   -> plant (the mapped inputs) and controller.F_*
    plant.w..z  -> controller.w, q, theta, z
    controller.delta_s -> plant (the mapped fin)
    waves.xi[i] -> controller.xi[i]                (ideal feedforward only)

with an ``ssc:LinearTransformation`` where ``plant.map`` converts units, declares the units its
connectors name (the plant's, as its model description defines them), and gives the scenario's
start and stop time with its step in the Open Simulation Platform's annotation.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.contract import DISTURBANCES, FIN, STATES, UNITS, estimates, exosystem_states
from cosim.errors import InputError
from cosim.plant.mapping import normalized_unit
from cosim.sim.loop import ClosedLoop, FmuBlock
from cosim.sim.prepare import Prepared
from cosim.ssp.controller_fmu import SampledLaw, export_controller
from cosim.ssp.model import Component, Connection, Connector, Experiment, LinearTransformation, Parameter, SystemStructure, Unit
from cosim.ssp.reading import FMU_TYPES
from cosim.ssp.writing import write_ssp

__all__ = ["ExportedStudy", "export_study", "study_system"]

#: Where each component's FMU lies in the archive.
RESOURCES = {"plant": "resources/plant.fmu", "waves": "resources/waves.fmu", "controller": "resources/controller.fmu"}
#: The SSP type of each FMU variable type: what the reader accepts, read backwards.
_SSP_TYPES = {fmu_type: ssp_type for ssp_type, fmu_types in FMU_TYPES.items() for fmu_type in fmu_types}
#: The SI base units of a BaseUnit, in FMI and SSP alike.
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class ExportedStudy:
    """An archive written by :func:`export_study`: its system, the controller's law and design record."""

    path: Path
    system: SystemStructure
    law: SampledLaw
    record: dict[str, Any]
    warnings: list[str]


def _parameters(values: dict[str, Any], description: Any) -> tuple[Parameter, ...]:
    """Start values typed by the FMU's variables (the scenario's YAML does not say Real or Integer)."""
    types = {v.name: v.type for v in description.modelVariables}
    return tuple(Parameter(name, _SSP_TYPES.get(types[name], "Real"), value) for name, value in values.items())  # type: ignore[arg-type]


def _connection(loop: ClosedLoop, source: str, target: str, units: Mapping[str, str | None]) -> Connection:
    """The SSP connection of ``source`` to ``target``, converting units where one end is the plant.

    FMU value = scale * contract value + offset (the operating point), so into the plant the
    transformation is ``scale u + offset`` and out of it ``v / scale - offset / scale``; the contract
    signal is the port at the other end (the controller's and the waves' ports are contract names).
    SSP would convert differing declared units once more, so wherever the plant's unit is not the
    contract's the connection suppresses that.
    """
    plant = loop.block("plant")
    assert isinstance(plant, FmuBlock)
    into_plant = target.startswith("plant.")
    plant_port, other_port = (target, source) if into_plant else (source, target)
    variable, contract = plant_port.split(".", 1)[1], other_port.split(".", 1)[1]
    scale, offset = float(plant.scales.get(variable, 1.0)), float(plant.offsets.get(variable, 0.0))
    transformation = None
    if scale != 1.0 or offset != 0.0:
        transformation = LinearTransformation(scale, offset) if into_plant else LinearTransformation(1.0 / scale, -offset / scale)
    unit = units.get(variable)
    foreign_unit = unit is not None and normalized_unit(unit) != UNITS[contract]
    return Connection(source, target, transformation, transformation is not None or foreign_unit)


def _unit_definitions(description: Any) -> dict[str, Unit]:
    """The units an FMU defines (UnitDefinitions with a BaseUnit), by name; the workbench's own
    table for a name the FMU uses without defining it."""
    from cosim.fmu.model_table import BASE_UNITS

    units = {name: Unit(name, dict(exponents)) for name, exponents in BASE_UNITS.items()}
    for definition in description.unitDefinitions:
        base = definition.baseUnit
        if base is not None:
            exponents = {k: int(getattr(base, k)) for k in _BASE if getattr(base, k)}
            units[definition.name] = Unit(definition.name, exponents, float(base.factor), float(base.offset))
    return units


def _declared(connectors: list[Connector], definitions: dict[str, Unit], warnings: list[str]) -> tuple[list[Connector], list[Unit]]:
    """The connectors naming only units that can be declared, and those units (SSP 1.0 requires
    every unit an SSD names to be declared in its ssd:Units)."""
    kept, units = [], {}
    for connector in connectors:
        if connector.unit is not None and connector.unit not in definitions:
            warnings.append(
                f"the plant's {connector.name} has unit {connector.unit!r}, which its FMU does not define: its connector names no unit"
            )
            connector = Connector(connector.name, connector.kind, connector.type)
        elif connector.unit is not None:
            units[connector.unit] = definitions[connector.unit]
        kept.append(connector)
    return kept, list(units.values())


def study_system(prepared: Prepared, law: SampledLaw) -> tuple[SystemStructure, list[str]]:
    """The system of a prepared scenario whose controller FMU computes ``law``, and warnings
    about it.

    Its plant and waves are the loop's own blocks (:attr:`Prepared.loop`), and every connection
    is the loop's: the controller FMU takes each contract signal from where the loop's controller
    and observer take it, and drives the plant's fin as the loop's controller does.

    Raises
    ------
    InputError
        ``plant.disturbance_inputs``: a sum of wave channels into one input is no SSP connection.
    """
    scenario = prepared.scenario
    loop = prepared.loop
    if loop.block("wave_map") is not None:
        raise InputError(
            f"{scenario.source}: plant.disturbance_inputs: an input driven by a combination of wave channels is not an SSP 1.0 "
            "connection (one output to one input); map the channels one to one in plant.map to export"
        )
    plant = loop.block("plant")
    assert isinstance(plant, FmuBlock)
    plant_units = {v.name: v.unit for v in plant.fmu.description.modelVariables}
    plant_connectors = [Connector(name, "input", unit=plant_units.get(name)) for name in plant.inputs]
    plant_connectors += [Connector(name, "output", unit=plant_units.get(name)) for name in plant.outputs]
    warnings: list[str] = []
    plant_connectors, units = _declared(plant_connectors, _unit_definitions(plant.fmu.description), warnings)
    components = [
        Component("plant", RESOURCES["plant"], tuple(plant_connectors), _parameters(dict(plant.start_values), plant.fmu.description))
    ]
    xi_in = exosystem_states(law.nxi) if law.feedforward == "ideal" else ()
    controller_inputs = (*STATES, *DISTURBANCES, *xi_in)
    controller_connectors = [Connector(name, "input") for name in controller_inputs]
    controller_connectors += [Connector(name, "output") for name in (FIN, *estimates(law.nxi))]
    controller_parameters = [Parameter("predict", "Integer", int(law.predict))]
    controller_parameters += [Parameter(f"x_hat0[{i + 1}]", "Real", float(v)) for i, v in enumerate(law.x_hat0)]
    waves = loop.block("waves")
    if isinstance(waves, FmuBlock):
        connectors = tuple(Connector(name, "output") for name in waves.outputs)
        components.append(Component("waves", RESOURCES["waves"], connectors, _parameters(dict(waves.start_values), waves.fmu.description)))
    # Into the plant: the loop's own drivers of its inputs (the fin from the controller, the waves).
    connections = [
        _connection(loop, driver, f"plant.{name}", plant_units) for name in plant.inputs if (driver := loop.driver_of(f"plant.{name}"))
    ]
    # Into the controller: each contract signal from the port the loop records it from.
    for name in controller_inputs:
        source = loop.source_of(name)
        if source is not None:
            target = f"controller.{name}"
            connections.append(
                _connection(loop, source, target, plant_units) if source.startswith("plant.") else Connection(source, target)
            )
    components.append(Component("controller", RESOURCES["controller"], tuple(controller_connectors), tuple(controller_parameters)))
    grid = scenario.time
    system = SystemStructure(
        name=scenario.name,
        components=tuple(components),
        connections=tuple(connections),
        experiment=Experiment(grid.start, grid.stop, grid.step),
        description=f"scenario {scenario.name} exported by auv-cosim: plant, waves and the {scenario.controller.type} controller in closed loop",
        source=scenario.source,
        units=tuple(units),
    )
    return system, warnings


def export_study(prepared: Prepared, out: Path, *, predict: bool = True) -> ExportedStudy:
    """Write the closed loop of a prepared scenario as an SSP archive at ``out`` (atomically).

    Raises
    ------
    InputError
        No controller to export, or a plant map SSP cannot express.
    BuildError
        The controller FMU could not be compiled.
    """
    scenario = prepared.scenario
    warnings: list[str] = []
    if scenario.master.algorithm != "jacobi":
        warnings.append(f"master.algorithm is {scenario.master.algorithm!r}; the archive's fixed-step masters step Jacobi")
    with tempfile.TemporaryDirectory(prefix="cosim-export-") as temp:
        controller = export_controller(prepared, Path(temp) / "controller.fmu", predict=predict)
        system, unit_warnings = study_system(prepared, controller.law)
        warnings += unit_warnings
        files = {RESOURCES["plant"]: prepared.plant.path, RESOURCES["controller"]: controller.path}
        if prepared.waves is not None and prepared.exosystem is not None:
            files[RESOURCES["waves"]] = prepared.waves.path
        path = write_ssp(Path(out), system, files)
    return ExportedStudy(path, system, controller.law, controller.record, warnings + controller.warnings)
