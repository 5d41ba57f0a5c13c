"""What an FMU offers, for a user writing a ``plant.map``: ``cosim inspect FMU``.

:func:`describe_fmu` reads the model description into plain data (FMI version, model
identifiers, kinds, capability flags, variables with start values and units, default
experiment); :func:`format_description` renders it as aligned text, with indexed variables
(``G[1,1]`` .. ``G[32,32]``) collapsed into one line ``G[1..32,1..32]`` unless all are asked for.
"""

from __future__ import annotations

import re
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cosim.contract import CONTRACT
from cosim.errors import InputError
from cosim.fmu.ref import FMI_VERSIONS, INTERFACES, read_description

__all__ = ["describe_fmu", "format_description"]


# Capability flags in the order of the FMI 2.0 standard, then those FMI 3.0 added.
_FLAGS_FMI2 = (
    "needsExecutionTool",
    "canHandleVariableCommunicationStepSize",
    "canInterpolateInputs",
    "maxOutputDerivativeOrder",
    "canRunAsynchronuously",
    "canBeInstantiatedOnlyOncePerProcess",
    "canNotUseMemoryManagementFunctions",
    "canGetAndSetFMUstate",
    "canSerializeFMUstate",
    "providesDirectionalDerivative",
    "completedIntegratorStepNotNeeded",
)
_FLAGS_FMI3 = (
    "needsExecutionTool",
    "canHandleVariableCommunicationStepSize",
    "canBeInstantiatedOnlyOncePerProcess",
    "canGetAndSetFMUstate",
    "canSerializeFMUstate",
    "providesDirectionalDerivative",
    "providesAdjointDerivatives",
    "providesPerElementDependencies",
    "maxOutputDerivativeOrder",
    "fixedInternalStepSize",
    "providesIntermediateUpdate",
    "mightReturnEarlyFromDoStep",
    "canReturnEarlyAfterIntermediateUpdate",
    "hasEventMode",
    "providesEvaluateDiscreteStates",
    "needsCompletedIntegratorStep",
)
_ME_ONLY = {"completedIntegratorStepNotNeeded", "needsCompletedIntegratorStep"}
_CS_ONLY = {
    "canHandleVariableCommunicationStepSize",
    "canReturnEarlyAfterIntermediateUpdate",
    "hasEventMode",
    "canInterpolateInputs",
    "maxOutputDerivativeOrder",
    "canRunAsynchronuously",
    "fixedInternalStepSize",
    "providesIntermediateUpdate",
    "mightReturnEarlyFromDoStep",
}
_SECTIONS = (
    ("input", "Inputs"),
    ("output", "Outputs"),
    ("parameter", "Parameters"),
    ("calculatedParameter", "Calculated parameters"),
    ("structuralParameter", "Structural parameters"),
    ("local", "Locals"),
    ("independent", "Independent"),
)
_INDEXED = re.compile(r"^(?P<base>.+)\[(?P<index>\d+(?:,\d+)*)\]$")


# ---------------------------------------------------------------------------- description


def _number(value: Any, type_name: str) -> Any:
    if value is None:
        return None
    try:
        if type_name in ("Real", "Float64", "Float32"):
            return float(value)
        if type_name in ("Integer", "Enumeration") or type_name.startswith(("Int", "UInt")):
            return int(value)
        if type_name == "Boolean":
            return value if isinstance(value, bool) else str(value).lower() in ("true", "1")
    except (TypeError, ValueError):
        pass
    return value


def _variable(v: Any) -> dict[str, Any]:
    declared = v.declaredType
    unit = v.unit or (declared.unit if declared is not None else None)
    return {
        "name": v.name,
        "valueReference": v.valueReference,
        "type": v.type,
        "causality": v.causality,
        "variability": v.variability,
        "initial": v.initial,
        "start": _number(v.start, v.type),
        "unit": unit,
        "displayUnit": v.displayUnit or (declared.displayUnit if declared is not None else None),
        "declaredType": declared.name if declared is not None else None,
        "min": _number(v.min if v.min is not None else getattr(declared, "min", None), v.type),
        "max": _number(v.max if v.max is not None else getattr(declared, "max", None), v.type),
        "nominal": _number(v.nominal if v.nominal is not None else getattr(declared, "nominal", None), v.type),
        "description": v.description,
    }


