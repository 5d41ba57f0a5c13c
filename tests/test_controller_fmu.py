"""The exported controller FMU: a valid FMI 2.0 CS FMU that computes the designed sampled-data law.

The law is checked against a numpy re-computation from the design (docs/ssp.md), its matrices
against closed forms (matrix exponential, Taylor series), and the FMU in FMPy's own simulate_fmu
and validation. The closed loops it makes are in test_ssp.py.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from ssp_support import CONTROLLER_VARIANTS, PAPER_CASE_1, write_scenario

from cosim.cli import EXIT_BAD_INPUT, main
from cosim.fmu.ref import sha256_file
from cosim.fmu.slave import FmuSlave
from cosim.scenario import load_scenario
from cosim.sim.master import Master
from cosim.sim.prepare import prepare
from cosim.ssp.controller_fmu import read_design

STATES = ["w", "q", "theta", "z"]
FORCES = ["F_w", "F_q", "F_theta", "F_z"]
REPOSITORY = Path(__file__).resolve().parents[1]


def _starts(fmu: Path) -> dict[str, float]:
    return {v.name: float(v.start) for v in read_model_description(str(fmu)).modelVariables if v.start is not None}


def _matrix(starts: dict[str, float], name: str, rows: int, cols: int) -> np.ndarray:
    return np.array([[starts[f"{name}[{i + 1},{j + 1}]"] for j in range(cols)] for i in range(rows)])


@pytest.mark.parametrize("variant", sorted(CONTROLLER_VARIANTS))
def test_every_controller_type_passes_fmpy_validation(studies, variant):
    assert validate_fmu(str(studies[variant].controller)) == []


@pytest.mark.parametrize("variant", ["odrc-poles", "odrc-ideal", "lqr"])
def test_the_gains_and_matrices_are_its_parameters(studies, variant):
    study = studies[variant]
    prepared = prepare(load_scenario(study.scenario))
    starts = _starts(study.controller)
    design, h = prepared.design, prepared.scenario.time.step
    assert np.array_equal(_matrix(starts, "K", 1, 4), design.K)  # exactly: start values round-trip
    nxi = 0 if variant == "lqr" else 2
    assert starts["nxi"] == nxi
    if nxi:
        assert np.array_equal(_matrix(starts, "K_xi", 1, 2), design.K_xi)
    if variant == "odrc-poles":
        observer = prepared.observer
        assert np.array_equal(_matrix(starts, "Phi_e", 2, 2), observer.Phi - observer.L @ observer.H)
        assert np.array_equal(_matrix(starts, "L", 2, 4), observer.L)
    if variant == "odrc-ideal":
        assert np.allclose(_matrix(starts, "Phi", 2, 2), [[math.cos(h), math.sin(h)], [-math.sin(h), math.cos(h)]], rtol=0, atol=1e-15)
    # The design model sampled: A_d = expm(A h), E_d = sum_k A^k h^(k+1) / (k+1)!, B_d = E_d B.
    A, B = prepared.design_plant
    E = sum(np.linalg.matrix_power(A, k) * h ** (k + 1) / math.factorial(k + 1) for k in range(20))
    assert np.allclose(_matrix(starts, "A_d", 4, 4), scipy.linalg.expm(A * h), rtol=0, atol=1e-14)
    assert np.allclose(_matrix(starts, "E_d", 4, 4), E, rtol=0, atol=1e-16)
    assert np.allclose(_matrix(starts, "B_d", 4, 1), E @ B, rtol=0, atol=1e-16)
    assert [starts[f"x_hat0[{i + 1}]"] for i in range(4)] == [0.0, 0.0, 5.0, 0.0]  # the plant's theta0
    assert starts["h"] == h and starts["predict"] == 1


def test_the_design_is_recorded_in_the_description_and_a_resource(studies):
    study = studies["odrc-poles"]
    description = read_model_description(str(study.controller)).description
    for expected in ("ODRC", "case1-odrc", "alpha = 0.5", "Re eig(A - B K) <= -1.04653", sha256_file(study.scenario)):
        assert expected in description
    record = read_design(study.controller)
    assert record["scenario"]["name"] == "case1-odrc"
    assert record["scenario"]["sha256"] == sha256_file(study.scenario)
    design = record["design"]
    assert np.allclose(design["K"], [[-6.149321, -8.18931, -19.630701, 4.302381]], atol=1e-6)  # docs/method.md
    assert np.allclose(design["K_xi"], [[-19.379655, 2.802179]], atol=1e-6)
    assert design["Q"] == np.eye(4).tolist() and design["R"] == [[1.0]] and design["alpha"] == 0.5
    assert sorted(complex(*e).real for e in design["closed_loop_eigenvalues"])[-1] == pytest.approx(-1.046533, abs=1e-6)
    assert set(design["residuals"]) >= {"riccati", "sylvester"} and max(design["residuals"].values()) < 1e-9
    assert design["observer"]["kind"] == "poles"


def test_the_fmu_carries_its_sources(studies):
    with zipfile.ZipFile(studies["regulator"].controller) as archive:
        names = set(archive.namelist())
        model = archive.read("sources/model.c")
    assert {"sources/model.c", "sources/linear_block.h", "sources/fmi2_glue.c", "sources/model_vars.h"} <= names
    assert model == (REPOSITORY / "fmus" / "DepthController" / "model.c").read_bytes()


def _reference(law: dict, y: np.ndarray, F: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sampled law of docs/ssp.md in numpy: u_k and xi_hat_k for k = 0 .. len(y) - 1."""
    K, K_xi = np.array(law["K"]), np.array(law["K_xi"])
    A_d, B_d, E_d = (np.array(law[k]) for k in ("A_d", "B_d", "E_d"))
    limit = law["fin_limit"] or np.inf
    x_hat, xi_hat = np.array(law["x_hat0"]), np.array(law["xi_hat0"])
    u, estimates = [], []
    for k in range(len(y)):
        u.append(float(np.clip(-K @ x_hat - K_xi @ xi_hat, -limit, limit)))
        estimates.append(xi_hat)
        x_hat = A_d @ y[k] + B_d * u[-1] + E_d @ F[k] if law["predict"] else y[k]
        if law["feedforward"] == "observer":
            xi_hat = np.array(law["Phi_e"]) @ xi_hat + np.array(law["L"]) @ F[k]
        elif law["feedforward"] == "ideal":
            xi_hat = np.array(law["Phi"]) @ xi[k] if law["predict"] else xi[k]
    return np.array(u), np.array(estimates)


