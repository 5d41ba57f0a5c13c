"""An FMU that ends the simulation itself (the Reference FMUs' Stair at t = 9; FMI 2.0: fmi2Discard
with fmi2Terminated, FMI 3.0: terminateSimulation): the run is complete, keeps the row the last
step led to, and both engines agree with each other and with FMPy (docs/ssp.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from ending_fmu import write_ending_system
from fmpy import simulate_fmu

from cosim.cli import main
from cosim.fmu.slave import FmuSlave
from cosim.sim.master import Master
from cosim.sim.result_files import read_csv

OUTPUTS = ["w", "q", "theta", "z"]


def _run(plant: Path, waves: Path, *, end_at: float, engine: str, algorithm: str = "jacobi"):
    """The ending plant stepped first, so the waves' step after it must still be done."""
    components = [
        FmuSlave(plant, name="plant", inputs=["F_w"], outputs=OUTPUTS, start_values={"end_at": end_at, "theta0": 0.5}),
        FmuSlave(waves, name="waves", outputs=["F_w"]),
    ]
    master = Master(components, [], start=0.0, stop=1.0, step=0.01, engine=engine, algorithm=algorithm, input_values={"plant.F_w": 0.0})
    return master.run()


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("version", [2, 3])
def test_the_row_the_last_step_led_to_is_kept_and_the_run_is_complete(ending_fmus, wave_fmu, version, algorithm):
    full = _run(ending_fmus[version], wave_fmu, end_at=-1.0, engine="python", algorithm=algorithm)
    assert full.status == "complete" and full.reason is None and len(full.data) == 101
    runs = {engine: _run(ending_fmus[version], wave_fmu, end_at=0.5, engine=engine, algorithm=algorithm) for engine in ("python", "native")}
    for engine, result in runs.items():
        assert result.engine == engine and result.status == "complete", (engine, result.reason)
        assert result.steps == 50 and len(result.data) == 51 and result.data[-1, 0] == 0.5
        how = "fmi2DoStep returned fmi2Discard with fmi2Terminated" if version == 2 else "fmi3DoStep set terminateSimulation"
        assert result.reason == f"plant (AuvEnds.fmu) ended the simulation at t = 0.5 ({how}); the last row is t = 0.5"
        # Every column, the waves' too (stepped after the plant ended), is the run that goes on.
        assert np.array_equal(result.data, full.data[:51]), engine
    assert np.array_equal(runs["python"].data, runs["native"].data)


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_keeps_the_same_rows(ending_fmus, version):
    """A second importer: FMPy's simulate_fmu stops at the FMU's last successful time too."""
    theirs = simulate_fmu(
        str(ending_fmus[version]), stop_time=1.0, output_interval=0.01, start_values={"end_at": 0.5, "theta0": 0.5}, output=OUTPUTS
    )
    ours = Master(
        [FmuSlave(ending_fmus[version], name="plant", outputs=OUTPUTS, start_values={"end_at": 0.5, "theta0": 0.5})],
        [],
        start=0.0,
        stop=1.0,
        step=0.01,
    ).run()
    assert len(theirs) == len(ours.data) == 51 and theirs["time"][-1] == ours.data[-1, 0] == 0.5
    for i, name in enumerate(OUTPUTS):
        assert np.array_equal(theirs[name], ours.data[:, 1 + i]), name
    assert np.max(np.abs(theirs["theta"])) > 0.1  # the plant moved


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_that_ends_within_a_step_keeps_the_rows_before_it(ending_fmus, wave_fmu, version, algorithm):
    for engine in ("python", "native"):
        result = _run(ending_fmus[version], wave_fmu, end_at=0.505, engine=engine, algorithm=algorithm)
        assert result.status == "complete" and len(result.data) == 51 and result.data[-1, 0] == 0.5, engine
        assert result.reason.startswith("plant (AuvEnds.fmu) ended the simulation at t = 0.505 (")
        assert result.reason.endswith("; the last row is t = 0.5")


@pytest.mark.parametrize("version", [2, 3])
def test_cosim_run_of_a_system_the_fmu_ends_is_complete(ending_fmus, tmp_path, capsys, version):
    archive = write_ending_system(tmp_path / "ends.ssp", ending_fmus[version])
    assert main(["run", str(archive), "-o", str(tmp_path / "ends.csv")]) == 0
    out = capsys.readouterr().out
    assert "ends: complete, 50 steps" in out and "stair (AuvEnds.fmu) ended the simulation at t = 0.5" in out
    rows = read_csv(tmp_path / "ends.csv")
    metadata = json.loads((tmp_path / "ends.json").read_text())
    assert len(rows) == 51 and rows["time"].iloc[-1] == 0.5 and not (tmp_path / "ends.incomplete.csv").exists()
    assert metadata["status"] == "complete" and metadata["steps_completed"] == 50
    assert metadata["reason"].startswith("stair (AuvEnds.fmu) ended the simulation at t = 0.5")


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_an_fmu_that_ends_the_run_for_an_error_it_logged_is_a_failure(zoo, algorithm):
    """PythonFMU answers a do_step that returns False with fmi2Discard and fmi2Terminated true;
    FailsAt logs an error first: that end is a failure, in both engines."""
    for engine in ("python", "native"):
        fails = FmuSlave(zoo["FailsAt"], name="plant", outputs=["y"])
        result = Master([fails], [], start=0.0, stop=0.2, step=0.01, engine=engine, algorithm=algorithm).run()
        assert result.engine == engine and result.status == "incomplete" and result.steps == 5
        assert result.reason == "plant (FailsAt.fmu): fmi2DoStep returned fmi2Discard: FailsAt: the valve jammed at t = 0.05"
