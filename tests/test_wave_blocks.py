"""The WaveBlocks FMU: a wave exosystem of up to 512 components with G given by its 2x2 blocks.

Checked against independent computations: scipy.linalg.expm of the assembled G, the direct sum of
cosines of a sea state (no G involved), the dense WaveExosystem FMU on the seas both hold, FMPy's
simulate_fmu in FMI 2.0 and 3.0, and a second importer (libcosim). The start values are those the
workbench writes (cosim.sim.loop.wave_start_values), in both forms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from fmpy import simulate_fmu
from libcosim_support import LibcosimSystem

from cosim.contract import DISTURBANCES, exosystem_states
from cosim.errors import InputError
from cosim.scenario import validate
from cosim.sim.closed_loop import prepare
from cosim.sim.loop import wave_start_values
from cosim.waves.exosystem import force_time_series
from cosim.waves.sea_state import exosystem_from_spectrum
from cosim.waves.wave_fmu import exosystem_size_problems, wave_fmu_for

H_STEP = 0.01
# An oscillator, the paper's decaying case (2) and a block with real eigenvalues far apart.
BLOCKS = [np.array([[0.0, 1.0], [-4.0, 0.0]]), np.array([[-0.2, 2.3], [-2.1, -0.4]]), np.array([[-3.0, 1.0], [0.5, -150.0]])]
G3 = scipy.linalg.block_diag(*BLOCKS)
H3 = np.arange(24.0).reshape(4, 6) / 10.0
XI0_3 = np.array([1.0, 0.5, -1.0, 2.0, 0.3, 0.7])


def sea(components: int) -> dict:
    return {
        "type": "jonswap",
        "Hs": 2.0,
        "Tp": 9.0,
        "components": components,
        "omega": [0.3, 2.5],
        "seed": 3,
        "gains": [0.11, 0.08, 0.13, 0.15],
    }


def start_values(G, H, xi0, *, blocks: bool = True) -> dict:
    return wave_start_values(np.asarray(G), np.asarray(H), np.asarray(xi0), blocks=blocks)


def fmpy_run(slave, steps: int, names: list[str]) -> np.ndarray:
    out = np.empty((steps, len(names)))
    for k in range(steps):
        slave.fmu.doStep(k * H_STEP, H_STEP)
        out[k] = slave.get(names)
    return out


# ---------------------------------------------------------------------------- the exact propagation


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_simulate_fmu_matches_expm_of_the_assembled_g(fmu_paths, fmi3_paths, version):
    path = fmu_paths["WaveBlocks"] if version == "2.0" else fmi3_paths["WaveBlocks"]
    names = [*DISTURBANCES, *exosystem_states(8)]
    result = simulate_fmu(str(path), stop_time=2.0, output_interval=H_STEP, start_values=start_values(G3, H3, XI0_3), output=names)
    expected = np.array([scipy.linalg.expm(G3 * t) @ XI0_3 for t in result["time"]])
    xi = np.column_stack([result[f"xi[{i}]"] for i in range(1, 7)])
    forces = np.column_stack([result[name] for name in DISTURBANCES])
    np.testing.assert_allclose(xi, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(forces, expected @ H3.T, rtol=0, atol=1e-12 * np.abs(expected @ H3.T).max())
    assert np.all(result["xi[7]"] == 0.0) and np.all(result["xi[8]"] == 0.0)  # beyond n


def test_defaults_are_the_paper_case_1(fmu_paths):
    result = simulate_fmu(str(fmu_paths["WaveBlocks"]), stop_time=3.0, output_interval=H_STEP)
    t = result["time"]
    np.testing.assert_allclose(result["xi[1]"], np.cos(t), atol=1e-12)
    np.testing.assert_allclose(result["xi[2]"], -np.sin(t), atol=1e-12)
    np.testing.assert_allclose(result["F_z"], 1.5 * np.cos(t), atol=1e-12)


def test_a_sea_of_512_components_is_its_sum_of_cosines(open_slave):
    exo = exosystem_from_spectrum(sea(512), depth=5.0)
    assert exo.n == 1024
    wave = open_slave("WaveBlocks").initialize(start_values(exo.G, exo.H, exo.xi0))
    names = [*DISTURBANCES, "xi[1]", "xi[1023]", "xi[1024]"]
    found = fmpy_run(wave, 2000, names)
    times = H_STEP * np.arange(1, 2001)
    expected = force_time_series(exo, times)  # sum_j L_j e^{-k_j d} cos(-omega_j t + eps_j)
    assert np.abs(found[:, :4] - expected).max() / np.abs(expected).max() < 1e-11
    last = exo.components.amplitude[-1] * exo.omega_e[-1] * np.sin(-exo.omega_e[-1] * times + exo.phase_e[-1])
    np.testing.assert_allclose(found[:, 6], last, rtol=0, atol=1e-11 * np.abs(last).max())


def test_same_sea_as_the_dense_fmu(open_slave):
    exo = exosystem_from_spectrum(sea(16), depth=5.0)
    names = [*DISTURBANCES, *exosystem_states(32)]
    dense = fmpy_run(open_slave("WaveExosystem", "dense").initialize(start_values(exo.G, exo.H, exo.xi0, blocks=False)), 3000, names)
    blocks = fmpy_run(open_slave("WaveBlocks", "blocks").initialize(start_values(exo.G, exo.H, exo.xi0)), 3000, names)
    assert np.abs(blocks - dense).max() <= 1e-12 * np.abs(dense).max()


def test_output_derivatives_are_h_g_xi(open_slave):
    wave = open_slave("WaveBlocks").initialize(start_values(G3, H3, XI0_3))
    names = [*DISTURBANCES, *exosystem_states(8)]
    vrs = [wave.vr[name] for name in names]
    for k in range(30):
        if k % 10 == 0:
            xi = wave.get(exosystem_states(6))
            for order in (1, 2):
                found = np.array(wave.fmu.getRealOutputDerivatives(vrs, [order] * len(vrs)))
                gk = np.linalg.matrix_power(G3, order)
                np.testing.assert_allclose(found[:4], H3 @ gk @ xi, rtol=1e-12, atol=1e-12)
                np.testing.assert_allclose(found[4:10], gk @ xi, rtol=1e-12, atol=1e-12)
                assert np.all(found[10:] == 0.0)
        wave.fmu.doStep(k * H_STEP, H_STEP)


def test_fmu_state_replays_bit_identically_in_a_fresh_instance(open_slave):
    exo = exosystem_from_spectrum(sea(64))
    slave = open_slave("WaveBlocks", "original").initialize(start_values(exo.G, exo.H, exo.xi0))
    names = [*DISTURBANCES, *exosystem_states(exo.n)]
    fmpy_run(slave, 50, names)
    state = slave.fmu.getFMUstate()
    data = slave.fmu.serializeFMUstate(state)
    slave.fmu.freeFMUstate(state)
    first = np.array([_step(slave, k, names) for k in range(50, 150)])
    fresh = open_slave("WaveBlocks", "fresh")
    restored = fresh.fmu.deSerializeFMUstate(data)
    fresh.fmu.setFMUstate(restored)
    fresh.fmu.freeFMUstate(restored)
    assert np.array_equal(np.array([_step(fresh, k, names) for k in range(50, 150)]), first)


def _step(slave, k: int, names: list[str]) -> np.ndarray:
    slave.fmu.doStep(k * H_STEP, H_STEP)
    return slave.get(names)


def test_odd_n_is_refused_at_initialisation(open_slave):
    wave = open_slave("WaveBlocks", log=True)
    wave.fmu.setupExperiment(startTime=0.0)
    wave.fmu.setInteger([wave.vr["n"]], [3])
    wave.fmu.enterInitializationMode()
    wave.refused(
        "fmi2ExitInitializationMode", wave.fmu.exitInitializationMode, match=r"n must be even \(two states per 2x2 block of G\), but was 3"
    )


# ---------------------------------------------------------------------------- a second importer


def test_libcosim_gives_the_same_results(open_slave, fmu_paths: dict[str, Path]):
    exo = exosystem_from_spectrum(sea(64), depth=5.0)
    values = start_values(exo.G, exo.H, exo.xi0)
    names = [*DISTURBANCES, "xi[1]", "xi[64]", "xi[128]"]
    system = LibcosimSystem(H_STEP)
    try:
        system.add("wave", fmu_paths["WaveBlocks"])
        system.initial_values("wave", values)
        found = system.run(500, {"wave": names})["wave"]
    finally:
        system.close()
    expected = fmpy_run(open_slave("WaveBlocks").initialize(values), 500, names)
    assert np.max(np.abs(found - expected)) <= 1e-12 * max(1.0, np.abs(expected).max())
    assert np.abs(found[-1, :4]).max() > 0.01  # the sea's parameters reached the FMU


# ---------------------------------------------------------------------------- which FMU, which form


def test_start_values_of_the_block_form():
    values = start_values(G3, H3, XI0_3)
    assert values["n"] == 6
    assert [values[f"G_block[2,{i},{j}]"] for i in (1, 2) for j in (1, 2)] == [-0.2, 2.3, -2.1, -0.4]
    assert not any(name.startswith("G[") for name in values)
    assert values["H[4,6]"] == H3[3, 5] and values["xi0[6]"] == XI0_3[5]
    with pytest.raises(InputError, match=r"disturbance\.G: the wave FMU takes G by its 2x2 diagonal blocks"):
        start_values(np.ones((4, 4)), np.ones((4, 4)), np.ones(4))


def test_default_fmu_hands_large_seas_to_the_block_form():
    assert wave_fmu_for("WaveExosystem", 32) == "WaveExosystem"
    assert wave_fmu_for("WaveExosystem", 34) == "WaveBlocks"
    assert wave_fmu_for("other.fmu", 1024) == "other.fmu"


def test_explicit_g_beyond_the_dense_fmu_must_be_block_diagonal():
    assert exosystem_size_problems(np.eye(32), key="disturbance.G") == []
    assert exosystem_size_problems(scipy.linalg.block_diag(*[BLOCKS[0]] * 100), key="disturbance.G") == []
    coupled = scipy.linalg.block_diag(*[BLOCKS[0]] * 20)
    coupled[0, 5] = 0.1
    (problem,) = exosystem_size_problems(coupled, key="disturbance.G")
    assert problem.startswith("disturbance.G: 40 states need the block-diagonal wave FMU WaveBlocks")
    (problem,) = exosystem_size_problems(np.zeros((1026, 1026)), key="disturbance.G")
    assert problem == "disturbance.G: the wave FMUs hold at most 1024 states, found 1026"


def test_a_sea_of_256_components_runs_on_wave_blocks(tmp_path):
    data = {
        "name": "big",
        "time": {"stop": 1.0, "step": H_STEP},
        "plant": {"fmu": "AuvLinear"},
        "disturbance": {"spectrum": sea(256)},
        "controller": {"type": "lqr"},
    }
    prepared = prepare(validate(data, source="big.yaml", base_dir=tmp_path))
    assert prepared.waves is not None and prepared.waves.description.modelName == "WaveBlocks"
    block = next(b for b in prepared.loop.blocks if b.name == "waves")
    assert block.start_values["n"] == 512 and "G_block[256,2,1]" in block.start_values