@pytest.mark.parametrize("variant", sorted(CONTROLLER_VARIANTS))
def test_simulate_fmu_runs_the_sampled_law(studies, variant):
    """FMPy's simulate_fmu feeds measured signals in; delta_s and xi_hat are the law's, to rounding."""
    law = read_design(studies[variant].controller)["sampled_law"]
    h, steps = law["h"], 400
    rng = np.random.default_rng(14)
    time = np.arange(steps + 1) * h
    # Measurements a few times larger than the paper's steady motion, so a fin limit is reached.
    y, F, xi = 3 * rng.normal(size=(steps + 1, 4)), rng.normal(size=(steps + 1, 4)), rng.normal(size=(steps + 1, len(law["K_xi"])))
    names = STATES + FORCES + ([f"xi[{i + 1}]" for i in range(xi.shape[1])] if law["feedforward"] == "ideal" else [])
    signals = np.zeros(steps + 1, dtype=[("time", float)] + [(n, float) for n in names])
    signals["time"] = time
    for i, name in enumerate(names):
        signals[name] = np.hstack([y, F, xi])[:, i]
    estimates = [f"xi_hat[{i + 1}]" for i in range(xi.shape[1])]
    result = simulate_fmu(
        str(studies[variant].controller), stop_time=steps * h, output_interval=h, input=signals, output=["delta_s", *estimates]
    )
    u, xi_hat = _reference(law, y, F, xi)
    assert len(result) == steps + 1
    assert np.allclose(result["delta_s"], u, rtol=1e-12, atol=1e-12 * np.max(np.abs(u)))
    for i, name in enumerate(estimates):
        assert np.allclose(result[name], xi_hat[:, i], rtol=1e-12, atol=1e-12)
    if law["fin_limit"]:
        assert np.max(np.abs(result["delta_s"])) == law["fin_limit"]  # random inputs drive it into the limit


