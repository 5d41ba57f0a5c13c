"""Closed loops of the saturation study, built by hand until ``controller.type: mpc`` is wired.

The setting of the saturation study (docs/results.md): AuvNonlinear at 1.54 m/s, design model
``remus`` at 1.54, 10 m deep in a JONSWAP sea (Tp 8 s, 8 equal-energy components, long-wave
forces), Q = I, R = 1, alpha = 0.1, 60 s; or the exact linear plant (AuvLinear with the REMUS
matrices at 1.54). The baseline is the built-in clipped LQR; the MPC replaces the loop's
controller block by a :class:`~cosim.control.plugins.PythonControllerBlock` running
:class:`cosim.control.mpc.MpcController`, which has its own observer, so it reads the wave
channels too.
"""

from __future__ import annotations

import copy
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.contract import DISTURBANCES
from cosim.control.mpc import MpcController, make
from cosim.control.plugins import ControllerContext, PythonControllerBlock
from cosim.plant.design_models import remus_model
from cosim.scenario.loading import validate
from cosim.sim.closed_loop import run_prepared
from cosim.sim.master import Connection, Master
from cosim.sim.prepare import Prepared, prepare
from cosim.yaml_files import read_yaml

BASE = ROOT / "scenarios" / "sea-states" / "remus-jonswap-odrc.yaml"
SPEED = 1.54


def study_scenario(
    *, Hs: float, seed: int, limit: float = 0.2374, stop: float = 60.0, plant: str = "AuvNonlinear", controller: str = "lqr"
) -> Any:
    """The study's scenario for one cell and seed (controller ``lqr`` or ``odrc``)."""
    data = copy.deepcopy(read_yaml(BASE))
    data["time"]["stop"] = stop
    data["disturbance"]["spectrum"].update(Hs=Hs, seed=seed)
    data["controller"]["type"] = controller
    data["controller"]["fin_limit"] = limit
    if controller == "lqr":
        data["controller"].pop("observer")
    if plant == "AuvNonlinear":
        data["plant"]["parameters"]["delta_max"] = limit  # the plant clips at its own delta_max
    else:
        A, B = remus_model(u=SPEED)
        parameters = {f"A[{i + 1},{j + 1}]": float(A[i, j]) for i in range(4) for j in range(4)}
        parameters.update({f"B[{i + 1},1]": float(B[i, 0]) for i in range(4)})
        data["plant"] = {"fmu": "AuvLinear", "parameters": parameters}
    data.pop("output")
    return validate(data, source=f"{BASE.name} (study cell)", base_dir=BASE.parent)


@dataclass
class Run:
    """One closed-loop run: its metrics, its wall time and, for the MPC, the solver's record."""

    rms_z: float
    saturated: float  # fraction of the steps with |delta_s| at the limit
    diverged: bool
    wall: float
    statistics: dict[str, Any] = field(default_factory=dict)
    solve_times: list[float] = field(default_factory=list)
    compute_times: list[float] = field(default_factory=list)


def _metrics(z: np.ndarray, fin: np.ndarray, limit: float, complete: bool) -> tuple[float, float, bool]:
    rms = float(np.sqrt(np.mean(z**2))) if complete else float("inf")
    # "Control lost": the run stopped (diverged) or the depth left a band no controller in the
    # study comes near when it keeps control (10 m, against RMS of a few decimetres).
    diverged = not complete or bool(np.max(np.abs(z)) > 10.0)
    return rms, float(np.mean(np.abs(fin) >= limit * (1.0 - 1e-9))), diverged


def run_builtin(prepared: Prepared) -> Run:
    """The scenario's own controller (the built-in clipped LQR), engine as the scenario says."""
    began = time.perf_counter()
    outcome = run_prepared(prepared)
    wall = time.perf_counter() - began
    result = outcome.result
    limit = prepared.scenario.controller.fin_limit
    rms, saturated, diverged = _metrics(result.column("z"), result.column("delta_s"), limit, result.status == "complete")
    return Run(rms, saturated, diverged, wall)


def mpc_context(prepared: Prepared) -> ControllerContext:
    """The context a factory gets for this scenario (its design model, sea, weights)."""
    scenario = prepared.scenario
    controller = scenario.controller
    assert prepared.design_plant is not None and prepared.exosystem is not None
    A, B = prepared.design_plant
    return ControllerContext(
        h=scenario.time.step,
        start=scenario.time.start,
        stop=scenario.time.stop,
        A=A,
        B=B,
        G=prepared.exosystem.G,
        H=prepared.exosystem.H,
        xi0=prepared.exosystem.xi0,
        fin_limit=controller.fin_limit,
        Q=np.asarray(controller.Q, dtype=float),
        R=np.asarray(controller.R, dtype=float),
        alpha=controller.alpha,
    )


def mpc_master(prepared: Prepared, controller: MpcController) -> Master:
    """The scenario's loop (prepared with ``lqr``: no observer block) with the MPC as its
    controller block, the wave channels connected to it."""
    loop = prepared.loop
    limit = prepared.scenario.controller.fin_limit
    components = [
        c if c.name != "controller" else PythonControllerBlock(lambda: controller, signals=controller.signals, with_waves=True, limit=limit)
        for c in loop.components()
    ]
    connections = [*loop.connections, *(Connection(f"waves.{d}", f"controller.{d}") for d in DISTURBANCES)]
    time_grid = prepared.scenario.time
    return Master(components, connections, start=time_grid.start, stop=time_grid.stop, step=time_grid.step, engine="python")


def run_mpc(prepared: Prepared, **parameters: Any) -> Run:
    """The MPC with ``parameters`` (fields of :class:`~cosim.control.mpc.MpcSettings`) in the
    scenario's loop; the wall time covers making the controller and the run."""
    began = time.perf_counter()
    controller = make(mpc_context(prepared), **parameters)
    result = mpc_master(prepared, controller).run()
    wall = time.perf_counter() - began
    limit = prepared.scenario.controller.fin_limit
    rms, saturated, diverged = _metrics(result.column("plant.z"), result.column("controller.delta_s"), limit, result.status == "complete")
    return Run(rms, saturated, diverged, wall, controller.statistics(), controller.solve_times, controller.compute_times)


def prepared_cell(**cell: Any) -> Prepared:
    """:func:`study_scenario` prepared."""
    return prepare(study_scenario(**cell))
