"""Irregular seas end to end: the exosystem FMU against the direct sum of cosines, mismatch designs."""

from __future__ import annotations

import copy

import numpy as np
import yaml

from cosim.cli import EXIT_BAD_INPUT, main
from cosim.scenario import validate
from cosim.sim.closed_loop import prepare, run_prepared
from cosim.waves.exosystem import force_time_series
from cosim.waves.sea_state import exosystem_from_spectrum

SPECTRUM = {
    "type": "jonswap",
    "Hs": 2.0,
    "Tp": 9.0,
    "gamma": 3.3,
    "components": 16,
    "omega": [0.3, 2.5],
    "seed": 7,
    "gains": [0.11, 0.08, 0.13, 0.15],
}
BASE = {
    "name": "sea",
    "time": {"stop": 30.0, "step": 0.01},
    "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 0.1}},
    "disturbance": {"spectrum": SPECTRUM, "depth": 5.0},
    "controller": {"type": "lqr", "alpha": 0.2},
}


def run(data, tmp_path):
    scenario = validate(copy.deepcopy(data), source="sea.yaml", base_dir=tmp_path)
    prepared = prepare(scenario)
    outcome = run_prepared(prepared)
    assert outcome.result.status == "complete", outcome.result.reason
    return prepared, outcome


def test_exosystem_fmu_equals_the_direct_sum_of_cosines(tmp_path):
    _, outcome = run(BASE, tmp_path)
    data, columns = outcome.result.data, outcome.columns
    t = data[:, 0]
    exo = exosystem_from_spectrum(SPECTRUM, depth=5.0)
    expected = force_time_series(exo, t)  # sum_j L_j e^{-k_j d} cos(-omega_j t + eps_j), no G involved
    recorded = np.column_stack([data[:, columns.index(c)] for c in ("F_w", "F_q", "F_theta", "F_z")])
    scale = np.abs(expected).max()
    assert np.abs(recorded - expected).max() / scale < 1e-9
    assert len([c for c in columns if c.startswith("xi[")]) == 32


def test_design_for_another_sea_is_one_key(tmp_path):
    data = copy.deepcopy(BASE)
    data["controller"] = {
        "type": "odrc",
        "alpha": 0.2,
        "observer": {"kalman": {"process_noise": 1e-6, "measurement_noise": 1e-8}},
        "design_disturbance": {"spectrum": {**SPECTRUM, "Tp": 7.0, "components": 4, "seed": 3}, "depth": 5.0},
    }
    prepared, outcome = run(data, tmp_path)
    assert prepared.design.K_xi.shape == (1, 8)  # designed on 4 components
    assert prepared.exosystem.G.shape == (32, 32)  # runs in 16
    assert "xi_hat[8]" in outcome.columns and "xi_hat[9]" not in outcome.columns
    assert outcome.metadata["wave"]["design_exosystem"]["n"] == 8


def test_too_many_components_for_the_fmu_is_a_clear_error(tmp_path, capsys):
    data = copy.deepcopy(BASE)
    data["disturbance"]["spectrum"] = {**SPECTRUM, "components": 513}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["validate", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "disturbance.spectrum.components: expected an integer from 1 to 512" in err and str(path) in err


def test_explicit_exosystem_beyond_the_dense_fmu_must_be_block_diagonal(tmp_path, capsys):
    n = 40
    G = np.kron(np.eye(n // 2), np.array([[0.0, 1.0], [-1.0, 0.0]]))
    data = copy.deepcopy(BASE)
    data["disturbance"] = {"G": G.tolist(), "H": np.ones((4, n)).tolist(), "xi0": np.ones(n).tolist()}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["validate", str(path)]) == 0  # block diagonal: WaveBlocks holds it
    G[0, 2] = 0.5
    data["disturbance"]["G"] = G.tolist()
    path.write_text(yaml.safe_dump(data))
    assert main(["validate", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"{path}: disturbance.G: 40 states need the block-diagonal wave FMU WaveBlocks" in err


def test_waves_command_plots_the_sea(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(BASE))
    out = tmp_path / "waves.png"
    assert main(["waves", str(path), "-o", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
