"""Design models linearised from plant FMUs, against the matrices they were built from.

AuvLinear must give back its A and B parameters, AuvNonlinear the coefficient-based
linearisation ``remus_model(u)``, and a vehicle from another exporter (PythonFMU, other names,
pitch in degrees) the paper's eq. 31 through a map. The derivative at the trim point is checked
against closed forms (``A x* + B u*`` and the net buoyancy through the mass matrix).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from foreign_vehicle import CONTRACT_MAP, INITIAL_STATES, INPUTS, OUTPUTS, build_foreign_vehicle
from scipy.linalg import expm

from cosim.cli import main
from cosim.errors import InputError
from cosim.fmu.slave import FmuSlave
from cosim.plant.design_models import load_coefficients, mass_matrix, paper_model, remus_model
from cosim.plant.linearize import Linearization, controllability, linearize_fmu

DEG = 180.0 / math.pi


@pytest.fixture(scope="session")
def foreign_vehicle_stateless_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same vehicle without canGetAndSetFMUstate."""
    return build_foreign_vehicle(tmp_path_factory.mktemp("foreign-stateless"), state_handling=False, name="Stateless")


@pytest.fixture(scope="session")
def foreign_vehicle_no_initial_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same vehicle without initial-state parameters."""
    return build_foreign_vehicle(tmp_path_factory.mktemp("foreign-noinit"), initial_states=False, name="NoInitialState")


def foreign_map(*, initial_states: bool = True) -> dict:
    """plant.map of the foreign vehicle, pitch declared in degrees."""
    mapping: dict = dict(CONTRACT_MAP)
    mapping["theta"] = {"name": "pitch_deg", "unit": "deg"}
    mapping["theta0"] = {"name": "pitch_deg_0", "unit": "deg"}
    if not initial_states:
        for key in ("w0", "q0", "theta0", "z0"):
            del mapping[key]
    return mapping


def max_error(lin: Linearization, A: np.ndarray, B: np.ndarray) -> float:
    return max(float(np.abs(lin.A - A).max()), float(np.abs(lin.B - B).max()))


# ---------------------------------------------------------------------------- AuvLinear


def test_auv_linear_gives_back_its_matrices(auv_linear_fmu: Path) -> None:
    A, B = paper_model()
    lin = linearize_fmu(auv_linear_fmu)
    assert max_error(lin, A, B) < 1e-6
    assert lin.states == ("w", "q", "theta", "z") and lin.inputs == ("delta_s",)
    assert np.abs(lin.f_trim).max() < 1e-9  # x* = 0, u* = 0 is an equilibrium
    assert lin.perturbation == "fmu-state" and lin.reinitialisation == "fmi2Reset"
    assert lin.evaluations == 1 + 2 * 4 + 2 * 2  # the trim point, the states, the input at tau and 2 tau
    assert lin.predicts and lin.horizon == 1.0 and lin.input_models[0].kind == "none"


def test_auv_linear_with_other_parameters(auv_linear_fmu: Path) -> None:
    rng = np.random.default_rng(4)
    A = rng.uniform(-2.0, 2.0, (4, 4))
    B = rng.uniform(-1.0, 1.0, (4, 1))
    parameters = {f"A[{i + 1},{j + 1}]": A[i, j] for i in range(4) for j in range(4)}
    parameters |= {f"B[{i + 1},1]": B[i, 0] for i in range(4)}
    lin = linearize_fmu(auv_linear_fmu, parameters=parameters)
    assert max_error(lin, A, B) < 1e-6
    assert lin.parameters == parameters


def test_auv_linear_disturbance_columns_are_the_identity(auv_linear_fmu: Path) -> None:
    lin = linearize_fmu(auv_linear_fmu, inputs=("delta_s", "F_w", "F_q", "F_theta", "F_z"))
    _, B = paper_model()
    assert np.abs(lin.B - np.hstack([B, np.eye(4)])).max() < 1e-6


def test_derivative_at_a_trim_point_away_from_zero(auv_linear_fmu: Path) -> None:
    A, B = paper_model()
    at = {"w": 0.1, "q": -0.05, "theta": 0.3, "z": 10.0, "delta_s": 0.02}
    # Far from zero the outputs' round-off ~ eps |x*| / (tau epsilon) asks for larger steps.
    lin = linearize_fmu(auv_linear_fmu, at=at, tau=1e-4, epsilon=1e-5)
    x = np.array([at[s] for s in ("w", "q", "theta", "z")])
    assert max_error(lin, A, B) < 1e-6
    f = A @ x + B[:, 0] * at["delta_s"]
    # The Richardson derivative's truncation error is tau^2 x''' / 3 with x''' = A^2 f.
    truncation = lin.tau**2 / 3 * np.abs(A @ A @ f)
    assert np.all(np.abs(lin.f_trim - f) <= 1.1 * truncation + 1e-10)
    assert lin.x_trim.tolist() == x.tolist() and lin.u_trim.tolist() == [0.02]


def test_a_subset_of_the_states(auv_linear_fmu: Path) -> None:
    A, B = paper_model()
    lin = linearize_fmu(auv_linear_fmu, states=("q", "w"), at={"theta": 0.1})
    order = [1, 0]
    assert max_error(lin, A[np.ix_(order, order)], B[order]) < 1e-6
    # The other states still sit at the trim point: theta = 0.1 drives w' and q'.
    assert np.abs(lin.f_trim - A[order, 2] * 0.1).max() < 1e-9


# ---------------------------------------------------------------------------- AuvNonlinear


@pytest.mark.parametrize("u", [2.0, 1.54])
def test_auv_nonlinear_gives_the_coefficient_model(auv_nonlinear_fmu: Path, u: float) -> None:
    A, B = remus_model(u=u)
    lin = linearize_fmu(auv_nonlinear_fmu, parameters={"u": u})
    assert max_error(lin, A, B) < 1e-4
    # Straight and level flight is a trim point, not an equilibrium: the net buoyancy W - B
    # accelerates heave and pitch through the mass matrix, and the central differences remove it.
    c = load_coefficients()
    expected = np.linalg.solve(mass_matrix(c), [c["W"] - c["B"], 0.0, 0.0, 0.0])
    assert np.abs(lin.f_trim - expected).max() < 1e-8
    assert abs(lin.f_trim[0]) > 0.1


def test_state_save_and_reinitialisation_agree(auv_nonlinear_fmu: Path) -> None:
    saved = linearize_fmu(auv_nonlinear_fmu, at={"delta_s": 0.05})
    again = linearize_fmu(auv_nonlinear_fmu, at={"delta_s": 0.05}, use_fmu_state=False)
    assert (saved.perturbation, again.perturbation) == ("fmu-state", "reinitialise")
    np.testing.assert_allclose(again.A, saved.A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(again.B, saved.B, rtol=0, atol=1e-12)
    np.testing.assert_allclose(again.f_trim, saved.f_trim, rtol=0, atol=1e-12)


def test_initial_state_parameters_in_parameters_are_overridden(auv_linear_fmu: Path) -> None:
    lin = linearize_fmu(auv_linear_fmu, parameters={"theta0": 5.0})
    A, B = paper_model()
    assert max_error(lin, A, B) < 1e-6
    assert lin.x_trim[2] == 0.0
    assert "theta0" not in lin.parameters
    assert any("theta0" in w for w in lin.warnings)


# ---------------------------------------------------------------------------- a foreign vehicle


def test_foreign_vehicle_follows_auv_linear(foreign_vehicle_fmu: Path, auv_linear_fmu: Path) -> None:
    # The same run in both FMUs: an initial pitch, a fin ramp and constant disturbances.
    h, steps = 0.01, 300
    pitch0 = 0.2
    forces = np.array([0.1, -0.2, 0.05, 0.3])
    ours = FmuSlave(
        auv_linear_fmu,
        name="ours",
        inputs=["delta_s", "F_w", "F_q", "F_theta", "F_z"],
        outputs=["w", "q", "theta", "z"],
        start_values={"theta0": pitch0},
    )
    theirs = FmuSlave(
        foreign_vehicle_fmu, name="theirs", inputs=list(INPUTS), outputs=list(OUTPUTS), start_values={"pitch_deg_0": pitch0 * DEG}
    )
    results = []
    for slave in (ours, theirs):
        inputs, outputs = np.zeros(5), np.zeros(4)
        slave.setup(0.0)
        stepping = slave.bind(inputs=inputs, outputs=outputs)
        trajectory = np.zeros((steps + 1, 4))
        try:
            for k in range(steps + 1):
                stepping.read(k * h)
                trajectory[k] = outputs
                inputs[0] = 0.01 * math.sin(k * h)
                inputs[1:] = forces
                if k < steps:
                    stepping.step(k * h, h)
        finally:
            slave.terminate()
        results.append(trajectory)
    ours_x, theirs_x = results
    theirs_x[:, 2] /= DEG
    # An independent propagation of the first step: expm of the augmented system.
    A, B = paper_model()
    M = np.zeros((9, 9))
    M[:4, :4], M[:4, 4], M[:4, 5:] = A, B[:, 0], np.eye(4)
    E = expm(M * h)
    x1 = E[:4, :4] @ np.array([0, 0, pitch0, 0]) + E[:4, 4:] @ np.r_[0.0, forces]
    assert np.abs(ours_x[1] - x1).max() < 1e-14
    scale = np.abs(ours_x).max()
    assert np.abs(theirs_x - ours_x).max() <= 1e-12 * scale


def test_foreign_vehicle_linearises_through_the_map(foreign_vehicle_fmu: Path) -> None:
    A, B = paper_model()
    lin = linearize_fmu(foreign_vehicle_fmu, name_map=foreign_map())
    assert max_error(lin, A, B) < 1e-6
    assert lin.variables["theta"] == {"name": "pitch_deg", "scale": pytest.approx(DEG)}
    assert lin.variables["delta_s"]["name"] == "fin_angle"
    assert lin.perturbation == "fmu-state"


def test_foreign_vehicle_initial_state_parameters_found_from_output_names(foreign_vehicle_fmu: Path) -> None:
    # heave_velocity -> heave_velocity_0 etc.; pitch_deg_0 declares deg like pitch_deg, so it
    # takes the same scale.
    lin = linearize_fmu(foreign_vehicle_fmu, name_map=foreign_map(initial_states=False), use_fmu_state=False)
    A, B = paper_model()
    assert max_error(lin, A, B) < 1e-6
    assert {k: v["name"] for k, v in lin.variables.items() if k.endswith("0")} == dict(zip(("w0", "q0", "theta0", "z0"), INITIAL_STATES))
    assert lin.variables["theta0"]["scale"] == pytest.approx(DEG)


def test_foreign_vehicle_with_initial_state_parameters_named_explicitly(foreign_vehicle_fmu: Path) -> None:
    mapping = foreign_map(initial_states=False)
    mapping["theta0"] = {"name": "pitch_deg_0", "scale": DEG}
    lin = linearize_fmu(
        foreign_vehicle_fmu,
        name_map=mapping,
        initial_state_parameters={"w": "heave_velocity_0", "q0": "pitch_rate_0", "z": "depth_0"},
    )
    A, B = paper_model()
    assert max_error(lin, A, B) < 1e-6


def test_foreign_vehicle_pitch_in_degrees_must_be_declared(foreign_vehicle_fmu: Path) -> None:
    with pytest.raises(
        InputError, match=r"plant\.map\.theta: the FMU declares unit 'deg' for 'pitch_deg'.*theta: \{name: pitch_deg, unit: deg\}"
    ):
        linearize_fmu(foreign_vehicle_fmu, name_map=CONTRACT_MAP)


def test_fmu_state_asked_of_an_fmu_without_it(foreign_vehicle_stateless_fmu: Path) -> None:
    with pytest.raises(InputError, match="does not declare canGetAndSetFMUstate"):
        linearize_fmu(foreign_vehicle_stateless_fmu, name_map=foreign_map(), use_fmu_state=True)
    lin = linearize_fmu(foreign_vehicle_stateless_fmu, name_map=foreign_map())
    assert lin.perturbation == "reinitialise"
    A, B = paper_model()
    assert max_error(lin, A, B) < 1e-6


def test_fmu_without_initial_state_parameters(foreign_vehicle_no_initial_fmu: Path) -> None:
    with pytest.raises(InputError) as caught:
        linearize_fmu(foreign_vehicle_no_initial_fmu, name_map=foreign_map(initial_states=False))
    message = str(caught.value)
    assert "has no initial-state parameter for w (output heave_velocity; tried w0, heave_velocity0, heave_velocity_0" in message
    assert "map them as w0, q0, theta0, z0" in message and "--map w0=NAME" in message
    assert "Its Real parameters: A_11" in message


def test_initial_state_parameter_that_does_not_set_its_output(auv_linear_fmu: Path) -> None:
    with pytest.raises(InputError, match=r"after setting A\[1,4\] = 1e-06 the output w reads 0\.0 .*map the right parameter as w0"):
        linearize_fmu(auv_linear_fmu, name_map={"w0": "A[1,4]"})


# ---------------------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"at": {"thta": 0.1}}, r"at: 'thta' is not a contract state or input \(closest: theta"),
        ({"at": {"theta": "steep"}}, r"at\.theta: expected a number but found 'steep'"),
        ({"inputs": ("fin",)}, r"inputs: 'fin' is not a contract name"),
        ({"states": ()}, r"states: expected at least one of w, q, theta, z"),
        ({"tau": 0.0}, r"tau: expected a finite number > 0 but found 0\.0"),
        ({"epsilon": float("nan")}, r"epsilon: expected a finite number > 0"),
        ({"parameters": {"A[5,1]": 1.0}}, r"plant\.parameters\.A\[5,1\]: the FMU AuvLinear\.fmu has no variable"),
        ({"name_map": {"w": "heave"}}, r"plant\.map\.w: the FMU AuvLinear\.fmu has no variable 'heave'"),
        ({"initial_state_parameters": {"x": "w0"}}, r"initial_state_parameters: 'x' is not a contract state"),
    ],
)
def test_bad_arguments(auv_linear_fmu: Path, kwargs: dict, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        linearize_fmu(auv_linear_fmu, **kwargs)


def test_not_an_fmu(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="FMU file not found"):
        linearize_fmu(tmp_path / "missing.fmu")
    text = tmp_path / "plant.fmu"
    text.write_text("not a zip")
    with pytest.raises(InputError, match=r"plant\.fmu: .*not a readable FMU"):
        linearize_fmu(text)


def test_wave_exosystem_is_not_a_plant(wave_fmu: Path) -> None:
    with pytest.raises(InputError, match=r"plant\.map\.delta_s: the FMU WaveExosystem\.fmu has no variable 'delta_s'"):
        linearize_fmu(wave_fmu)


# ---------------------------------------------------------------------------- results


def test_linearization_is_read_only_and_serialisable(auv_linear_fmu: Path) -> None:
    lin = linearize_fmu(auv_linear_fmu)
    with pytest.raises(ValueError):
        lin.A[0, 0] = 1.0
    data = json.loads(json.dumps(lin.to_dict()))
    assert np.abs(np.array(data["A"]) - paper_model()[0]).max() < 1e-6
    assert data["trim"] == {"x": {"w": 0.0, "q": 0.0, "theta": 0.0, "z": 0.0}, "u": {"delta_s": 0.0}}
    assert len(data["fmu_sha256"]) == 64 and data["tau"] == lin.tau


def test_controllability_summary() -> None:
    A, B = paper_model()
    result = controllability(A, B)
    assert result.controllable and result.rank == 4 and result.uncontrollable.size == 0
    assert result.pbh_margin > 0.1
    # diag(-1, -2) driven in the first state only: the mode -2 cannot be reached.
    result = controllability(np.diag([-1.0, -2.0]), np.array([[1.0], [0.0]]))
    assert not result.controllable and result.rank == 1
    np.testing.assert_allclose(result.uncontrollable, [-2.0])
    assert result.pbh_margin < 1e-12 and result.pbh_eigenvalue == -2.0
    assert "NOT controllable: rank 1 of 2, uncontrollable eigenvalue(s) -2" in result.summary()
    with pytest.raises(ValueError, match=r"Incompatible dimensions of A and B"):
        controllability(np.eye(3), np.ones((2, 1)))


# ---------------------------------------------------------------------------- the command


def test_cli_linearize_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["linearize", "AuvNonlinear", "--param", "u=1.54"]) == 0
    out = capsys.readouterr().out
    A, _ = remus_model(u=1.54)
    assert "not an equilibrium" in out
    assert "Controllability: controllable (rank 4 of 4)" in out
    row = next(line for line in out.splitlines() if line.strip().startswith("q ") and "." in line)
    assert [float(v) for v in row.split()[1:]] == pytest.approx(A[1].tolist(), abs=1e-4)


def test_cli_linearize_json_of_a_foreign_vehicle(foreign_vehicle_fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["linearize", str(foreign_vehicle_fmu), "--json", "--reinitialise"]
    for contract, name in CONTRACT_MAP.items():
        argv += ["--map", f"{contract}={name}"]
    argv += ["--unit", "theta=deg", "--scale", f"theta0={DEG!r}"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    A, B = paper_model()
    assert np.abs(np.array(data["A"]) - A).max() < 1e-6 and np.abs(np.array(data["B"]) - B).max() < 1e-6
    assert data["perturbation"] == "reinitialise"
    assert data["controllability"]["controllable"] is True
    assert data["variables"]["theta"]["name"] == "pitch_deg"


def test_cli_linearize_full_precision(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["linearize", "AuvLinear", "--full", "--at", "z=1"]) == 0
    out = capsys.readouterr().out
    w_row = next(line for line in out.splitlines() if line.strip().startswith("w ") and "." in line)
    value = w_row.split()[1]
    assert len(value.replace("-", "").replace(".", "")) > 12 and float(value) == pytest.approx(-1.04, abs=1e-6)


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["linearize", "AuvLinar"], r"no built-in FMU of that name: 'AuvLinar' \(closest: AuvLinear"),
        (["linearize", "missing/plant.fmu"], r"FMU file not found: 'missing/plant\.fmu'"),
        (["linearize", "AuvLinear", "--at", "theta"], r"--at: expected NAME=VALUE but found 'theta'"),
        (["linearize", "AuvLinear", "--at", "theta=abc"], r"--at: expected a number in 'theta=abc'"),
        (["linearize", "AuvLinear", "--at", "thta=1"], r"'thta' is not a contract state or input \(closest: theta"),
        (["linearize", "AuvLinear", "--param", "A[1,1]="], r"--param: expected NAME=VALUE"),
        (["linearize", "AuvLinear", "--param", "teta0=1"], r"has no variable 'teta0' \(closest: theta0"),
        (["linearize", "AuvLinear", "--map", "w=heave"], r"--map w: the FMU AuvLinear\.fmu has no variable 'heave'"),
        (["linearize", "AuvLinear", "--map", "x=w"], r"--map x: not a contract name"),
        (["linearize", "AuvLinear", "--unit", "theta=deg", "--scale", "theta=57"], r"give one of them for theta"),
        (["linearize", "AuvLinear", "--input", "F_x"], r"inputs: 'F_x' is not a contract name"),
        (["linearize", "WaveExosystem"], r"has no variable 'delta_s'"),
    ],
)
def test_cli_linearize_bad_input(argv: list[str], pattern: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("error: ")
    assert "Traceback" not in captured.err and captured.out == ""
    assert __import__("re").search(pattern, captured.err), captured.err


def test_cli_linearize_bad_number_option(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["linearize", "AuvLinear", "--tau", "-1"])
    assert caught.value.code == 2
    assert "expected a finite number > 0 but found '-1'" in capsys.readouterr().err


# ---------------------------------------------------------------------------- in a prepared scenario


def test_a_prepared_scenario_resolves_its_plant_map_once(monkeypatch: pytest.MonkeyPatch, auv_nonlinear_fmu: Path) -> None:
    """``design_model: {model: linearize}`` linearises through the map the run uses, resolved once."""
    import cosim.plant.linearize as linearize_module
    import cosim.sim.prepare as prepare_module
    from cosim.plant.mapping import resolve_plant_map
    from cosim.scenario import validate

    calls: list[str] = []

    def counted(*args: object, **kwargs: object) -> object:
        calls.append(str(kwargs.get("source")))
        return resolve_plant_map(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(prepare_module, "resolve_plant_map", counted)
    monkeypatch.setattr(linearize_module, "resolve_plant_map", counted)
    document = {
        "name": "s",
        "time": {"stop": 1.0, "step": 0.01},
        "plant": {"fmu": str(auv_nonlinear_fmu), "parameters": {"u": 1.54}},
        "controller": {"type": "lqr", "design_model": {"model": "linearize"}},
    }
    prepared = prepare_module.prepare(validate(document, source="s.yaml", base_dir=auv_nonlinear_fmu.parent))
    assert calls == ["s.yaml"]
    A, B = remus_model(u=1.54)
    assert prepared.design_plant is not None
    assert np.abs(prepared.design_plant[0] - A).max() < 1e-4 and np.abs(prepared.design_plant[1] - B).max() < 1e-4


def test_a_resolved_map_and_a_name_map_are_not_both_taken(foreign_vehicle_fmu: Path) -> None:
    from cosim.fmu.ref import locate_fmu
    from cosim.plant.mapping import resolve_plant_map

    fmu = locate_fmu(foreign_vehicle_fmu, what="plant")
    mapping = resolve_plant_map(fmu.description, fmu_name=fmu.name, name_map=foreign_map(), source="s", with_disturbance=False)
    lin = linearize_fmu(fmu, mapping=mapping)
    A, B = paper_model()
    assert max_error(lin, A, B) < 1e-6
    with pytest.raises(TypeError, match="not both"):
        linearize_fmu(fmu, mapping=mapping, name_map=foreign_map())


# ---------------------------------------------------------------------------- a fin servo between command and plant


KNOWN_A, KNOWN_B = remus_model(u=1.54)


def actuated(**servo: float) -> dict[str, float]:
    """Start values of the actuated vehicle: the REMUS model at 1.54 m/s and this fin servo."""
    from actuated_vehicle import matrix_parameters

    return matrix_parameters(KNOWN_A, KNOWN_B) | servo


def test_a_plant_without_input_dynamics_is_checked_and_passes(actuated_vehicle_fmu: Path) -> None:
    lin = linearize_fmu(actuated_vehicle_fmu, parameters=actuated())
    assert lin.predicts and lin.input_models[0].kind == "none" and lin.input_models[0].probe_consistent
    assert max_error(lin, KNOWN_A, KNOWN_B) < 1e-6
    assert lin.horizon == 1.0 and np.nanmax(lin.state_errors) < 1e-6 and lin.input_models[0].probe_error < 1e-6
    assert lin.problems() == []


@pytest.mark.parametrize("T", [0.05, 0.1, 0.3])
def test_a_fin_lag_is_measured_not_mistaken_for_a_small_b(actuated_vehicle_fmu: Path, T: float) -> None:
    lin = linearize_fmu(actuated_vehicle_fmu, parameters=actuated(fin_lag=T))
    model = lin.input_models[0]
    # The probe steps of 1e-5 s see almost nothing of the fin (the B of 1e-5) ...
    assert np.abs(model.probe_B).max() < 1e-3 * np.abs(KNOWN_B).max() and not model.probe_consistent
    # ... the responses over a second show the lag and the B it multiplies.
    assert model.kind == "lag" and model.parameter == pytest.approx(T, rel=1e-5)
    np.testing.assert_allclose(lin.B[:, 0], KNOWN_B[:, 0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(lin.A, KNOWN_A, rtol=0, atol=1e-6)
    assert not lin.predicts
    assert lin.problems()[0].startswith(f"delta_s acts through a first-order lag of {T:.4g} s")
    augmented = lin.augmented()
    assert augmented is not None
    A5, B5, names = augmented
    assert names[-1] == "delta_s_applied" and A5[4, 4] == pytest.approx(-1.0 / T, rel=1e-5) and B5[4, 0] == pytest.approx(1.0 / T, rel=1e-5)
    # The augmented model predicts the FMU's own applied fin and states (an independent run).
    slave = FmuSlave(actuated_vehicle_fmu, name="check", inputs=["delta_s"], outputs=["w", "q", "theta", "z", "delta_s_applied"])
    slave.start_values = actuated(fin_lag=T)
    slave.setup(0.0)
    try:
        slave.set_reals(["delta_s"], [0.02])
        for k in range(50):
            slave.do_step(k * 0.01, 0.01)
        measured = np.array(slave.get_real(["w", "q", "theta", "z", "delta_s_applied"]))
    finally:
        slave.terminate()
    M = np.zeros((6, 6))
    M[:5, :5], M[:5, 5] = A5, B5[:, 0]
    predicted = (expm(M * 0.5) @ np.r_[np.zeros(5), 0.02])[:5]
    np.testing.assert_allclose(measured, predicted, rtol=0, atol=1e-7 * np.abs(predicted).max())


def test_a_rate_limit_and_a_delay_are_measured(actuated_vehicle_fmu: Path) -> None:
    rate = linearize_fmu(actuated_vehicle_fmu, parameters=actuated(fin_rate_limit=0.1))
    assert rate.input_models[0].kind == "rate limit" and rate.input_models[0].parameter == pytest.approx(0.1, rel=1e-4)
    delay = linearize_fmu(actuated_vehicle_fmu, parameters=actuated(fin_delay=0.1))
    assert delay.input_models[0].kind == "delay" and delay.input_models[0].parameter == pytest.approx(0.1, rel=1e-5)
    for lin in (rate, delay):
        assert not lin.predicts and lin.augmented() is None
        np.testing.assert_allclose(lin.B[:, 0], KNOWN_B[:, 0], rtol=0, atol=1e-5)


def test_a_fin_lag_seen_when_the_fmu_cannot_save_its_state(actuated_vehicle_fmu: Path) -> None:
    """Re-initialising for each input step must not start the servo settled at the stepped command."""
    lin = linearize_fmu(actuated_vehicle_fmu, parameters=actuated(fin_lag=0.1), use_fmu_state=False)
    assert lin.perturbation == "reinitialise"
    assert lin.input_models[0].kind == "lag" and lin.input_models[0].parameter == pytest.approx(0.1, rel=1e-5)


def test_a_larger_tolerance_accepts_a_lag_as_negligible(actuated_vehicle_fmu: Path) -> None:
    lin = linearize_fmu(actuated_vehicle_fmu, parameters=actuated(fin_lag=0.05), tolerance=0.05)
    assert lin.predicts and lin.input_models[0].kind == "lag"
    assert lin.input_models[0].parameter == pytest.approx(0.05, rel=1e-5)


def test_away_from_an_equilibrium_the_responses_are_checked_where_the_model_holds(auv_nonlinear_fmu: Path) -> None:
    lin = linearize_fmu(auv_nonlinear_fmu, parameters={"u": 1.54})
    assert lin.predicts and 0.0 < lin.horizon < 1.0
    assert any("not an equilibrium" in w for w in lin.warnings)
    assert np.nanmax(lin.state_errors) <= lin.tolerance / 2


def test_cli_linearize_refuses_a_lagged_fin_with_what_it_measured(actuated_vehicle_fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["linearize", str(actuated_vehicle_fmu)] + [f"--param={k}={v!r}" for k, v in actuated(fin_lag=0.1).items()]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert "controllable (rank 4" not in captured.out
    assert "Controllability: not assessed: x' = A x + B u does not predict this plant" in captured.out
    assert "delta_s acts through a first-order lag of 0.1 s" in captured.out
    assert "controllability: controllable (rank 5 of 5)" in captured.out  # with the lag as a state
    assert captured.err.startswith("error: ActuatedVehicle.fmu: x' = A x + B u on x = [w, q, theta, z] does not predict")
    assert main([*argv, "--json"]) == 2
    data = json.loads(capsys.readouterr().out)
    assert data["predicts"] is False and data["controllability"] is None
    assert data["input_dynamics"]["delta_s"]["time_constant"] == pytest.approx(0.1, rel=1e-5)
    np.testing.assert_allclose(data["B"], KNOWN_B, rtol=0, atol=1e-6)
    assert data["augmented"]["controllability"]["rank"] == 5
    assert main([*argv, "--tolerance", "0.1"]) == 0
    assert "Controllability: controllable (rank 4 of 4)" in capsys.readouterr().out


def test_a_design_on_a_lagged_plant_is_refused_with_matrices_that_design(actuated_vehicle_fmu: Path, tmp_path: Path) -> None:
    import yaml

    from cosim.scenario import validate
    from cosim.sim.prepare import prepare

    document = {
        "name": "lagged",
        "time": {"stop": 1.0, "step": 0.01},
        "plant": {"fmu": str(actuated_vehicle_fmu), "parameters": actuated(fin_lag=0.1)},
        "controller": {"type": "lqr", "design_model": {"model": "linearize"}},
    }
    with pytest.raises(InputError) as caught:
        prepare(validate(document, source="lagged.yaml", base_dir=tmp_path))
    message = str(caught.value)
    assert message.startswith("lagged.yaml: controller.design_model: model: linearize: x' = A x + B u on x = [w, q, theta, z] does not")
    assert "first-order lag of 0.1 s" in message and "has no state for the input's dynamics" in message
    suggested = "{A:" + message.split("controller.design_model: {A:", 1)[1].split(" (cosim linearize")[0]
    matrices = yaml.safe_load(suggested)
    np.testing.assert_allclose(matrices["B"], KNOWN_B, rtol=1e-5, atol=1e-9)
    document["controller"]["design_model"] = matrices
    prepared = prepare(validate(document, source="lagged.yaml", base_dir=tmp_path))
    assert prepared.design is not None