def _platforms(path: Path) -> list[str]:
    """The platforms an FMU has a binary for, by the folder names its FMI version uses
    (``binaries/linux64`` in FMI 2.0, ``binaries/x86_64-linux`` or ``aarch64-darwin`` in 3.0), and
    ``c-code`` when it carries C sources. (FMPy's ``supported_platforms`` gives FMI 2.0 names
    for every version and knows only some platforms.)"""
    with zipfile.ZipFile(path) as archive:  # read_description has checked the archive
        names = archive.namelist()
    folders = sorted(
        {parts[1] for parts in (name.split("/") for name in names) if len(parts) >= 3 and parts[0] == "binaries" and parts[1] and parts[2]}
    )
    sources = any(name.startswith("sources/") and name.endswith(".c") for name in names)
    return (["c-code"] if sources else []) + folders


def describe_fmu(path: Path | str) -> dict[str, Any]:
    """Everything about an FMU that a user needs to connect it, as plain data.

    Keys: ``file``, ``fmiVersion``, ``modelName``, ``description``, ``guid``,
    ``generationTool``, ``generationDateAndTime``, ``author``, ``version``, ``license``,
    ``variableNamingConvention``, ``kinds``, ``modelIdentifiers`` and ``capabilities`` (by
    kind), ``platforms``, ``defaultExperiment``, ``units``, ``variables`` (one dict per scalar
    variable: name, valueReference, type, causality, variability, initial, start, unit, min,
    max, nominal, description) and ``counts`` (by causality).

    Raises
    ------
    InputError
        The file does not exist or is not a readable FMU.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"FMU file not found: {path}")
    md = read_description(path, where=str(path))
    kinds, identifiers, capabilities = [], {}, {}
    for attribute, label in INTERFACES:
        interface = getattr(md, attribute, None)
        if interface is None:
            continue
        kinds.append(label)
        identifiers[label] = interface.modelIdentifier
        flags = {}
        for flag in _FLAGS_FMI2 if md.fmiVersion.startswith("2") else _FLAGS_FMI3:
            if (flag in _ME_ONLY and attribute != "modelExchange") or (flag in _CS_ONLY and attribute != "coSimulation"):
                continue
            value = getattr(interface, flag, None)
            if value is not None:
                flags[flag] = value
        capabilities[label] = flags
    experiment = None
    if md.defaultExperiment is not None:
        e = md.defaultExperiment
        experiment = {k: float(getattr(e, k)) for k in ("startTime", "stopTime", "tolerance", "stepSize") if getattr(e, k) is not None}
    units = []
    for unit in md.unitDefinitions:
        base = unit.baseUnit
        exponents = {}
        if base is not None:
            exponents = {k: getattr(base, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad") if getattr(base, k)}
            if base.factor != 1.0:
                exponents["factor"] = base.factor
            if base.offset != 0.0:
                exponents["offset"] = base.offset
        units.append({"name": unit.name, "baseUnit": exponents})
    platforms = _platforms(path)
    variables = [_variable(v) for v in md.modelVariables]
    counts: dict[str, int] = {}
    for v in variables:
        counts[v["causality"]] = counts.get(v["causality"], 0) + 1
    return {
        "file": str(path),
        "fmiVersion": md.fmiVersion,
        "modelName": md.modelName,
        "description": md.description,
        "guid": md.guid,
        "generationTool": md.generationTool,
        "generationDateAndTime": md.generationDateAndTime,
        "author": md.author,
        "version": md.version,
        "license": md.license,
        "variableNamingConvention": md.variableNamingConvention,
        "kinds": kinds,
        "modelIdentifiers": identifiers,
        "capabilities": capabilities,
        "platforms": platforms,
        "defaultExperiment": experiment,
        "units": units,
        "variables": variables,
        "counts": counts,
    }


# ---------------------------------------------------------------------------- text


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "  ") -> list[str]:
    """Left-aligned columns; the last column (descriptions) is not padded."""
    widths = [max(len(header[c]), *(len(r[c]) for r in rows)) if rows else len(header[c]) for c in range(len(header))]
    keep = [c for c in range(len(header)) if c == 0 or any(r[c] for r in rows)]  # drop empty columns

    def line(cells: Sequence[str]) -> str:
        parts = [cells[c].ljust(widths[c]) if c != keep[-1] else cells[c] for c in keep]
        return (indent + "  ".join(parts)).rstrip()

    return [line(header)] + [line(r) for r in rows]


def _groups(variables: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Indexed variables ``x[i,j]`` of one causality and type collapsed into one entry each."""
    out: list[dict[str, Any]] = []
    open_groups: dict[tuple, dict[str, Any]] = {}
    for v in variables:
        match = _INDEXED.match(v["name"])
        if not match:
            out.append(v)
            continue
        index = tuple(int(i) for i in match["index"].split(","))
        key = (match["base"], len(index), v["causality"], v["type"], v["variability"])
        group = open_groups.get(key)
        if group is None:
            group = {
                "group": True,
                "base": match["base"],
                "members": [],
                "indices": [],
                **{k: v[k] for k in ("type", "causality", "variability")},
            }
            open_groups[key] = group
            out.append(group)
        group["members"].append(v)
        group["indices"].append(index)
    result = []
    for entry in out:
        if entry.get("group") and len(entry["members"]) == 1:
            result.append(entry["members"][0])
        else:
            result.append(entry)
    return result


