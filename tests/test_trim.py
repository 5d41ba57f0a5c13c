"""Equilibria of plant FMUs (cosim.plant.trim) against closed forms and against simulation.

The vehicle with Fossen's names (tests/remus100_vehicle.py) has states outside the contract
(surge set by the propeller, roll tilted by the propeller's torque, the servos): its
equilibrium is known from its equations, solved here independently (scipy's fsolve on the
Python equations, not through the FMU). AuvNonlinear's is checked by simulating it, from the
start values printed, with FMPy.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from remus100_vehicle import N_NOMINAL, trim_point, vertical_plane_model

from cosim.cli import main
from cosim.errors import InputError
from cosim.fmu.slave import FmuSlave
from cosim.plant.linearize import linearize_fmu
from cosim.plant.trim import trim_fmu

FOSSEN = {"delta_s": "u_control[1]", "w": "nu[2]", "q": "nu[4]", "theta": "eta[4]", "z": "eta[2]"}
FOSSEN_ARGS = [f"--map={k}={v}" for k, v in FOSSEN.items()]


def test_the_equilibrium_of_every_state_of_a_6dof_vehicle(remus100_fmu: Path) -> None:
    trim = trim_fmu(remus100_fmu, name_map=FOSSEN, at={"z": 10.0})
    known = trim_point(depth=10.0)
    assert trim.x["w"] == pytest.approx(known["w"], abs=1e-10)
    assert trim.x["theta"] == pytest.approx(known["theta"], abs=1e-10)
    assert trim.x["q"] == pytest.approx(0.0, abs=1e-10) and trim.x["z"] == 10.0
    assert trim.u["delta_s"] == pytest.approx(known["delta_s"], abs=1e-10)
    # The states outside the contract: surge from the propeller, roll from its torque, the servos settled.
    assert trim.other["nu[0]"] == pytest.approx(known["u"], abs=1e-10)
    assert trim.other["eta[3]"] == pytest.approx(known["phi"], abs=1e-10)
    assert trim.other["u_actual[2]"] == pytest.approx(N_NOMINAL, abs=1e-8)
    assert trim.other["u_actual[1]"] == pytest.approx(known["delta_s"], abs=1e-10)
    assert abs(trim.other["nu[3]"]) < 1e-10 and abs(trim.other["nu[5]"]) < 1e-10
    # North, east and yaw: no derivative depends on them; they keep their start values.
    assert trim.held == {"eta[0]": 0.0, "eta[1]": 0.0, "eta[5]": 0.0}
    assert max(abs(v) for v in trim.residual.values()) < 1e-9
    assert max(trim.drift.values()) < 1e-8
    assert trim.start_values["nu0[0]"] == trim.other["nu[0]"] and trim.start_values["eta0[2]"] == 10.0
    assert trim.start_values["u_control[1]"] == trim.u["delta_s"]


def test_the_start_values_printed_start_the_plant_at_rest(remus100_fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An independent check by simulation: started with the printed start values (inputs held
    at theirs), the vehicle stays put for 20 s, its surge, roll and propeller too."""
    assert main(["trim", str(remus100_fmu), *FOSSEN_ARGS, "--at", "z=10"]) == 0
    out = capsys.readouterr().out
    block = out.split("(plant.parameters: initial-state parameters and inputs by the FMU's names)\n", 1)[1].split("\n\n")[0]
    parameters = yaml.safe_load(block)["parameters"]
    outputs = ["nu[0]", "nu[2]", "nu[3]", "nu[4]", "eta[2]", "eta[3]", "eta[4]", "u_actual[1]", "u_actual[2]"]
    slave = FmuSlave(remus100_fmu, name="check", outputs=outputs, start_values=parameters)
    slave.setup(0.0)
    try:
        first = np.array(slave.get_real(outputs))
        for k in range(200):
            slave.do_step(k * 0.1, 0.1)
        last = np.array(slave.get_real(outputs))
    finally:
        slave.terminate()
    known = trim_point(depth=10.0)
    np.testing.assert_allclose(first[[0, 5, 6]], [known["u"], known["phi"], known["theta"]], rtol=0, atol=1e-9)
    np.testing.assert_allclose(last, first, rtol=0, atol=1e-7)
    assert "held at their start values (no derivative depends on them): eta[0] 0 (north position)" in out
    assert re.search(r"other states: .*nu\[0\] 2\.00002 \(surge velocity\)", out)
    assert "design_model: {model: linearize, at: {w: " in out


def test_linearize_at_the_equilibrium_measures_the_fin_lag(remus100_fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["linearize", str(remus100_fmu), *FOSSEN_ARGS, "--at", "z=10", "--trim", "--json"]) == 2
    data = json.loads(capsys.readouterr().out)
    known = trim_point(depth=10.0)
    A, B = vertical_plane_model(known)
    assert data["trimmed"]["x"]["theta"] == pytest.approx(known["theta"], abs=1e-10)
    assert data["validation"]["horizon"] == 1.0  # at an equilibrium the whole horizon is checked
    model = data["input_dynamics"]["delta_s"]
    assert model["kind"] == "lag" and model["time_constant"] == pytest.approx(0.1, rel=1e-4)
    np.testing.assert_allclose(data["A"], A, rtol=0, atol=1e-4)
    np.testing.assert_allclose(data["B"], B, rtol=0, atol=1e-4)


