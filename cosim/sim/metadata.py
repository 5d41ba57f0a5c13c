"""What a result's metadata JSON records beside its CSV (``docs/results.md``).

The resolved scenario, the design (gains, eigenvalues, residuals, observer), the FMU files and
their sha256, the plant map, the sea state, package versions, and how the run ended.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

from cosim.contract import UNITS
from cosim.control.observer import observer_to_dict

if TYPE_CHECKING:
    from cosim.sim.master import RunResult
    from cosim.sim.prepare import Prepared

__all__ = ["RESULT_FORMAT", "design_metadata", "package_versions", "run_metadata"]

#: The ``format`` field of every result JSON.
RESULT_FORMAT = "auv-cosim-result/1"


def package_versions() -> dict[str, str]:
    """The versions of the packages a result depends on (from their installed metadata, so that
    recording them imports none of them)."""
    return dict(_package_versions())


@functools.cache
def _package_versions() -> dict[str, str]:
    # Looked up once per process: a few milliseconds each time, for every run of a batch.
    import platform
    from importlib.metadata import PackageNotFoundError, version

    import cosim

    versions = {"cosim": cosim.__version__}
    for package in ("fmpy", "numpy", "scipy", "pandas", "polars"):
        try:
            versions[package] = version(package)
        except PackageNotFoundError:
            versions[package] = "not installed"
    versions["python"] = platform.python_version()
    return versions


def design_metadata(prepared: Prepared) -> dict[str, Any] | None:
    """The design of a prepared scenario as plain data (gains, eigenvalues, residuals, Q, R, alpha,
    design model, observer); for a controller object (``python``, ``mpc``) what its context had
    (the design model, and Q, R, alpha where the scenario gives them, which the cost metrics then
    use); None otherwise."""
    controller = prepared.scenario.controller
    design = prepared.design
    if design is None:
        if controller.factory is None:
            return None
        given = {"Q": controller.Q, "R": controller.R, "alpha": controller.alpha}
        context = {key: value.tolist() if hasattr(value, "tolist") else value for key, value in given.items() if value is not None}
        return {**context, "design_model": prepared.design_model}
    assert controller.Q is not None and controller.R is not None
    design_info = design.to_dict()
    design_info.update(
        {
            "Q": controller.Q.tolist(),
            "R": controller.R.tolist(),
            "alpha": controller.alpha,
            # A and B beside where they came from, whatever the design model (docs/results.md).
            "design_model": _with_matrices(prepared),
            "feedforward": controller.feedforward,
        }
    )
    if prepared.observer is not None:
        design_info["observer"] = observer_to_dict(prepared.observer)
    return design_info


def controller_metadata(prepared: Prepared) -> dict[str, Any]:
    """What ran as the controller: its type, and for a controller of one's own where it came
    from (the factory's file and its sha256, its parameters, the signals it reports; the
    controller FMU's map)."""
    from cosim.sim.prepare import FmuController, PythonController

    controller = prepared.scenario.controller
    record: dict[str, Any] = {"type": controller.type}
    plugin = prepared.plugin
    if isinstance(plugin, PythonController):
        factory = plugin.factory
        record.update(
            factory=factory.spec,
            file=None if factory.path is None else str(factory.path),
            module=factory.module,
            sha256=factory.sha256,
            parameters=dict(factory.parameters),
            signals=list(plugin.signals),
        )
    elif isinstance(plugin, FmuController):
        record.update(
            fmu=str(plugin.fmu.path),
            sha256=plugin.fmu.sha256,
            parameters=dict(controller.parameters),
            map={"fin": vars(plugin.mapping.fin), "inputs": [vars(m) for m in plugin.mapping.inputs]},
        )
    return record


def _with_matrices(prepared: Prepared) -> dict[str, Any]:
    record = dict(prepared.design_model)
    if prepared.design_plant is not None:
        A, B = prepared.design_plant
        record.update({"A": A.tolist(), "B": B.tolist()})
    return record


def run_metadata(prepared: Prepared, result: RunResult, elapsed: float, *, columns: list[str] | None = None) -> dict[str, Any]:
    """The metadata of one run of ``prepared`` that ended as ``result`` after ``elapsed`` s.

    ``columns`` are the result file's columns (default ``result.columns``).
    """
    scenario = prepared.scenario
    controller = scenario.controller
    fmus = {"plant": {"path": str(prepared.plant.path), "sha256": prepared.plant.sha256}}
    if prepared.waves is not None:
        fmus["disturbance"] = {"path": str(prepared.waves.path), "sha256": prepared.waves.sha256}
    from cosim.sim.prepare import FmuController

    plugin = controller_metadata(prepared)
    warnings = list(prepared.plant_map.warnings)
    if isinstance(prepared.plugin, FmuController):
        fmus["controller"] = {"path": str(prepared.plugin.fmu.path), "sha256": prepared.plugin.fmu.sha256}
        warnings += prepared.plugin.mapping.warnings
    design_info = design_metadata(prepared)
    mapping = prepared.plant_map
    return {
        "format": RESULT_FORMAT,
        "name": scenario.name,
        "status": result.status,
        "reason": result.reason,
        "steps_completed": result.steps,
        "wall_time_s": elapsed,
        "scenario": scenario.document,
        "source": scenario.source,
        "design": design_info,
        "controller": {**plugin, **({"statistics": result.statistics["controller"]} if "controller" in result.statistics else {})},
        "fin_limit": controller.fin_limit,
        "rows": result.rows,
        "units": {c: UNITS.get(c, "1") for c in (columns or result.columns)},
        "fmus": fmus,
        "master": {
            "algorithm": scenario.master.algorithm,
            "step": scenario.time.step,
            "engine": result.engine,
            "engine_reason": result.engine_reason,
        },
        "warnings": warnings + result.warnings,
        "plant_map": {
            "fin": vars(mapping.fin),
            "states": [vars(m) for m in mapping.states],
            "disturbances": [vars(m) for m in mapping.disturbances],
            "disturbance_inputs": mapping.disturbance_matrix,
        },
        "wave": prepared.wave_info,
        "versions": package_versions(),
    }
