"""An SSP 1.0 system (``.ssp`` archive or ``.ssd`` file) into typed form, checked against its FMUs.

The SSD is validated against the SSP 1.0 schemas (:mod:`cosim.ssp.schema`), then read by
namespace, whatever prefixes it uses. Everything is checked before any FMU is instantiated, and
every problem is reported at once, each naming the file, the line, the element and what was
expected: component sources (FMI 2.0 or 3.0 Co-Simulation FMUs with a binary for this machine,
inside the archive or the SSD's folder), connectors (the FMU has the variable, a scalar, with that
causality and type), parameter bindings (inline
or ``.ssv`` files; every name must be a parameter or input of the FMU, where the standard would
silently ignore it), connections (one output to one input, each input driven once) and the
default experiment (the step size from the Open Simulation Platform's annotation, the relative
tolerance from OMSimulator's).

What the workbench does not run is refused by name: nested systems, signal dictionaries,
parameter mappings, connections to the system's own connectors, transformations other than
``ssc:LinearTransformation``, connector kinds other than input, output and parameter, value types
other than Real, Integer and Boolean, FMI 3.0 arrays, and unit conversions between connectors
(``docs/ssp.md``). So is a document type declaration, and any number that is not finite.
"""

from __future__ import annotations

import math
import tempfile
import urllib.parse
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import InputError
from cosim.fmu.archive import archive_problem
from cosim.fmu.ref import FmuRef, load_model_description, sha256_file
from cosim.plant.mapping import normalized_unit
from cosim.spelling import closest_hint
from cosim.ssp import SSP_SUFFIXES
from cosim.ssp.model import Component, Connection, Connector, Experiment, LinearTransformation, Parameter, SystemStructure
from cosim.ssp.schema import NAMESPACES, OSP, parse_xml, qualified, schema_problems
from cosim.ssp.writing import SSD_NAME

__all__ = ["SSP_SUFFIXES", "open_system", "read_ssd"]

FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
OSP_ANNOTATION = "com.opensimulationplatform"
#: OMSimulator's annotation: its master or solver element carries relativeTolerance.
OMS_ANNOTATION = "org.openmodelica"
#: FMU variable types (FMI 2.0 and 3.0) that carry each SSP type.
FMU_TYPES = {"Real": ("Real", "Float64"), "Integer": ("Integer", "Enumeration", "Int32"), "Boolean": ("Boolean",), "String": ("String",)}
_CONNECTOR_CAUSALITY = {"input": ("input",), "output": ("output",), "parameter": ("parameter", "structuralParameter")}
_SSC_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


def _local(tag: Any) -> str:
    return str(tag).rpartition("}")[2]


def _namespace(tag: Any) -> str:
    text = str(tag)
    return text[1:].partition("}")[0] if text.startswith("{") else ""


def _prefixed(tag: Any) -> str:
    """``{ssd namespace}Component`` as ``ssd:Component``, for messages."""
    for prefix, namespace in NAMESPACES.items():
        if _namespace(tag) == namespace:
            return f"{prefix}:{_local(tag)}"
    return _local(tag)


def _array(variable: Any) -> str | None:
    """An FMI 3.0 array variable's dimensions (``3``, ``2x2``), or None for a scalar."""
    dimensions = getattr(variable, "dimensions", None)
    if not dimensions:
        return None
    return "x".join(str(d.start) if d.start is not None else f"(set by value reference {d.valueReference})" for d in dimensions)


