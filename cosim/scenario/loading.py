"""Scenario files to :class:`~cosim.scenario.model.Scenario`: read, check, resolve, type.

Everything is checked before any FMU is touched and every problem is reported at once, each
naming the file, the dotted key and what was expected; unknown keys are errors so typos are
caught. Relative paths resolve against the scenario file's directory.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from cosim.control.plugins import FactoryRef, factory_ref
from cosim.control.reference import Prefilter, ReferenceSchedule
from cosim.errors import InputError
from cosim.scenario.model import (
    DESIGNED_TYPES,
    OBJECT_TYPES,
    BiasSpec,
    ControllerSpec,
    DesignModelSpec,
    DisturbanceSpec,
    IntegralSpec,
    MasterSpec,
    ObserverSpec,
    OutputSpec,
    PlantSpec,
    Scenario,
    TimeGrid,
    field_defaults,
)
from cosim.scenario.schema import schema_problems
from cosim.scenario.semantics import semantic_problems
from cosim.yaml_files import copy_tree

__all__ = ["load_scenario", "resolve", "validate"]

_IDENTITY_4 = [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]


def _file_name(name: str) -> str:
    """A scenario name as the default result's file name: no path separators, not hidden, so that
    ``name: ../../x`` writes into ``results/`` like any other name."""
    return re.sub(r"[/\\]+", "-", name).lstrip(".-") or "run"


def resolve(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """Fill in defaults and make paths absolute, giving the mapping the metadata records.

    The defaults are those of the typed objects' fields (:func:`~cosim.scenario.model.field_defaults`),
    so that each is written once.
    """
    resolved = copy_tree(data)
    resolved["time"].setdefault("start", field_defaults(TimeGrid)["start"])
    plant = resolved["plant"]
    plant.setdefault("parameters", {})
    plant.setdefault("map", {})
    if plant["fmu"].endswith(".fmu"):
        plant["fmu"] = str((base_dir / plant["fmu"]).resolve())
    disturbance = resolved.get("disturbance")
    if isinstance(disturbance, dict):
        disturbance.setdefault("fmu", field_defaults(DisturbanceSpec)["fmu"])
        if disturbance["fmu"].endswith(".fmu"):
            disturbance["fmu"] = str((base_dir / disturbance["fmu"]).resolve())
    controller = resolved.setdefault("controller", {"type": "none"})
    kind = controller["type"]
    if kind in DESIGNED_TYPES or kind in OBJECT_TYPES:  # an object's context has the design model too
        controller.setdefault("design_model", {"model": "paper"})
        model = controller["design_model"]
        if not model:
            model["model"] = "paper"
        if "coefficients" in model:
            model["coefficients"] = str((base_dir / model["coefficients"]).resolve())
    if kind in DESIGNED_TYPES or kind == "mpc":
        controller.setdefault("Q", copy_tree(_IDENTITY_4))
        controller.setdefault("R", [[1.0]])
        controller.setdefault("alpha", field_defaults(ControllerSpec)["alpha"])
    if kind == "python":
        where, _, name = controller["factory"].rpartition(":")
        if where.endswith(".py"):
            controller["factory"] = f"{(base_dir / where).resolve()}:{name}"
        controller.setdefault("parameters", {})
    if kind == "fmu":
        if controller["fmu"].endswith(".fmu"):
            controller["fmu"] = str((base_dir / controller["fmu"]).resolve())
        controller.setdefault("map", {})
        controller.setdefault("parameters", {})
    if kind == "mpc":
        controller.setdefault("mpc", {})
    controller.setdefault("fin_limit", field_defaults(ControllerSpec)["fin_limit"])
    controller.setdefault("fin_rate_limit", field_defaults(ControllerSpec)["fin_rate_limit"])
    master = resolved.setdefault("master", {})
    for key, value in field_defaults(MasterSpec).items():
        master.setdefault(key, value)
    output = resolved.setdefault("output", {})
    output.setdefault("csv", f"results/{_file_name(resolved['name'])}.csv")
    output["csv"] = str((base_dir / output["csv"]).resolve())
    output.setdefault("every", field_defaults(OutputSpec)["every"])
    return resolved


def _name_problems(resolved: dict[str, Any], *, csv_from_name: bool) -> list[str]:
    """Paths of a resolved scenario that the operating system would refuse as too long: the files
    it reads, and those a run writes (named after ``name`` when ``output.csv`` is not given)."""
    from cosim.sim.output_paths import name_problem, written_name_problem

    controller = resolved["controller"]
    read = {
        "plant.fmu": resolved["plant"]["fmu"],
        "disturbance.fmu": (resolved.get("disturbance") or {}).get("fmu", ""),
        "controller.design_model.coefficients": controller.get("design_model", {}).get("coefficients", ""),
    }
    problems = [
        f"{key}: {problem}"
        for key, path in read.items()
        if os.path.isabs(path) and (problem := name_problem(path))  # absolute: a file path, resolved
    ]
    written = written_name_problem(Path(resolved["output"]["csv"]))
    if written and csv_from_name:
        problems.append(
            f"name: the result file is named after it (no output.csv given), and {written}; shorten the name or give output.csv"
        )
    elif written:
        problems.append(f"output.csv: {written}")
    return problems


def _disturbance(block: dict[str, Any], key: str) -> DisturbanceSpec:
    from cosim.waves.sea_state import parse_sea_state

    if "spectrum" in block:
        return DisturbanceSpec(
            fmu=block.get("fmu", "WaveExosystem"),
            tolerance=block.get("tolerance"),
            sea_state=parse_sea_state(block["spectrum"], where=f"{key}.spectrum"),
            depth=block.get("depth"),
            speed=block.get("speed"),
            heading=block.get("heading"),
        )
    return DisturbanceSpec(
        fmu=block.get("fmu", "WaveExosystem"), tolerance=block.get("tolerance"), G=block["G"], H=block["H"], xi0=block.get("xi0")
    )


def _observer(spec: Any) -> ObserverSpec | None:
    if spec is None:
        return None
    if spec == "ideal":
        return ObserverSpec(kind="ideal")
    common = {"method": spec.get("method", "predictor"), "xi0": tuple(spec["xi0"]) if "xi0" in spec else None}
    if "kalman" in spec:
        noise = spec["kalman"]
        return ObserverSpec(
            kind="kalman",
            process_noise=noise.get("process_noise", 1e-3),
            measurement_noise=noise.get("measurement_noise", 1e-4),
            **common,
        )
    poles = tuple(complex(*p) if isinstance(p, list) else p for p in spec["poles"])
    return ObserverSpec(kind="poles", poles=poles, **common)


def _design_model(model: dict[str, Any], plant: dict[str, Any]) -> DesignModelSpec:
    if "A" in model:
        return DesignModelSpec(model="matrices", A=model["A"], B=model["B"])
    kind = model.get("model", "remus")  # a coefficient file alone means the REMUS linearisation
    if kind == "paper":
        return DesignModelSpec(model="paper")
    if kind == "linearize":
        return DesignModelSpec(model="linearize", at=model.get("at", {}), tau=model.get("tau"), epsilon=model.get("epsilon"))
    # Without a speed of its own: the plant's parameter, else (None) the plant FMU's start value.
    speed = model.get("u", plant.get("parameters", {}).get("u"))
    speed = None if speed is None else float(speed)
    coefficients = Path(model["coefficients"]) if "coefficients" in model else None
    return DesignModelSpec(model="remus", u=speed, coefficients=coefficients)


def _mpc_factory(block: dict[str, Any]) -> FactoryRef:
    """The workbench's MPC as the factory of a controller object: ``controller.mpc`` and the
    fin rate limit as its settings, the Kalman observer's noises if the scenario gives them."""
    settings = dict(block["mpc"])
    if block.get("fin_rate_limit") is not None:
        settings["fin_rate_limit"] = float(block["fin_rate_limit"])
    kalman = (block.get("observer") or {}).get("kalman", {})
    for noise in ("process_noise", "measurement_noise"):
        if noise in kalman:
            settings[noise] = kalman[noise]
    return factory_ref("cosim.control.mpc:make", parameters=settings, base_dir=Path.cwd())


