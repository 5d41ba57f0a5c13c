"""The paper's case 1 (ODRC with its observer) as every step-cost loop runs it.

One prepared scenario and, made once per benchmark run with the project's own command, the two
exports that let other engines run the same loop: the closed loop as an SSP archive (plant, waves,
controller FMU) and the controller with its observer as an FMU.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from child_process import COSIM

from cosim.scenario import load_scenario
from cosim.sim.prepare import Prepared, prepare

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper" / "paper-case1-odrc.yaml"
H = 0.01


def prepared_case() -> Prepared:
    """The scenario prepared once: design, observer, FMUs located."""
    return prepare(load_scenario(SCENARIO))


def components_by_name(prepared: Prepared) -> dict[str, Any]:
    """Fresh components of the closed loop by name: observer, waves, plant, controller."""
    components = prepared.loop.components()
    by_name = {c.name: c for c in components}
    if sorted(by_name) != ["controller", "observer", "plant", "waves"]:
        raise RuntimeError(f"expected the paper case's four components, found {sorted(by_name)}")
    return by_name


@dataclass(frozen=True)
class Exports:
    """The case exported by `cosim export` and `cosim export-controller`."""

    ssp: Path
    controller: Path


def export_case(directory: Path) -> Exports:
    """Export the case into ``directory`` with the project's commands (as a user would)."""
    ssp, controller = directory / "paper-case1-odrc.ssp", directory / "ODRC.fmu"
    for command in (["export", str(SCENARIO), "-o", str(ssp)], ["export-controller", str(SCENARIO), "-o", str(controller)]):
        subprocess.run([str(COSIM), *command], check=True, capture_output=True, text=True)
    return Exports(ssp, controller)
