"""The paper case as one FMPy container FMU: plant, waves and the exported controller inside.

FMPy 0.3.32 builds containers with ``fmpy.container_fmu.cli.create_container_fmu`` (the older
``fmpy.fmucontainer.create_fmu_container`` is gone). Its container is a prebuilt library that
steps the nested FMUs and moves values along the connections itself, so an importer sees one
FMU with one doStep per communication step. What the configuration has to respect, read from
FMPy's sources:

- value reference 0 is ``time``: it must be the first model variable and must not be mapped;
- connections carry their connectors' type verbatim, and the container knows only FMI 3.0 type
  names, so FMI 2.0 ``Real`` connectors are passed as ``Float64``;
- ``create_container_fmu`` empties the folder it is given before it builds there.

The container is timed two ways: by ``fmpy.simulate_fmu`` (FMPy's Python loop, recording the
container's outputs every step), and by a bare loop of its fmi2DoStep and one fmi2GetReal of its
outputs per step, which leaves only the container's own work.
"""

from __future__ import annotations

import ctypes
import shutil
import time
from pathlib import Path

import attrs
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.container_fmu.cli import create_container_fmu
from fmpy.container_fmu.config import Component, Configuration, Connection
from fmpy.fmi2 import FMU2Slave
from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable, Unknown
from paper_case import H, components_by_name

from cosim.contract import DISTURBANCES
from cosim.contract import STATES as CONTRACT_STATES
from cosim.sim.prepare import Prepared

STATES, FORCES = list(CONTRACT_STATES), list(DISTURBANCES)
#: The container's outputs, as "instance.variable": what simulate_fmu records.
OUTPUTS = [f"plant.{s}" for s in STATES] + ["controller.delta_s"]
TOKEN = "{6c0d3b5e-3f0a-4e4b-9a43-c05e0000b013}"


def build_container(prepared: Prepared, controller_fmu: Path, directory: Path) -> Path:
    """The container FMU (FMI 2.0 CS) of the closed loop, built in ``directory``/container."""
    parts = components_by_name(prepared)
    files = {"waves": Path(parts["waves"].path), "plant": Path(parts["plant"].path), "controller": controller_fmu}
    descriptions = {name: read_model_description(str(path)) for name, path in files.items()}
    variables = {name: {v.name: v for v in d.modelVariables} for name, d in descriptions.items()}
    components = {name: Component(name=name, filename=files[name], modelDescription=descriptions[name]) for name in files}

    def connection(source: str, target: str) -> Connection:
        (a, a_port), (b, b_port) = source.split("."), target.split(".")
        return Connection(
            components[a],
            [attrs.evolve(variables[a][a_port], type="Float64")],
            components[b],
            [attrs.evolve(variables[b][b_port], type="Float64")],
        )

    connections = [connection(f"waves.{f}", f"plant.{f}") for f in FORCES]
    connections += [connection(f"waves.{f}", f"controller.{f}") for f in FORCES]
    connections += [connection(f"plant.{s}", f"controller.{s}") for s in STATES]
    connections.append(connection("controller.delta_s", "plant.delta_s"))

    model_variables = [ModelVariable(name="time", type="Real", causality="independent", variability="continuous")]
    mappings = {}
    for instance in ("waves", "plant"):  # the scenario's start values, as the container's parameters
        for name, value in parts[instance].start_values.items():
            inner = variables[instance][name]
            outer = ModelVariable(
                name=f"{instance}.{name}", type=inner.type, causality="parameter", variability="fixed", initial="exact", start=str(value)
            )
            model_variables.append(outer)
            mappings[outer] = [(components[instance], inner)]
    for output in OUTPUTS:
        instance, name = output.split(".")
        outer = ModelVariable(name=output, type="Real", causality="output", variability="continuous", initial="calculated")
        model_variables.append(outer)
        mappings[outer] = [(components[instance], variables[instance][name])]
    description = ModelDescription(
        fmiVersion="2.0",
        modelName="PaperCase1Container",
        instantiationToken=TOKEN,
        defaultExperiment=DefaultExperiment(startTime="0", stopTime="30", stepSize=str(H)),
        coSimulation=CoSimulation(modelIdentifier="container_fmu", fixedInternalStepSize=H),
        modelVariables=model_variables,
    )
    description.outputs = [Unknown(index=i + 1, variable=v) for i, v in enumerate(model_variables) if v.causality == "output"]
    description.initialUnknowns = list(description.outputs)
    build = directory / "container"
    build.mkdir(parents=True, exist_ok=True)
    target = directory / "PaperCase1Container.fmu"
    configuration = Configuration(
        parallelDoStep=False,
        modelDescription=description,
        components=list(components.values()),
        connections=connections,
        variableMappings=mappings,
    )
    create_container_fmu(configuration, build, target)
    return target


def simulate_loop(container: Path, steps: int) -> tuple[float, float]:
    """Seconds for ``fmpy.simulate_fmu`` of the container to t_N (set-up included), and theta at t_N."""
    began = time.perf_counter()
    result = simulate_fmu(str(container), start_time=0.0, stop_time=steps * H, output_interval=H, output=OUTPUTS)
    elapsed = time.perf_counter() - began
    if len(result) != steps + 1:
        raise RuntimeError(f"simulate_fmu returned {len(result)} rows, expected {steps + 1}")
    return elapsed, float(result["plant.theta"][-1])


def bare_loop(container: Path, steps: int) -> tuple[float, float]:
    """Seconds for ``steps`` fmi2DoStep + fmi2GetReal of the container (set-up excluded), and theta at t_N."""
    description = read_model_description(str(container))
    unzipdir = extract(str(container))
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=unzipdir, modelIdentifier="container_fmu", instanceName="container")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=steps * H)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    by_name = {v.name: v.valueReference for v in description.modelVariables}
    vrs = (ctypes.c_uint * len(OUTPUTS))(*[by_name[n] for n in OUTPUTS])
    values = (ctypes.c_double * len(OUTPUTS))()
    get = fmu.dll["fmi2GetReal"]
    get.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)]
    do_step = fmu.dll["fmi2DoStep"]
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    component, n = fmu.component, len(OUTPUTS)
    began = time.perf_counter()
    for k in range(steps):
        t = k * H
        if get(component, vrs, n, values) > 1 or do_step(component, t, (k + 1) * H - t, 1) > 1:
            raise RuntimeError(f"the container failed at step {k}")
    elapsed = time.perf_counter() - began
    get(component, vrs, n, values)
    theta = values[STATES.index("theta")]
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    return elapsed, theta