@dataclass
class _Reader:
    """One SSD being read: where messages point, the folder its references must stay in, and the
    problems found so far."""

    ssd: Path
    what: str
    root: Path
    container: str  # how messages name root: "the archive", "the SSD's folder"
    problems: list[str] = field(default_factory=list)

    def at(self, element: Any) -> str:
        return f"{self.what} line {element.sourceline}"

    def problem(self, element: Any, text: str) -> None:
        self.problems.append(f"{self.at(element)}: {text}")

    def resolve(self, element: Any, uri: str, what: str) -> Path | None:
        """A relative URI of the SSD as a path inside :attr:`root`, or None (a problem noted).

        A system is self-contained: an FMU or parameter file outside the archive (outside the
        folder of a bare ``.ssd``) would be loaded and run from wherever the SSD points, so
        absolute paths, URIs with a scheme (``file:``, ``http:``) and paths that climb out, by
        ``..`` or through a symbolic link, are refused.
        """
        expected = f"expected a path relative to the SSD, inside {self.container}"
        parsed = urllib.parse.urlsplit(uri)
        if parsed.scheme or parsed.netloc:
            self.problem(element, f"{what} {uri!r}: a URI with scheme {parsed.scheme!r}; {expected}")
            return None
        path = Path(urllib.parse.unquote(parsed.path))
        if path.is_absolute():
            self.problem(element, f"{what} {uri!r}: an absolute path; {expected}")
            return None
        located = (self.ssd.parent / path).resolve()
        if not located.is_relative_to(self.root.resolve()):
            self.problem(element, f"{what} {uri!r}: points outside ({located}); {expected}")
            return None
        return located


def _finite(reader: _Reader, element: Any, attribute: str, label: str, *, default: float | None = None) -> float | None:
    """A number attribute of ``element`` (``default`` when absent), or None with a problem noted.

    The schemas type these as xs:double, which admits ``NaN``, ``INF`` and ``-INF``: no time, step,
    factor, offset or start value can be one, and a run would only find out after it started.
    """
    text = element.get(attribute)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        reader.problem(element, f"{label}: {attribute} {text!r} is not a number")
        return None
    if not math.isfinite(value):
        reader.problem(element, f"{label}: {attribute} {text!r}: expected a finite number")
        return None
    return value


# ---------------------------------------------------------------------------- parameters


def _parameter_set(reader: _Reader, parameter_set: Any, *, prefix: str) -> list[tuple[Any, Parameter]]:
    """The parameters of one ``ssv:ParameterSet`` element, with the binding's prefix on each name."""
    found = []
    for element in parameter_set.iterfind(f"{qualified('ssv:Parameters')}/{qualified('ssv:Parameter')}"):
        name = prefix + element.get("name")
        value = next((child for child in element if _namespace(child.tag) == NAMESPACES["ssv"]), None)
        kind = _local(value.tag) if value is not None else ""
        if value is None or kind not in FMU_TYPES:
            reader.problem(
                element,
                f"ssv:Parameter {name!r}: ssv:{kind or '?'} values are not supported; expected ssv:Real, ssv:Integer, ssv:Boolean or ssv:String",
            )
            continue
        text = value.get("value")
        if kind == "Real" and _finite(reader, value, "value", f"ssv:Parameter {name!r}: ssv:Real") is None:
            continue
        converted: float | int | bool | str = (
            float(text)
            if kind == "Real"
            else int(text)
            if kind == "Integer"
            else text.strip() in ("true", "1")
            if kind == "Boolean"
            else text
        )
        found.append((element, Parameter(name, kind, converted)))  # type: ignore[arg-type]
    return found


def _bindings(reader: _Reader, owner: Any, *, where: str) -> list[tuple[Any, Parameter]]:
    """Every parameter bound by the ``ssd:ParameterBindings`` of a component or system, in order."""
    found: list[tuple[Any, Parameter]] = []
    for binding in owner.iterfind(f"{qualified('ssd:ParameterBindings')}/{qualified('ssd:ParameterBinding')}"):
        label = f"{where}: ssd:ParameterBinding"
        kind = binding.get("type", PARAMETER_SET_TYPE)
        if kind != PARAMETER_SET_TYPE:
            reader.problem(binding, f"{label}: type {kind!r} is not supported; expected {PARAMETER_SET_TYPE}")
            continue
        if binding.find(qualified("ssd:ParameterMapping")) is not None:
            reader.problem(binding, f"{label}: ssd:ParameterMapping is not supported; give the parameters under the FMU's own names")
            continue
        prefix = binding.get("prefix", "")
        source = binding.get("source")
        if source is None:
            inline = binding.find(f"{qualified('ssd:ParameterValues')}/{qualified('ssv:ParameterSet')}")
            if inline is None:
                reader.problem(binding, f"{label}: expected a source attribute or an inline ssv:ParameterSet in ssd:ParameterValues")
                continue
            found += _parameter_set(reader, inline, prefix=prefix)
            continue
        if binding.get("sourceBase", "SSD") != "SSD":
            reader.problem(binding, f"{label}: sourceBase 'component' is not supported; expected a parameter file relative to the SSD")
            continue
        path = reader.resolve(binding, source, f"{label} source")
        if path is None:
            continue
        if not path.is_file():
            reader.problem(binding, f"{label}: parameter file {source!r} not found (looked for {path})")
            continue
        sub = _Reader(path, f"{reader.what} -> {source}", reader.root, reader.container)
        document = parse_xml(path.read_bytes(), what=sub.what)
        problems = schema_problems(document, what=sub.what)
        root = document.getroot()
        if not problems and root.tag != qualified("ssv:ParameterSet"):
            problems = [f"{sub.what}: expected an ssv:ParameterSet document, found {_prefixed(root.tag)}"]
        if problems:
            reader.problems += problems
            continue
        found += _parameter_set(sub, root, prefix=prefix)
        reader.problems += sub.problems
    return found


