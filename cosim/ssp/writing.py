"""A system structure as an SSP 1.0 SSD, and as an ``.ssp`` archive with its FMUs (``docs/ssp.md``).

The SSD uses the prefixes ``ssd:``, ``ssc:``, ``ssv:`` and ``osp:`` literally (libcosim reads them
by prefix, not by namespace), gives every connector its type element (libcosim requires it),
binds start values inline in one ``ssv:ParameterSet`` per component, declares every unit a
connector names in ``ssd:Units`` (SSP 1.0.1 sections 4.5.1.1 and 5.1), and carries the step size in
the Open Simulation Platform's ``FixedStepAlgorithm`` annotation, since SSP 1.0's
``DefaultExperiment`` has none.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cosim.ssp.model import Parameter, SystemStructure
from cosim.ssp.schema import NAMESPACES, OSP, qualified

__all__ = ["SSD_NAME", "ssd_bytes", "write_ssp"]

#: The SSD's name inside an archive (SSP 1.0: the archive's default system).
SSD_NAME = "SystemStructure.ssd"
_PREFIXES = {"ssd": NAMESPACES["ssd"], "ssc": NAMESPACES["ssc"], "ssv": NAMESPACES["ssv"], "osp": OSP}


def _number(value: float) -> str:
    # repr is the shortest text that reads back as the same double.
    return repr(float(value))


def _parameter_value(parameter: Parameter) -> str:
    if parameter.type == "Boolean":
        return "true" if parameter.value else "false"
    if parameter.type == "Integer":
        return str(int(parameter.value))
    if parameter.type == "Real":
        return _number(float(parameter.value))
    return str(parameter.value)


def ssd_bytes(system: SystemStructure) -> bytes:
    """The SSD of ``system`` (UTF-8, indented), valid against the SSP 1.0 schemas."""
    from lxml import etree

    def element(parent: Any, name: str, attributes: Mapping[str, str] | None = None) -> Any:
        return etree.SubElement(parent, qualified(name), dict(attributes or {}))

    root = etree.Element(qualified("ssd:SystemStructureDescription"), {"version": "1.0", "name": system.name}, nsmap=_PREFIXES)
    top = {"name": system.name, **({"description": system.description} if system.description else {})}
    elements = element(element(root, "ssd:System", top), "ssd:Elements")
    for component in system.components:
        node = element(
            elements, "ssd:Component", {"name": component.name, "type": "application/x-fmu-sharedlibrary", "source": component.source}
        )
        if component.connectors:
            connectors = element(node, "ssd:Connectors")
            for connector in component.connectors:
                typed = element(
                    element(connectors, "ssd:Connector", {"name": connector.name, "kind": connector.kind}), f"ssc:{connector.type}"
                )
                if connector.unit and connector.type == "Real":
                    typed.set("unit", connector.unit)
        if component.parameters:
            values = element(element(element(node, "ssd:ParameterBindings"), "ssd:ParameterBinding"), "ssd:ParameterValues")
            parameter_set = element(values, "ssv:ParameterSet", {"version": "1.0", "name": f"{component.name}-parameters"})
            parameters = element(parameter_set, "ssv:Parameters")
            for parameter in component.parameters:
                element(
                    element(parameters, "ssv:Parameter", {"name": parameter.name}),
                    f"ssv:{parameter.type}",
                    {"value": _parameter_value(parameter)},
                )
    system_node = root[0]
    if system.connections:
        connections = element(system_node, "ssd:Connections")
        for connection in system.connections:
            (source, source_port), (target, target_port) = connection.source.split(".", 1), connection.target.split(".", 1)
            node = element(
                connections,
                "ssd:Connection",
                {"startElement": source, "startConnector": source_port, "endElement": target, "endConnector": target_port},
            )
            if connection.suppress_unit_conversion:
                node.set("suppressUnitConversion", "true")
            if connection.transformation is not None:
                transformation = connection.transformation
                element(
                    node, "ssc:LinearTransformation", {"factor": _number(transformation.factor), "offset": _number(transformation.offset)}
                )
    if system.units:
        units = element(root, "ssd:Units")
        for unit in system.units:
            base = {name: str(power) for name, power in unit.exponents.items() if power}
            if unit.factor != 1.0:
                base["factor"] = _number(unit.factor)
            if unit.offset != 0.0:
                base["offset"] = _number(unit.offset)
            element(element(units, "ssc:Unit", {"name": unit.name}), "ssc:BaseUnit", base)
    experiment = system.experiment
    attributes = {"startTime": _number(experiment.start)}
    if experiment.stop is not None:
        attributes["stopTime"] = _number(experiment.stop)
    default = element(root, "ssd:DefaultExperiment", attributes)
    if experiment.step is not None:
        annotation = element(element(default, "ssd:Annotations"), "ssc:Annotation", {"type": "com.opensimulationplatform"})
        element(element(annotation, "osp:Algorithm"), "osp:FixedStepAlgorithm", {"baseStepSize": _number(experiment.step)})
    etree.indent(root)
    return etree.tostring(root, encoding="UTF-8", xml_declaration=True, pretty_print=True)


def write_ssp(path: Path, system: SystemStructure, files: Mapping[str, Path]) -> Path:
    """Write the archive: ``SystemStructure.ssd`` and ``files`` (archive name -> file), atomically.

    The same system and files give the same bytes (:func:`cosim.fmu.build.write_archive`).
    """
    from cosim.files import atomic_write
    from cosim.fmu.build import write_archive

    members: list[tuple[str, bytes | Path]] = [(SSD_NAME, ssd_bytes(system)), *((name, Path(file)) for name, file in files.items())]
    atomic_write(Path(path), lambda partial: write_archive(partial, members))
    return Path(path)