def _controller(block: dict[str, Any], plant: dict[str, Any]) -> ControllerSpec:
    kind = block["type"]
    designed_for_other_sea = "design_disturbance" in block
    designed = block.get("design_disturbance")
    common: dict[str, Any] = {
        "observer": _observer(block.get("observer")) if kind != "mpc" else None,
        "fin_limit": block.get("fin_limit"),
        "fin_rate_limit": block.get("fin_rate_limit"),
        "designed_for_other_sea": designed_for_other_sea,
        "design_disturbance": _disturbance(designed, "controller.design_disturbance") if designed is not None else None,
    }
    if "design_model" in block:
        common["design_model"] = _design_model(block["design_model"], plant)
    if kind == "python":
        factory = factory_ref(block["factory"], parameters=block["parameters"], base_dir=Path.cwd())
        alpha = float(block["alpha"]) if "alpha" in block else None  # in the context as given, else None
        return ControllerSpec(type="python", factory=factory, Q=block.get("Q"), R=block.get("R"), alpha=alpha, **common)
    if kind == "fmu":
        return ControllerSpec(type="fmu", fmu=block["fmu"], name_map=block["map"], parameters=block["parameters"], **common)
    if kind == "mpc":
        return ControllerSpec(type="mpc", factory=_mpc_factory(block), Q=block["Q"], R=block["R"], alpha=float(block["alpha"]), **common)
    if kind == "none":
        return ControllerSpec(type="none", **common)
    return ControllerSpec(type=kind, Q=block["Q"], R=block["R"], alpha=float(block["alpha"]), **common, **_law(block))


