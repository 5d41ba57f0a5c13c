"""A system structure in typed form: what an SSD says, and what the workbench runs (``docs/ssp.md``).

The reader (:mod:`cosim.ssp.reading`) builds these objects once, checked against the FMUs; the
writer (:mod:`cosim.ssp.writing`) and the runner (:mod:`cosim.ssp.running`) read only them.
Names follow the SSP: a *component* is an FMU instance, a *connector* one of its variables, a
*connection* carries a value from an output connector to an input connector.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from cosim.fmu.ref import FmuRef

__all__ = [
    "Component",
    "Connection",
    "Connector",
    "Experiment",
    "LinearTransformation",
    "Parameter",
    "SystemStructure",
    "Unit",
]

#: Connector kinds the workbench runs (SSP also has calculatedParameter and inout).
ConnectorKind = Literal["input", "output", "parameter"]
#: Value types the master carries (as float64): SSP's ssc:Real, ssc:Integer, ssc:Boolean.
ValueType = Literal["Real", "Integer", "Boolean"]
#: Types a parameter value may have (ssv:Real, ssv:Integer, ssv:Boolean, ssv:String).
ParameterType = Literal["Real", "Integer", "Boolean", "String"]


@dataclass(frozen=True)
class Connector:
    """One variable of a component that the system exposes: ``name`` is the FMU's variable name."""

    name: str
    kind: ConnectorKind
    type: ValueType = "Real"
    unit: str | None = None


@dataclass(frozen=True)
class Parameter:
    """A start value bound to a component's variable before initialisation."""

    name: str
    type: ParameterType
    value: float | int | bool | str


@dataclass(frozen=True)
class Component:
    """An FMU instance.

    Attributes
    ----------
    name
        The instance name (the CSV's ``name.variable`` prefix).
    source
        The FMU as the SSD names it, a URI relative to the SSD (``resources/plant.fmu``).
    connectors
        The variables the system exposes, in document order.
    parameters
        Start values, in the order they apply (a later value of the same name wins).
    fmu
        The FMU file, located and read (set by the reader; None in a system about to be written).
    """

    name: str
    source: str
    connectors: tuple[Connector, ...] = ()
    parameters: tuple[Parameter, ...] = ()
    fmu: FmuRef | None = None

    def connector(self, name: str) -> Connector | None:
        return next((c for c in self.connectors if c.name == name), None)

    @property
    def start_values(self) -> dict[str, float | int | bool | str]:
        """The parameters by name, the last binding of a name winning."""
        return {p.name: p.value for p in self.parameters}


@dataclass(frozen=True)
class LinearTransformation:
    """``target = factor * source + offset`` (ssc:LinearTransformation)."""

    factor: float = 1.0
    offset: float = 0.0

    def apply(self, value: float) -> float:
        return self.factor * value + self.offset


@dataclass(frozen=True)
class Connection:
    """Output ``source`` drives input ``target``, both ``"component.connector"``.

    ``suppress_unit_conversion`` is SSP's ``suppressUnitConversion``: the transformation alone
    converts between the connectors' units.
    """

    source: str
    target: str
    transformation: LinearTransformation | None = None
    suppress_unit_conversion: bool = False


@dataclass(frozen=True)
class Experiment:
    """The default experiment: SSP's start and stop time, the step from the OSP annotation, and
    the relative tolerance from OMSimulator's (None: each FMU's own default)."""

    start: float = 0.0
    stop: float | None = None
    step: float | None = None
    tolerance: float | None = None


@dataclass(frozen=True)
class Unit:
    """A unit the system names (ssc:Unit): value in SI = factor * value + offset, in the SI base
    units with these exponents (``{"m": 1, "s": -1}`` for m/s; ``rad`` counts as one)."""

    name: str
    exponents: dict[str, int] = field(default_factory=dict)
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class SystemStructure:
    """A flat system of FMU components, its connections and default experiment.

    Attributes
    ----------
    name
        The system's name.
    components, connections
        In document order.
    experiment
        The default experiment.
    description
        The system's description attribute.
    source
        Where it was read from (the ``.ssp`` or ``.ssd``), for messages and the metadata.
    ssd
        The SSD file (inside the extracted archive for an ``.ssp``).
    units
        The units its connectors name, declared as SSP 1.0 requires (set by the exporter; the
        reader compares connector units by name).
    """

    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...] = ()
    experiment: Experiment = field(default_factory=Experiment)
    description: str = ""
    source: str = "<memory>"
    ssd: Path | None = None
    units: tuple[Unit, ...] = ()

    def component(self, name: str) -> Component | None:
        return next((c for c in self.components if c.name == name), None)