def _group_row(group: dict[str, Any], columns: Sequence[str]) -> list[str]:
    members, indices = group["members"], group["indices"]
    dims = len(indices[0])
    low = [min(i[d] for i in indices) for d in range(dims)]
    high = [max(i[d] for i in indices) for d in range(dims)]
    full = 1
    for lo, hi in zip(low, high):
        full *= hi - lo + 1
    name = group["base"] + "[" + ",".join(f"{lo}..{hi}" if hi > lo else str(lo) for lo, hi in zip(low, high)) + "]"
    name += f" ({len(members)}{'' if len(members) == full else f' of {full}'})"
    units = {m["unit"] for m in members}
    starts = [m["start"] for m in members if m["start"] is not None]
    start = ""
    if starts:
        numeric = [s for s in starts if isinstance(s, (int, float)) and not isinstance(s, bool)]
        if len(set(map(repr, starts))) == 1:
            start = f"all {_text(starts[0])}"
        elif len(numeric) == len(starts):
            nonzero = sum(1 for s in numeric if s != 0)
            start = f"{_text(min(numeric))} .. {_text(max(numeric))}, {nonzero} nonzero"
        else:
            start = "mixed"
    descriptions = {m["description"] for m in members if m["description"]}
    cells = {
        "name": name,
        "type": group["type"],
        "unit": _text(units.pop()) if len(units) == 1 else "mixed",
        "start": start,
        "variability": group["variability"],
        "initial": "",
        "min": _common(members, "min"),
        "max": _common(members, "max"),
        "description": descriptions.pop() if len(descriptions) == 1 else "",
    }
    return [cells[c] for c in columns]


def _common(members: list[dict[str, Any]], key: str) -> str:
    values = {repr(m[key]) for m in members}
    return _text(members[0][key]) if len(values) == 1 else "mixed"


def _variable_row(v: dict[str, Any], columns: Sequence[str]) -> list[str]:
    return [_text(v.get(c)) for c in columns]


def _contract_lines(d: dict[str, Any]) -> list[str]:
    """How this FMU meets the plant contract, and a suggested plant.map (for FMUs with inputs):
    candidates ranked by name, description and unit (:mod:`cosim.plant.candidates`)."""
    from cosim.plant.candidates import rank_candidates, suggest_map
    from cosim.plant.mapping import CONVERSIONS, REAL_TYPES, normalized_unit

    by_name = {v["name"]: v for v in d["variables"]}
    suggested = suggest_map(d["variables"])
    chosen_outputs = {c: s.name for c, s in suggested.items()}
    rows, suggestions = [], []
    for contract, (causality, unit) in CONTRACT.items():
        v = by_name.get(contract)
        if v is not None and v["causality"] == causality and v["type"] in REAL_TYPES:
            declared = normalized_unit(v["unit"])
            if declared in (None, unit):
                rows.append([contract, causality, unit, contract, "same name"])
            elif (unit, declared) in CONVERSIONS:
                rows.append([contract, causality, unit, contract, f"same name, unit {declared}: declare it in the map"])
                suggestions.append((f"{contract}: {{name: {contract}, unit: {declared}}}", v["description"]))
            else:
                note = f"same name, unit {declared}: no known conversion to {unit}; give a scale (FMU value = scale * contract value)"
                rows.append([contract, causality, unit, contract, note])
            continue
        ranked = rank_candidates(d["variables"], contract, outputs=chosen_outputs)[:6]
        labels = [c.name if c.unit in (None, unit) else f"{c.name} [{c.unit}]" for c in ranked]
        rows.append([contract, causality, unit, "-", "map it" + (f"; candidates: {', '.join(labels)}" if labels else "")])
        if contract in suggested:
            entry = suggested[contract].entry
            assert entry is not None  # only convertible candidates are suggested
            suggestions.append((entry, suggested[contract].description))
    lines = ["", "Plant contract (docs/contract.md; plant.map: contract name -> this FMU's name)"]
    lines += _table(["contract", "causality", "unit", "this FMU", "note"], rows)
    if suggestions:
        lines += ["", "Suggested plant.map (the best candidates by name, description and unit: check each)", "  map:"]
        width = max(len(str(entry)) for entry, _ in suggestions)
        lines += [f"    {entry}".ljust(width + 4) + (f"  # {description}" if description else "") for entry, description in suggestions]
    elif all(r[4] == "same name" for r in rows):
        lines.append("  every contract name is present: plant.map can stay empty")
    return lines


