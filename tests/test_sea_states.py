"""Irregular seas end to end: the exosystem FMU against the direct sum of cosines, mismatch designs."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from cosim.cli import EXIT_BAD_INPUT, main
from cosim.errors import InputError
from cosim.scenario import validate
from cosim.sim.closed_loop import prepare, run_prepared
from cosim.waves.exosystem import component_strengths, force_time_series, strongest_components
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


# ---------------------------------------------------------------------------- design on the strongest components

BIG = {"type": "jonswap", "Hs": 2.0, "Tp": 8.0, "components": 256, "omega": [0.3, 2.5], "seed": 7, "force_model": "long_wave"}


def test_strongest_components_push_hardest():
    # The strength of a component, checked against the RMS of its own force over a long time
    # (the direct sum of cosines of that component alone, no formula of the module).
    exo = exosystem_from_spectrum({**BIG, "components": 24}, depth=10.0)
    t = np.linspace(0.0, 4000.0, 200001)
    rms = np.array([np.sqrt(np.mean(np.sum(force_time_series(exo.subsystem([j]), t) ** 2, axis=1))) for j in range(24)])
    np.testing.assert_allclose(component_strengths(exo), rms, rtol=2e-3)
    chosen = strongest_components(exo, 5)
    assert list(chosen) == sorted(np.argsort(-rms)[:5])
    sub = exo.subsystem(chosen)
    np.testing.assert_array_equal(
        sub.G, exo.G[np.ix_(np.repeat(2 * chosen, 2) + np.tile([0, 1], 5), np.repeat(2 * chosen, 2) + np.tile([0, 1], 5))]
    )
    np.testing.assert_array_equal(sub.components.omega, exo.components.omega[chosen])


def test_design_on_the_strongest_components_of_a_large_sea(tmp_path):
    data = copy.deepcopy(BASE)
    data["plant"] = {"fmu": "AuvNonlinear", "parameters": {"u": 1.54}}
    data["disturbance"] = {"spectrum": {**BIG, "design_components": 8}, "depth": 10.0}
    data["controller"] = {
        "type": "odrc",
        "design_model": {"model": "remus", "u": 1.54},
        "alpha": 0.1,
        "observer": {"kalman": {"process_noise": 1e-6, "measurement_noise": 1e-10}},
        "fin_limit": 0.2374,
    }
    data["time"] = {"stop": 5.0, "step": 0.01}
    prepared, outcome = run(data, tmp_path)
    assert prepared.waves.description.modelName == "WaveBlocks" and prepared.exosystem.G.shape == (512, 512)
    assert prepared.design.K_xi.shape == (1, 16) and prepared.observer.Phi.shape == (16, 16)
    full = exosystem_from_spectrum(BIG, depth=10.0)
    chosen = strongest_components(full, 8)
    record = outcome.metadata["wave"]["design_exosystem"]
    np.testing.assert_array_equal(record["components"]["omega"], full.components.omega[chosen])
    np.testing.assert_array_equal(np.array(record["H"]), full.H[:, np.repeat(2 * chosen, 2) + np.tile([0, 1], 8)])
    assert "xi_hat[16]" in outcome.columns and "xi_hat[17]" not in outcome.columns


@pytest.mark.parametrize(
    "value, message",
    [
        (0, "expected an integer from 1 to components = 256"),
        (257, "expected an integer from 1 to components = 256"),
        (2.5, "expected an integer from 1 to components = 256"),
    ],
)
def test_bad_design_components_name_the_key(value, message):
    with pytest.raises(InputError, match=rf"spectrum\.design_components: {message} .*found {value!r}"):
        exosystem_from_spectrum({**BIG, "design_components": value})


def test_design_components_refuse_the_ideal_feedforward(tmp_path):
    data = copy.deepcopy(BASE)
    data["disturbance"] = {"spectrum": {**SPECTRUM, "components": 40, "design_components": 4}}
    data["controller"] = {"type": "odrc", "alpha": 0.2, "observer": "ideal"}
    with pytest.raises(
        InputError, match=r"sea\.yaml: disturbance\.spectrum\.design_components: the ideal feedforward reads the true state"
    ):
        prepare(validate(data, source="sea.yaml", base_dir=tmp_path))