#: ``controller.anti_windup: true`` means this variant (the study in docs/results.md).
DEFAULT_ANTI_WINDUP = "scale"


def _law(block: dict[str, Any]) -> dict[str, Any]:
    """A designed controller's integral, anti-windup and bias estimate, typed."""
    law: dict[str, Any] = {}
    integral = block.get("integral")
    if integral is not None:
        law["integral"] = IntegralSpec(**integral)
    anti_windup = block.get("anti_windup", False)
    if anti_windup is not False:
        law["anti_windup"] = DEFAULT_ANTI_WINDUP if anti_windup is True else anti_windup
    if "tracking_time" in block:
        law["tracking_time"] = float(block["tracking_time"])
    bias = block.get("bias_estimate")
    if bias not in (None, False):
        law["bias_estimate"] = BiasSpec() if bias is True else BiasSpec(**bias)
    return law


def _reference(block: dict[str, Any] | None) -> ReferenceSchedule | None:
    if block is None:
        return None
    prefilter = block.get("prefilter")
    return ReferenceSchedule(
        times=tuple(float(t) for t, _ in block["z"]),
        depths=tuple(float(z) for _, z in block["z"]),
        interpolation=block.get("interpolation", "step"),
        prefilter=None if prefilter is None else Prefilter(**prefilter),
    )


def typed(resolved: dict[str, Any], *, source: str) -> Scenario:
    """The typed form of a checked, resolved mapping (from :func:`resolve`)."""
    time, plant, output = resolved["time"], resolved["plant"], resolved["output"]
    disturbance = resolved.get("disturbance")
    return Scenario(
        name=resolved["name"],
        description=resolved.get("description", ""),
        time=TimeGrid(start=float(time["start"]), stop=float(time["stop"]), step=float(time["step"])),
        plant=PlantSpec(
            fmu=plant["fmu"],
            tolerance=plant.get("tolerance"),
            parameters=plant["parameters"],
            name_map=plant["map"],
            disturbance_inputs=plant.get("disturbance_inputs") or {},
            vehicle=plant.get("vehicle") or {},
        ),
        disturbance=_disturbance(disturbance, "disturbance") if isinstance(disturbance, dict) else None,
        controller=_controller(resolved["controller"], plant),
        master=MasterSpec(**resolved["master"]),
        output=OutputSpec(
            csv=Path(output["csv"]),
            every=int(output["every"]),
            signals=tuple(s for s in output["signals"] if s != "time") if output.get("signals") else None,
        ),
        source=source,
        document=resolved,
        reference=_reference(resolved.get("reference")),
    )


def validate(data: Any, *, source: str, base_dir: Path) -> Scenario:
    """Check a scenario mapping and return it typed; raise one InputError listing all problems.

    Parameters
    ----------
    data
        The mapping as read from YAML (not modified).
    source
        The file (or a label) that messages start with.
    base_dir
        What relative paths are relative to.
    """
    problems = schema_problems(data)
    if isinstance(data, dict):
        try:
            problems += [p for p in semantic_problems(data) if p not in problems]
        except (TypeError, AttributeError, KeyError):
            pass  # a section of the wrong type, already reported by the schema
    if problems:
        raise InputError([f"{source}: {p}" for p in problems])
    resolved = resolve(data, base_dir)
    problems = _name_problems(resolved, csv_from_name="csv" not in (data.get("output") or {}))
    if problems:
        raise InputError([f"{source}: {p}" for p in problems])
    try:
        return typed(resolved, source=source)
    except InputError as error:  # a file the scenario names (a controller's factory) is not there
        raise InputError([f"{source}: {p}" for p in error.problems]) from None


def load_scenario(path: Path | str) -> Scenario:
    """Read, check and resolve a scenario file."""
    from cosim.yaml_files import read_yaml

    path = Path(path)
    return validate(read_yaml(path), source=str(path), base_dir=path.resolve().parent)
