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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.contract import DISTURBANCES, FIN, STATES, UNITS
from cosim.errors import InputError
from cosim.plant.mapping import MappedSignal, normalized_unit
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


def _mapped(source: str, target: str, signal: MappedSignal, plant_unit: str | None, *, into_plant: bool) -> Connection:
    """A connection to or from the plant's variable for a contract signal, converting its unit.

    FMU value = scale * contract value, so the factor is the scale into the plant and its
    inverse out of it. SSP would convert differing declared units once more, so wherever the
    plant's unit is not the contract's the connection suppresses that.
    """
    factor = signal.scale if into_plant else 1.0 / signal.scale
    transformation = None if signal.scale == 1.0 else LinearTransformation(factor=factor)
    foreign_unit = plant_unit is not None and normalized_unit(plant_unit) != UNITS[signal.contract]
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

    Raises
    ------
    InputError
        ``plant.disturbance_inputs``: a sum of wave channels into one input is no SSP connection.
    """
    from cosim.sim.closed_loop import _wave_parameters

    scenario = prepared.scenario
    mapping = prepared.plant_map
    if mapping.disturbance_matrix:
        raise InputError(
            f"{scenario.source}: plant.disturbance_inputs: an input driven by a combination of wave channels is not an SSP 1.0 "
            "connection (one output to one input); map the channels one to one in plant.map to export"
        )
    plant_units = {v.name: v.unit for v in prepared.plant.description.modelVariables}
    plant_connectors = [Connector(mapping.fin.name, "input", unit=plant_units.get(mapping.fin.name))]
    plant_connectors += [Connector(m.name, "input", unit=plant_units.get(m.name)) for m in mapping.disturbances]
    plant_connectors += [Connector(m.name, "output", unit=plant_units.get(m.name)) for m in mapping.states]
    warnings: list[str] = []
    plant_connectors, units = _declared(plant_connectors, _unit_definitions(prepared.plant.description), warnings)
    plant = Component(
        "plant", RESOURCES["plant"], tuple(plant_connectors), _parameters(dict(scenario.plant.parameters), prepared.plant.description)
    )
    xi_in = [f"xi[{i + 1}]" for i in range(law.nxi)] if law.feedforward == "ideal" else []
    controller_connectors = [Connector(name, "input") for name in (*STATES, *DISTURBANCES, *xi_in)]
    controller_connectors += [Connector(name, "output") for name in (FIN, *[f"xi_hat[{i + 1}]" for i in range(law.nxi)])]
    controller_parameters = [Parameter("predict", "Integer", int(law.predict))]
    controller_parameters += [Parameter(f"x_hat0[{i + 1}]", "Real", float(v)) for i, v in enumerate(law.x_hat0)]
    components = [plant]
    connections = [
        _mapped(f"plant.{m.name}", f"controller.{m.contract}", m, plant_units.get(m.name), into_plant=False) for m in mapping.states
    ]
    connections.append(
        _mapped(f"controller.{FIN}", f"plant.{mapping.fin.name}", mapping.fin, plant_units.get(mapping.fin.name), into_plant=True)
    )
    exo = prepared.exosystem
    if exo is not None and prepared.waves is not None:
        xi_out = [f"xi[{i + 1}]" for i in range(exo.G.shape[0])]
        waves = Component(
            "waves",
            RESOURCES["waves"],
            tuple(Connector(name, "output") for name in (*DISTURBANCES, *xi_out)),
            _parameters(_wave_parameters(exo.G, exo.H, exo.xi0), prepared.waves.description),
        )
        components.append(waves)
        connections += [
            _mapped(f"waves.{m.contract}", f"plant.{m.name}", m, plant_units.get(m.name), into_plant=True) for m in mapping.disturbances
        ]
        connections += [Connection(f"waves.{d}", f"controller.{d}") for d in DISTURBANCES]
        connections += [Connection(f"waves.{x}", f"controller.{x}") for x in xi_in]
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