def format_description(d: dict[str, Any], *, all_variables: bool = False) -> str:
    """Aligned text of :func:`describe_fmu`'s result.

    Parameters
    ----------
    all_variables
        List every scalar variable; by default indexed variables are collapsed into one line
        per array, e.g. ``G[1..32,1..32] (1024)``, with the range of their start values.
    """
    lines = [Path(d["file"]).name]
    identifiers = ", ".join(f"{ident} ({kind})" for kind, ident in d["modelIdentifiers"].items())
    experiment = d["defaultExperiment"]
    header = [
        ("file", d["file"]),
        ("FMI version", d["fmiVersion"]),
        ("model name", d["modelName"]),
        ("model identifier", identifiers),
        ("kinds", ", ".join(d["kinds"]) or "none"),
        ("GUID", d["guid"]),
        ("generation tool", d["generationTool"]),
        ("generated", d["generationDateAndTime"]),
        ("author", d["author"]),
        ("version", d["version"]),
        ("description", d["description"]),
        ("platforms", ", ".join(d["platforms"])),
        ("default experiment", ", ".join(f"{k} {_text(v)}" for k, v in experiment.items()) if experiment else "none"),
        ("variables", ", ".join(f"{n} {c}" for c, n in d["counts"].items())),
    ]
    lines += _table(["", ""], [[k, _text(v)] for k, v in header if v])[1:]
    for kind, flags in d["capabilities"].items():
        lines += ["", f"{kind} capabilities"]
        lines += _table(["", ""], [[k, _text(v)] for k, v in flags.items()])[1:]
    if d["units"]:
        lines += ["", "Units"]
        lines += _table(
            ["", ""],
            [
                [u["name"], " ".join(f"{k}^{v}" if k not in ("factor", "offset") else f"{k} {v!r}" for k, v in u["baseUnit"].items())]
                for u in d["units"]
            ],
        )[1:]
    for causality, title in _SECTIONS:
        members = [v for v in d["variables"] if v["causality"] == causality]
        if not members:
            continue
        if causality in ("input", "output", "local", "independent"):
            columns = ["name", "type", "unit", "start", "variability", "description"]
        else:
            columns = ["name", "type", "unit", "start", "variability", "min", "max", "description"]
        entries = members if all_variables else _groups(members)
        rows = [_group_row(e, columns) if e.get("group") else _variable_row(e, columns) for e in entries]
        collapsed = "" if len(entries) == len(members) else "; arrays collapsed, --all lists each"
        lines += ["", f"{title} ({len(members)}{collapsed})"]
        lines += _table(columns, rows)
    if d["counts"].get("input"):
        lines += _contract_lines(d)
    if "Co-Simulation" not in d["kinds"]:
        lines += ["", "note: no Co-Simulation interface: this FMU cannot be a plant or disturbance here"]
    elif d["fmiVersion"] not in FMI_VERSIONS:
        lines += ["", f"note: FMI {d['fmiVersion']}: the workbench runs FMI {' and '.join(FMI_VERSIONS)} FMUs only"]
    return "\n".join(lines) + "\n"