def test_a_fast_servo_gives_a_design_model(remus100_fmu: Path) -> None:
    """With a 1 ms servo the linear model predicts the vehicle at its equilibrium, and equals the closed form."""
    parameters = {"T_delta": 1e-3}
    trim = trim_fmu(remus100_fmu, name_map=FOSSEN, at={"z": 10.0}, parameters=parameters)
    lin = linearize_fmu(remus100_fmu, name_map=FOSSEN, at=trim.at, parameters=parameters | trim.other_start_values())
    A, B = vertical_plane_model(trim_point(depth=10.0))
    assert lin.predicts and lin.horizon == 1.0
    np.testing.assert_allclose(lin.A, A, rtol=0, atol=1e-4)
    np.testing.assert_allclose(lin.B, B, rtol=0, atol=2e-3)  # the 1 ms lag, neglected
    assert lin.controllability().controllable


@pytest.mark.parametrize("u", [2.0, 1.54])
def test_auv_nonlinear_trims_where_it_stays(auv_nonlinear_fmu: Path, u: float) -> None:
    trim = trim_fmu(auv_nonlinear_fmu, parameters={"u": u}, at={"z": 10.0})
    assert trim.other == {} and trim.held == {}  # its only states are the contract's
    assert abs(trim.u["delta_s"]) < 0.2374  # within the fin limit
    # z' = w cos(theta) - u sin(theta) = 0 at constant depth.
    assert trim.x["w"] * math.cos(trim.x["theta"]) == pytest.approx(u * math.sin(trim.x["theta"]), abs=1e-10)
    slave = FmuSlave(auv_nonlinear_fmu, name="check", outputs=["w", "q", "theta", "z"], start_values=trim.start_values | {"u": u})
    slave.setup(0.0)
    try:
        for k in range(500):
            slave.do_step(k * 0.01, 0.01)
        after = np.array(slave.get_real(["w", "q", "theta", "z"]))
    finally:
        slave.terminate()
    np.testing.assert_allclose(after, [trim.x[s] for s in ("w", "q", "theta", "z")], rtol=0, atol=1e-7)
    # Linearised there, the whole horizon follows the linear model.
    lin = linearize_fmu(auv_nonlinear_fmu, parameters={"u": u}, at=trim.at)
    assert lin.predicts and lin.horizon == 1.0 and np.abs(lin.f_trim).max() < 1e-9


def test_no_equilibrium_is_said_so(remus100_fmu: Path) -> None:
    with pytest.raises(
        InputError, match=r"no equilibrium found with theta = 0\.3, z = 10: 12 conditions in 11 unknowns, .*the derivative of \w+ is still"
    ):
        trim_fmu(remus100_fmu, name_map=FOSSEN, at={"theta": 0.3, "z": 10.0})


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["trim", "AuvLinear", "--at", "thta=1"], r"'thta' is not a contract state or input \(closest: theta"),
        (["trim", "AuvLinear", "--state", "w"], r"--state w: a contract state"),
        (["trim", "AuvLinear", "--state", "A[1,1]"], r"--state A\[1,1\]: expected a Real output of AuvLinear\.fmu"),
        (["trim", "AuvLinear", "--input", "F_x"], r"inputs: 'F_x' is not a contract name"),
        (["trim", "AuvLinear", "--check", "0"], r"expected a finite number > 0"),
    ],
)
def test_cli_trim_bad_input(argv: list[str], pattern: str, capsys: pytest.CaptureFixture[str]) -> None:
    try:
        code = main(argv)
    except SystemExit as stop:
        code = stop.code
    assert code == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and captured.out == ""
    assert re.search(pattern, captured.err), captured.err


def test_the_printed_operating_point_holds_the_closed_loop_at_the_equilibrium(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """AuvNonlinear at 1.54 m/s trimmed at 10 m needs -0.15 rad of fin against its net buoyancy.
    With the printed start values and plant.map offsets, an LQR designed about level flight
    commands 0 at the loop's zero, so the plant gets the trim fin and the run stays there; without
    the offsets the same LQR starts from the fin's zero and the depth runs off."""
    from cosim.scenario import load_scenario
    from cosim.sim.closed_loop import run_scenario

    assert main(["trim", "AuvNonlinear", "--param", "u=1.54", "--at", "z=10"]) == 0
    out = capsys.readouterr().out
    parameters = yaml.safe_load(
        out.split("(plant.parameters: initial-state parameters and inputs by the FMU's names)\n", 1)[1].split("\n\n")[0]
    )
    offsets = yaml.safe_load(out.split("z_ref and the CSV then count from it)\n", 1)[1])["map"]
    assert offsets["delta_s"]["offset"] == pytest.approx(-0.1523, abs=1e-4) and offsets["z"] == {"name": "z", "offset": 10.0}

    def run(name: str, plant_map: dict) -> np.ndarray:
        document = {
            "name": name,
            "time": {"start": 0.0, "stop": 20.0, "step": 0.01},
            "plant": {"fmu": "AuvNonlinear", "parameters": {**parameters["parameters"], "u": 1.54}, "map": plant_map},
            "controller": {"type": "lqr", "design_model": {"model": "remus"}, "alpha": 0.1, "fin_limit": 0.2374},
            "output": {"csv": str(tmp_path / f"{name}.csv")},
        }
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(document))
        return run_scenario(load_scenario(tmp_path / f"{name}.yaml")).result.column("z")

    held = run("held", offsets)
    assert np.max(np.abs(held)) < 1e-6  # the loop's z is the depth below 10 m
    plain = run("plain", {"z": {"name": "z", "offset": 10.0}})
    assert np.max(np.abs(plain)) > 1e-2