def _check_parameters(reader: _Reader, where: str, fmu: FmuRef, bound: list[tuple[Any, Parameter]]) -> None:
    variables = {v.name: v for v in fmu.description.modelVariables}
    for element, parameter in bound:
        variable = variables.get(parameter.name)
        label = f"{where}: parameter {parameter.name!r}"
        if variable is None:
            settable = [v.name for v in fmu.description.modelVariables if v.causality in ("parameter", "input")]
            reader.problem(element, f"{label}: {fmu.name} has no variable of that name{closest_hint(parameter.name, settable)}")
        elif variable.causality not in ("parameter", "structuralParameter", "input") or variable.variability == "constant":
            reader.problem(
                element, f"{label}: expected a parameter or input of {fmu.name}, found a {variable.variability} {variable.causality}"
            )
        elif variable.type not in FMU_TYPES[parameter.type]:
            reader.problem(element, f"{label}: an ssv:{parameter.type} value for the {variable.type} variable of {fmu.name}")
        elif _array(variable):
            reader.problem(
                element, f"{label}: an array ({_array(variable)}) of {fmu.name}; expected a scalar variable (arrays are not supported)"
            )


# ---------------------------------------------------------------------------- components


def _fmu(reader: _Reader, element: Any, name: str) -> FmuRef | None:
    label = f"ssd:Component {name!r}"
    kind = element.get("type", FMU_TYPE)
    if kind != FMU_TYPE:
        reader.problem(element, f"{label}: type {kind!r} is not supported; expected an FMU ({FMU_TYPE})")
        return None
    if element.get("implementation", "any") == "ModelExchange":
        reader.problem(element, f"{label}: implementation 'ModelExchange' is not supported; expected CoSimulation or any")
        return None
    source = element.get("source")
    path = reader.resolve(element, source, f"{label} source")
    if path is None:
        return None
    if not path.is_file():
        reader.problem(element, f"{label}: FMU {source!r} not found (looked for {path})")
        return None
    try:
        description = load_model_description(path, what=f"{reader.at(element)}: {label} source {source!r}")
    except InputError as error:
        reader.problems += error.problems
        return None
    return FmuRef(path, sha256_file(path), description)


