"""SSP test helpers: the controller variants of the paper's case 1, exports of them, and libcosim
running an SSP archive (``CosimExecution.from_ssp_file``).

libcosim initialises inside its first step and its last-value observer reports 0 before it, so
values are compared at t_1 ... t_N (see ``libcosim_support.py``). Slave indices do not follow the
SSD's order: they are looked up by instance name.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from libcosimpy._internal import get_last_error_message
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

#: The paper's case (1) with the ODRC and its observer (scenarios/paper/paper-case1-odrc.yaml).
PAPER_CASE_1: dict[str, Any] = {
    "name": "paper-case1-odrc",
    "time": {"start": 0.0, "stop": 30.0, "step": 0.01},
    "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 5.0}},
    "disturbance": {"fmu": "WaveExosystem", "G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
    "controller": {
        "type": "odrc",
        "design_model": {"model": "paper"},
        "Q": np.eye(4).tolist(),
        "R": [[1]],
        "alpha": 0.5,
        "observer": {"poles": [-2, -3]},
    },
    "output": {"csv": "results/paper-case1-odrc.csv"},
}


def _variant(name: str, **controller: Any) -> dict[str, Any]:
    document = copy.deepcopy(PAPER_CASE_1)
    document["name"] = name
    document["output"]["csv"] = f"results/{name}.csv"
    for key, value in controller.items():
        if value is None:
            document["controller"].pop(key, None)
        else:
            document["controller"][key] = value
    return document


#: Every controller type the export supports, on the paper's case (1).
CONTROLLER_VARIANTS: dict[str, dict[str, Any]] = {
    "lqr": _variant("case1-lqr", type="lqr", observer=None),
    "odrc-poles": _variant("case1-odrc"),
    "odrc-ideal": _variant("case1-odrc-ideal", observer="ideal"),
    # The fin limit goes with one of them, so it costs no build of its own. theta(0) = 5 rad needs
    # about 100 rad of fin at first: 50 rad saturates early on and the loop stays stable.
    "odrc-kalman": _variant(
        "case1-odrc-kalman", observer={"kalman": {"process_noise": 0.001, "measurement_noise": 0.0001}}, fin_limit=50.0
    ),
    "regulator": _variant("case1-regulator", type="regulator"),
}


#: The SSP 1.0 namespaces under the prefixes libcosim reads (and OMSimulator's, for its annotation).
_PREFIXES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}


def ssd_component(name: str, source: str, connectors: Mapping[str, str], parameters: Mapping[str, tuple[str, str]] | None = None) -> str:
    """An ssd:Component written by hand: connectors name -> kind (``"input"``, or ``"input Integer"``
    with its type element), parameters name -> (ssv type, value) in one inline parameter set."""
    lines = [f'<ssd:Component name="{name}" source="{source}">', "  <ssd:Connectors>"]
    for connector, kind in connectors.items():
        kind, _, type_element = kind.partition(" ")
        typed = f"<ssc:{type_element}/>" if type_element else ""
        lines.append(f'    <ssd:Connector name="{connector}" kind="{kind}">{typed}</ssd:Connector>')
    lines.append("  </ssd:Connectors>")
    if parameters:
        values = "".join(f'<ssv:Parameter name="{n}"><ssv:{kind} value="{v}"/></ssv:Parameter>' for n, (kind, v) in parameters.items())
        lines.append(
            f'  <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="{name}">'
            f"<ssv:Parameters>{values}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
        )
    return "\n".join(lines + ["</ssd:Component>"])


def ssd_document(
    name: str,
    components: Sequence[str],
    *,
    connections: Sequence[tuple[str, str]] = (),
    annotations: str = "",
    stop: float = 0.1,
    step: float | None = None,
) -> str:
    """A hand-written SSD of ``components`` (:func:`ssd_component`), connections ("a.y", "b.u"),
    system annotations, and a default experiment from 0 to ``stop`` (with the OSP step, if given)."""
    namespaces = " ".join(f'xmlns:{prefix}="{uri}"' for prefix, uri in _PREFIXES.items())
    wires = "".join(
        f'<ssd:Connection startElement="{a}" startConnector="{x}" endElement="{b}" endConnector="{y}"/>'
        for (a, _, x), (b, _, y) in ((s.partition("."), t.partition(".")) for s, t in connections)
    )
    osp = (
        '<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
        f'<osp:FixedStepAlgorithm baseStepSize="{step!r}"/></osp:Algorithm></ssc:Annotation></ssd:Annotations>'
        if step is not None
        else ""
    )
    return "\n".join(
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            f'<ssd:SystemStructureDescription {namespaces} version="1.0" name="{name}">',
            f'<ssd:System name="{name}">',
            "<ssd:Elements>",
            *components,
            "</ssd:Elements>",
            f"<ssd:Connections>{wires}</ssd:Connections>" if wires else "",
            annotations,
            "</ssd:System>",
            f'<ssd:DefaultExperiment startTime="0.0" stopTime="{stop!r}">{osp}</ssd:DefaultExperiment>',
            "</ssd:SystemStructureDescription>",
            "",
        ]
    )


def write_scenario(directory: Path, document: Mapping[str, Any]) -> Path:
    """A scenario file for ``document`` in ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{document['name']}.yaml"
    path.write_text(yaml.safe_dump(dict(document), sort_keys=False))
    return path


@dataclass(frozen=True)
class Study:
    """A scenario file and its exports: the SSP archive with the delay compensated (and, where
    made, the one that accepts it) and the controller FMU."""

    scenario: Path
    predict: Path
    controller: Path
    accept: Path | None = None


class LibcosimSspError(RuntimeError):
    """libcosim refused the archive or a step; the message carries libcosim's own words."""


def run_in_libcosim(archive: Path, steps: int, record: Mapping[str, Sequence[str]]) -> dict[str, np.ndarray]:
    """Run an SSP archive in libcosim for ``steps`` steps of its annotated step size.

    Returns, per instance, an array (steps, len(names)): row k - 1 holds the values at t_k.
    """
    log_output_level(CosimLogLevel.ERROR)
    try:
        execution = CosimExecution.from_ssp_file(str(archive))  # a str: libcosimpy cannot take a Path
    except AssertionError:
        raise LibcosimSspError(f"loading {archive}: {get_last_error_message()}") from None
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    references = {}
    for instance, names in record.items():
        by_name = {v.name.decode(): v.reference for v in execution.slave_variables(index[instance])}
        references[instance] = [by_name[n] for n in names]
    out = {instance: np.empty((steps, len(names))) for instance, names in record.items()}
    for k in range(steps):
        if not execution.step(1):
            raise LibcosimSspError(f"step {k + 1}: {get_last_error_message()}")
        for instance, refs in references.items():
            out[instance][k] = observer.last_real_values(index[instance], refs)
    del execution
    return out