@pytest.mark.parametrize("variant", ["odrc-poles", "lqr"])
def test_an_importers_defaults_run_it(studies, variant):
    """The FMU takes the step h only and says so (canHandleVariableCommunicationStepSize false,
    DefaultExperiment stepSize h); FMPy's simulate_fmu with its defaults then steps it at h (30 s
    of h = 0.01 s would be 3000 intervals, which FMPy doubles: the default stop is the 1000th)."""
    controller = studies[variant].controller
    law = read_design(controller)["sampled_law"]
    description = read_model_description(str(controller))
    assert description.coSimulation.canHandleVariableCommunicationStepSize is False
    experiment = description.defaultExperiment
    assert (float(experiment.startTime), float(experiment.stopTime), float(experiment.stepSize)) == (0.0, 10.0, law["h"])
    estimates = [f"xi_hat[{i + 1}]" for i in range(len(law["K_xi"]))]
    result = simulate_fmu(str(controller), output=["delta_s", *estimates])
    assert len(result) == 1001 and np.allclose(np.diff(result["time"]), law["h"], rtol=1e-9, atol=0)
    zeros = np.zeros((1001, 4))  # every input at its start value 0
    u, xi_hat = _reference(law, zeros, zeros, np.zeros((1001, len(law["K_xi"]))))
    assert np.allclose(result["delta_s"], u, rtol=1e-12, atol=1e-12 * np.max(np.abs(u)))
    for i, name in enumerate(estimates):
        assert np.allclose(result[name], xi_hat[:, i], rtol=1e-12, atol=1e-12)
    assert abs(u[0]) > 1.0  # the law acted: theta0 = 5 rad in x_hat0


def test_a_step_other_than_the_design_step_is_refused(studies):
    controller = FmuSlave(studies["odrc-poles"].controller, name="controller", inputs=STATES + FORCES, outputs=["delta_s"])
    result = Master([controller], [], start=0.0, stop=0.2, step=0.02).run()
    assert result.status == "incomplete" and result.steps == 0
    assert "the controller is discretised for communicationStepSize = 0.01 s but the step was 0.02" in result.reason


def test_export_controller_command(tmp_path, capsys):
    scenario = write_scenario(tmp_path, CONTROLLER_VARIANTS["odrc-poles"])
    out = tmp_path / "out" / "ODRC.fmu"
    assert main(["export-controller", str(scenario), "-o", str(out), "--delay", "accept"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}" in printed and "feedforward observer" in printed and "delay: accept" in printed
    assert _starts(out)["predict"] == 0
    assert json.loads(zipfile.ZipFile(out).read("resources/design.json"))["sampled_law"]["predict"] is False


def test_a_scenario_without_controller_is_refused(tmp_path, capsys):
    document = dict(PAPER_CASE_1, name="open-loop", controller={"type": "none"})
    scenario = tmp_path / "open-loop.yaml"
    scenario.write_text(yaml.safe_dump(document))
    out = tmp_path / "none.fmu"
    assert main(["export-controller", str(scenario), "-o", str(out)]) == EXIT_BAD_INPUT
    message = capsys.readouterr().err
    assert str(scenario) in message and "controller.type: 'none' has no controller to export" in message
    assert not out.exists()