def _connector(reader: _Reader, element: Any, where: str, fmu: FmuRef | None) -> Connector | None:
    name, kind = element.get("name"), element.get("kind")
    label = f"{where}: ssd:Connector {name!r}"
    if kind not in _CONNECTOR_CAUSALITY:
        reader.problem(element, f"{label}: kind {kind!r} is not supported; expected input, output or parameter")
        return None
    typed = next((child for child in element if _namespace(child.tag) == NAMESPACES["ssc"] and _local(child.tag) in _SSC_TYPES), None)
    variable = None
    if fmu is not None:
        variable = next((v for v in fmu.description.modelVariables if v.name == name), None)
        if variable is None:
            candidates = [v.name for v in fmu.description.modelVariables if v.causality in _CONNECTOR_CAUSALITY[kind]]
            reader.problem(element, f"{label}: {fmu.name} has no variable of that name{closest_hint(name, candidates)}")
            return None
        if variable.causality not in _CONNECTOR_CAUSALITY[kind]:
            reader.problem(element, f"{label}: kind {kind!r} but {name!r} of {fmu.name} has causality {variable.causality}")
            return None
        dimensions = _array(variable)
        if dimensions:
            reader.problem(
                element,
                f"{label}: {name!r} of {fmu.name} is an array ({dimensions}); expected a scalar variable (arrays are not supported)",
            )
            return None
    if typed is not None:
        value_type = _local(typed.tag)
    elif variable is not None:  # SSP 1.0 lets the type default to the FMU's
        value_type = next((t for t, names in FMU_TYPES.items() if variable.type in names), variable.type)
    else:
        return None
    if value_type not in ("Real", "Integer", "Boolean"):
        reader.problem(element, f"{label}: ssc:{value_type} connectors are not supported; expected ssc:Real, ssc:Integer or ssc:Boolean")
        return None
    if variable is not None and variable.type not in FMU_TYPES[value_type]:
        reader.problem(element, f"{label}: ssc:{value_type} but {name!r} of {fmu.name if fmu else ''} is {variable.type}")
        return None
    unit = typed.get("unit") if typed is not None else None
    if variable is not None and unit is None:
        unit = variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)
    return Connector(name, kind, value_type, unit)  # type: ignore[arg-type]


def _component(reader: _Reader, element: Any, refused: set[str]) -> tuple[str, FmuRef | None, list[Connector], list[tuple[Any, Parameter]]]:
    """The name, FMU, connectors and bound parameters of one ssd:Component; the names of the
    connectors that could not be read (a problem each, or an FMU that could not be) go to ``refused``."""
    name = element.get("name")
    fmu = _fmu(reader, element, name)
    where = f"ssd:Component {name!r}"
    connectors = []
    seen: set[str] = set()
    for node in element.iterfind(f"{qualified('ssd:Connectors')}/{qualified('ssd:Connector')}"):
        connector = _connector(reader, node, where, fmu)
        if connector is None:
            refused.add(node.get("name"))
            continue
        if connector.name in seen:
            reader.problem(node, f"{where}: ssd:Connector {connector.name!r} is declared twice")
            continue
        seen.add(connector.name)
        connectors.append(connector)
    return name, fmu, connectors, _bindings(reader, element, where=where)


# ---------------------------------------------------------------------------- connections


def _transformation(reader: _Reader, element: Any, label: str) -> LinearTransformation | None:
    for child in element:
        if _namespace(child.tag) != NAMESPACES["ssc"]:
            continue
        if _local(child.tag) == "LinearTransformation":
            what = f"{label}: ssc:LinearTransformation"
            factor, offset = (_finite(reader, child, name, what, default=value) for name, value in (("factor", 1.0), ("offset", 0.0)))
            return LinearTransformation(factor, offset) if factor is not None and offset is not None else None
        reader.problem(child, f"{label}: ssc:{_local(child.tag)} is not supported; expected ssc:LinearTransformation or none")
    return None


def _connections(reader: _Reader, system: Any, components: dict[str, list[Connector]], refused: dict[str, set[str]]) -> list[Connection]:
    """The connections between declared connectors; one to a connector refused already (its
    problem says why) is left out without a second problem."""
    connections = []
    driven: dict[str, str] = {}
    for element in system.iterfind(f"{qualified('ssd:Connections')}/{qualified('ssd:Connection')}"):
        ends = [(element.get("startElement"), element.get("startConnector")), (element.get("endElement"), element.get("endConnector"))]
        label = "ssd:Connection " + " -> ".join(f"{e}.{c}" if e else c for e, c in ends)
        if any(e is None for e, _ in ends):
            reader.problem(
                element, f"{label}: connections to the system's own connectors are not supported; expected startElement and endElement"
            )
            continue
        found = []
        for component, connector in ends:
            if component not in components:
                reader.problem(element, f"{label}: no component {component!r}{closest_hint(component, list(components))}")
                break
            declared = next((c for c in components[component] if c.name == connector), None)
            if declared is None and connector in refused[component]:
                break
            if declared is None:
                names = [c.name for c in components[component]]
                reader.problem(element, f"{label}: {component!r} has no connector {connector!r}{closest_hint(connector, names)}")
                break
            found.append((f"{component}.{connector}", declared))
        if len(found) != 2:
            continue
        kinds = sorted(c.kind for _, c in found)
        if kinds != ["input", "output"]:
            reader.problem(
                element, f"{label}: expected one output and one input connector, found {found[0][1].kind} and {found[1][1].kind}"
            )
            continue
        # SSP's start and end say nothing about the direction: the kinds do.
        (source, out), (target, into) = sorted(found, key=lambda f: f[1].kind != "output")
        transformation = _transformation(reader, element, label)
        if out.type != into.type:
            reader.problem(element, f"{label}: connects an ssc:{out.type} output to an ssc:{into.type} input; expected the same type")
            continue
        if transformation is not None and out.type != "Real":
            reader.problem(element, f"{label}: ssc:LinearTransformation applies to Real connectors only, found {out.type}")
            continue
        suppressed = element.get("suppressUnitConversion", "false") in ("true", "1")
        if out.unit and into.unit and normalized_unit(out.unit) != normalized_unit(into.unit) and not suppressed:
            reader.problem(
                element,
                f"{label}: unit {out.unit!r} to unit {into.unit!r}: unit conversion is not supported; "
                f'give an ssc:LinearTransformation and suppressUnitConversion="true"',
            )
            continue
        if target in driven:
            reader.problem(element, f"{label}: input {target} is already driven by {driven[target]}")
            continue
        driven[target] = source
        connections.append(Connection(source, target, transformation, suppressed))
    return connections


def _tolerance(reader: _Reader, root: Any) -> float | None:
    """The relative tolerance of OMSimulator's annotation on the system or the default experiment
    (``oms:SimulationInformation/oms:FixedStepMaster relativeTolerance``, or its solver elements'),
    read by local name, since OMSimulator's namespace has changed between its versions."""
    tolerance = None
    for owner in (root.find(qualified("ssd:System")), root.find(qualified("ssd:DefaultExperiment"))):
        if owner is None:
            continue
        for annotation in owner.iterfind(f"{qualified('ssd:Annotations')}/{qualified('ssc:Annotation')}"):
            if annotation.get("type") != OMS_ANNOTATION:
                continue
            for information in (e for e in annotation.iter() if _local(e.tag) == "SimulationInformation"):
                for element in (e for e in information if e.get("relativeTolerance") is not None):
                    label = f"ssc:Annotation {OMS_ANNOTATION}: {_local(element.tag)}"
                    value = _finite(reader, element, "relativeTolerance", label)
                    if value is not None and value <= 0:
                        reader.problem(element, f"{label}: relativeTolerance {element.get('relativeTolerance')!r}: expected a number > 0")
                    elif value is not None:
                        tolerance = value
    return tolerance


def _experiment(reader: _Reader, root: Any) -> Experiment:
    tolerance = _tolerance(reader, root)
    element = root.find(qualified("ssd:DefaultExperiment"))
    if element is None:
        return Experiment(tolerance=tolerance)
    step = None
    for annotation in element.iterfind(f"{qualified('ssd:Annotations')}/{qualified('ssc:Annotation')}"):
        if annotation.get("type") != OSP_ANNOTATION:
            continue  # annotations a tool does not know are to be ignored
        algorithm = annotation.find(f"{{{OSP}}}Algorithm/{{{OSP}}}FixedStepAlgorithm")
        if algorithm is None or algorithm.get("baseStepSize") is None:
            reader.problem(
                annotation, "ssc:Annotation com.opensimulationplatform: expected osp:Algorithm/osp:FixedStepAlgorithm with baseStepSize"
            )
            continue
        step = _finite(reader, algorithm, "baseStepSize", "osp:FixedStepAlgorithm")
    start = _finite(reader, element, "startTime", "ssd:DefaultExperiment", default=0.0)
    stop = _finite(reader, element, "stopTime", "ssd:DefaultExperiment")
    return Experiment(start if start is not None else 0.0, stop, step, tolerance)


# ---------------------------------------------------------------------------- the system


def read_ssd(ssd: Path, *, source: str | None = None, what: str | None = None, archive: bool = False) -> SystemStructure:
    """Read and check one SSD file and everything it refers to.

    Parameters
    ----------
    ssd
        The ``.ssd`` file; FMUs and parameter files resolve against its directory and must lie
        inside it (the extracted archive, or the folder of a bare ``.ssd``).
    source
        What to record as the system's source (default the SSD's path).
    what
        How messages name the SSD (default its path).
    archive
        Whether the SSD's folder is an extracted archive (for messages).

    Raises
    ------
    InputError
        Every problem at once, one line each, naming the file, line and element.
    """
    ssd = Path(ssd)
    what = what or str(ssd)
    if not ssd.is_file():
        raise InputError(f"{what}: file not found")
    document = parse_xml(ssd.read_bytes(), what=what)
    problems = schema_problems(document, what=what)
    if problems:
        raise InputError([*problems, f"{what}: expected an SSP 1.0 SystemStructureDescription (the SSP 1.0 schemas)"])
    reader = _Reader(ssd, what, ssd.parent, "the archive" if archive else "the SSD's folder")
    root = document.getroot()
    system = root.find(qualified("ssd:System"))
    parts: dict[str, tuple[str, FmuRef | None, list[Connector], list[tuple[Any, Parameter]]]] = {}
    refused: dict[str, set[str]] = {}
    for element in system.iterfind(f"{qualified('ssd:Elements')}/*"):
        if element.tag != qualified("ssd:Component"):
            reader.problem(
                element,
                f"{_prefixed(element.tag)} {element.get('name')!r}: nested systems and signal dictionaries are not supported; expected ssd:Component",
            )
            continue
        unread: set[str] = set()
        name, fmu, connectors, bound = _component(reader, element, unread)
        if name in parts:
            reader.problem(element, f"ssd:Component {name!r}: the name is used twice")
            continue
        parts[name] = (element.get("source"), fmu, connectors, bound)
        refused[name] = unread
    # A system's bindings name component.variable and take precedence over the components' own.
    for element, parameter in _bindings(reader, system, where=f"ssd:System {system.get('name')!r}"):
        component, _, variable = parameter.name.partition(".")
        if component not in parts or not variable:
            reader.problem(
                element, f"ssv:Parameter {parameter.name!r} of the system: expected component.variable with a component of {sorted(parts)}"
            )
            continue
        parts[component][3].append((element, Parameter(variable, parameter.type, parameter.value)))
    for name, (_, fmu, _, bound) in parts.items():
        if fmu is not None:
            _check_parameters(reader, f"ssd:Component {name!r}", fmu, bound)
    connections = _connections(reader, system, {name: part[2] for name, part in parts.items()}, refused)
    experiment = _experiment(reader, root)
    if reader.problems:
        raise InputError(reader.problems)
    components = tuple(
        Component(name, source, tuple(connectors), tuple(p for _, p in bound), fmu)
        for name, (source, fmu, connectors, bound) in parts.items()
    )
    return SystemStructure(
        name=root.get("name"),
        components=components,
        connections=tuple(connections),
        experiment=experiment,
        description=system.get("description", ""),
        source=source or str(ssd),
        ssd=ssd,
    )


@contextmanager
def open_system(path: Path | str) -> Iterator[SystemStructure]:
    """Read an ``.ssp`` archive (extracted for the duration) or an ``.ssd`` file.

    Raises
    ------
    InputError
        A missing or unreadable file, an archive without ``SystemStructure.ssd``, or any problem
        :func:`read_ssd` finds.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    if path.suffix.lower() == ".ssd":
        yield read_ssd(path)
        return
    with tempfile.TemporaryDirectory(prefix="cosim-ssp-") as temp:
        try:
            with zipfile.ZipFile(path) as archive:
                if SSD_NAME not in archive.namelist():
                    raise InputError(f"{path}: no {SSD_NAME} in the archive; expected an SSP 1.0 archive")
                unsafe = archive_problem(path)  # the checks every FMU gets: links, '..', a zip bomb
                if unsafe:
                    raise InputError(f"{path}: {unsafe}")
                archive.extractall(temp)
        except zipfile.BadZipFile as error:
            raise InputError(f"{path}: not an SSP archive (a zip file): {error}") from None
        yield read_ssd(Path(temp) / SSD_NAME, source=str(path), what=f"{path}: {SSD_NAME}", archive=True)
