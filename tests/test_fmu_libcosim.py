"""The FMUs run in a second, independent importer (libcosim) with the same results as in FMPy.

libcosim's fixed-step algorithm is Jacobi, so each comparison drives FMPy through the same
sampled-data loop by hand: read every output at t_k, set every input, step every FMU over
[t_k, t_k + h]. libcosim initialises inside its first step, so values are compared at t_1 ... t_N.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmu_support import Slave
from libcosim_support import LibcosimError, LibcosimSystem, run_controlled, to_nanoseconds

H = 0.01
STATES = ["w", "q", "theta", "z"]
FORCES = ["F_w", "F_q", "F_theta", "F_z"]
CASE_2 = {"G[1,1]": -0.2, "G[1,2]": 2.3, "G[2,1]": -2.1, "G[2,2]": -0.4}
# The paper's case (1) state feedback, K for Q = I, R = 1, alpha = 0.5 (docs/method.md).
K_PAPER = np.array([-6.149321, -8.18931, -19.630701, 4.302381])


@pytest.fixture
def libcosim():
    systems: list[LibcosimSystem] = []

    def make(step_size: float = H) -> LibcosimSystem:
        systems.append(LibcosimSystem(step_size))
        return systems[-1]

    yield make
    for system in systems:
        system.close()


@pytest.fixture
def fmpy_slave(open_slave):
    """The FMPy side: open_slave(name, instance) initialised with start values, terminated at the end."""

    def open_(name: str, start: dict[str, float | int] | None = None, instance: str = "instance") -> Slave:
        return open_slave(name, instance, terminate=True).initialize(start)

    return open_


def _fmpy_alone(slave: Slave, names: list[str], steps: int) -> np.ndarray:
    out = np.empty((steps, len(names)))
    for k in range(steps):
        slave.fmu.doStep(k * H, H)
        out[k] = slave.get(names)
    return out


def _assert_equal_to_1e12(found: np.ndarray, expected: np.ndarray) -> None:
    scale = max(1.0, float(np.max(np.abs(expected))))
    assert np.max(np.abs(found - expected)) <= 1e-12 * scale


# ---------------------------------------------------------------------------- one FMU alone


def test_wave_exosystem_alone(libcosim, fmpy_slave, fmu_paths: dict[str, Path]) -> None:
    steps, names = 500, FORCES + ["xi[1]", "xi[2]"]
    start = {**CASE_2, "xi0[2]": 0.5}
    system = libcosim()
    system.add("wave", fmu_paths["WaveExosystem"])
    system.initial_values("wave", start)
    found = system.run(steps, {"wave": names})["wave"]
    assert system.time == steps * H
    expected = _fmpy_alone(fmpy_slave("WaveExosystem", start), names, steps)
    _assert_equal_to_1e12(found, expected)
    assert abs(found[-1, 0]) < 0.5 * abs(found[0, 0])  # case (2) decays: the parameters reached the FMU


def test_wave_exosystem_with_more_states(libcosim, fmpy_slave, fmu_paths: dict[str, Path]) -> None:
    """The Integer parameter n goes through libcosim's integer initial values."""
    steps, names = 300, FORCES + ["xi[3]", "xi[4]"]
    start = {"n": 4, "G[3,4]": 1.0, "G[4,3]": -4.0, "xi0[3]": 2.0, "H[1,3]": 1.0}
    system = libcosim()
    system.add("wave", fmu_paths["WaveExosystem"])
    system.initial_values("wave", start)
    found = system.run(steps, {"wave": names})["wave"]
    _assert_equal_to_1e12(found, _fmpy_alone(fmpy_slave("WaveExosystem", start), names, steps))
    np.testing.assert_allclose(found[:, 4], 2.0 * np.cos(2.0 * H * np.arange(1, steps + 1)), atol=1e-12)


@pytest.mark.parametrize(
    "name, start",
    [
        ("AuvLinear", {"theta0": 5.0, "delta_s": 0.1, "F_q": 0.02}),
        ("AuvNonlinear", {"theta0": 0.1, "w0": 0.2, "delta_s": 0.4, "F_w": 0.01}),  # a saturated fin
    ],
)
def test_plant_alone_with_parameters_and_constant_input(
    libcosim, fmpy_slave, fmu_paths: dict[str, Path], name: str, start: dict[str, float]
) -> None:
    steps = 500
    names = STATES + (["delta_s_applied"] if name == "AuvNonlinear" else [])
    system = libcosim()
    system.add("plant", fmu_paths[name])
    system.initial_values("plant", start)
    found = system.run(steps, {"plant": names})["plant"]
    expected = _fmpy_alone(fmpy_slave(name, start), names, steps)
    _assert_equal_to_1e12(found, expected)
    assert found[0, 2] != 0.0 and not np.allclose(found[-1], found[0])


# ---------------------------------------------------------------------------- connected FMUs


def test_exosystem_drives_auv_linear(libcosim, fmpy_slave, fmu_paths: dict[str, Path]) -> None:
    steps = 1000
    system = libcosim()
    system.add("wave", fmu_paths["WaveExosystem"])
    system.add("plant", fmu_paths["AuvLinear"])
    system.initial_values("wave", CASE_2)
    system.initial_values("plant", {"theta0": 5.0, "delta_s": -0.05})
    system.connect_same_names("wave", "plant", FORCES)
    found = system.run(steps, {"plant": STATES + FORCES, "wave": FORCES})

    wave = fmpy_slave("WaveExosystem", CASE_2, "wave")
    plant = fmpy_slave("AuvLinear", {"theta0": 5.0, "delta_s": -0.05}, "plant")
    expected_plant = np.empty((steps, 4))
    expected_wave = np.empty((steps, 4))
    for k in range(steps):  # Jacobi: inputs over [t_k, t_k + h] are the outputs at t_k
        plant.set(dict(zip(FORCES, wave.get(FORCES))))
        wave.fmu.doStep(k * H, H)
        plant.fmu.doStep(k * H, H)
        expected_plant[k] = plant.get(STATES)
        expected_wave[k] = wave.get(FORCES)
    _assert_equal_to_1e12(found["plant"][:, :4], expected_plant)
    _assert_equal_to_1e12(found["wave"], expected_wave)
    # The plant's inputs after step k are the wave's outputs at t_k (one step behind).
    assert np.array_equal(found["plant"][1:, 4:], found["wave"][:-1])
    assert np.array_equal(found["plant"][0, 4:], [1.1, 0.8, 1.3, 1.5])  # H xi0 during the first step
    alone = _fmpy_alone(fmpy_slave("AuvLinear", {"theta0": 5.0, "delta_s": -0.05}, "alone"), STATES, steps)
    assert np.max(np.abs(alone - expected_plant)) > 1e-2  # the coupling matters


# ---------------------------------------------------------------------------- controller in the loop


def _fmpy_controlled(plant: Slave, wave: Slave | None, controller, steps: int) -> tuple[np.ndarray, np.ndarray]:
    measurements = np.empty((steps + 1, 4))
    commands = np.empty((steps, 1))
    measurements[0] = plant.get(STATES)
    for k in range(steps):
        commands[k] = controller(k, measurements[k])
        plant.set({"delta_s": commands[k, 0]})
        if wave is not None:
            plant.set(dict(zip(FORCES, wave.get(FORCES))))
            wave.fmu.doStep(k * H, H)
        plant.fmu.doStep(k * H, H)
        measurements[k + 1] = plant.get(STATES)
    return measurements, commands


def _state_feedback(k: int, y: np.ndarray) -> list[float]:
    return [float(-K_PAPER @ y)]


def test_python_controller_through_override_manipulator(libcosim, fmpy_slave, fmu_paths: dict[str, Path]) -> None:
    """delta_s = -K x computed in Python every step from the plant outputs, the wave connected."""
    steps, start = 1000, {"theta0": 5.0}
    system = libcosim()
    system.add("wave", fmu_paths["WaveExosystem"])
    system.add("plant", fmu_paths["AuvLinear"])
    system.initial_values("plant", start)
    system.connect_same_names("wave", "plant", FORCES)
    y, u = run_controlled(
        system, steps, _state_feedback, plant="plant", measured=STATES, actuated=["delta_s"], initial_measurement=[0.0, 0.0, 5.0, 0.0]
    )
    y_ref, u_ref = _fmpy_controlled(
        fmpy_slave("AuvLinear", start, "plant"), fmpy_slave("WaveExosystem", {}, "wave"), _state_feedback, steps
    )
    assert np.array_equal(y[0], y_ref[0])
    _assert_equal_to_1e12(y, y_ref)
    _assert_equal_to_1e12(u, u_ref)
    assert np.max(np.abs(y[steps // 2 :, 2])) < 1.5  # the feedback holds the pitch against the waves
    open_loop = _fmpy_alone(fmpy_slave("AuvLinear", start, "open"), STATES, steps)
    assert abs(open_loop[-1, 2]) > 100.0  # the paper's plant is unstable without it


def test_saturating_controller_on_auv_nonlinear(libcosim, fmpy_slave, fmu_paths: dict[str, Path]) -> None:
    """A pitch controller whose commands exceed the fin limit at first; the FMU saturates them."""
    steps, start = 600, {"theta0": 0.3, "q0": 0.1}

    def pitch_control(k: int, y: np.ndarray) -> list[float]:
        return [float(2.0 * y[2] + 1.0 * y[1])]

    system = libcosim()
    system.add("plant", fmu_paths["AuvNonlinear"])
    system.initial_values("plant", start)
    y, u = run_controlled(
        system, steps, pitch_control, plant="plant", measured=STATES, actuated=["delta_s"], initial_measurement=[0.0, 0.1, 0.3, 0.0]
    )
    y_ref, u_ref = _fmpy_controlled(fmpy_slave("AuvNonlinear", start), None, pitch_control, steps)
    _assert_equal_to_1e12(y, y_ref)
    _assert_equal_to_1e12(u, u_ref)
    assert np.max(np.abs(u)) > 0.2374  # the saturation was exercised
    assert system.read("plant", ["delta_s_applied"])[0] == pytest.approx(np.clip(u[-1, 0], -0.2374, 0.2374))


# ---------------------------------------------------------------------------- the helper itself


def test_fmu_errors_reach_the_libcosim_master(libcosim, fmu_paths: dict[str, Path]) -> None:
    system = libcosim()
    system.add("plant", fmu_paths["AuvLinear"])
    system.step()
    system.override("plant", {"theta0": 1.0})
    with pytest.raises(
        LibcosimError,
        match=r"step 2 failed: .*fmi2SetReal: variable 'theta0' is a fixed parameter "
        r"and cannot be set after initialisation",
    ):
        system.step()


def test_helper_refuses_what_it_cannot_do(libcosim, fmu_paths: dict[str, Path]) -> None:
    assert to_nanoseconds(0.01) == 10_000_000
    with pytest.raises(ValueError, match=r"whole number of nanoseconds, but was 1e-10 s"):
        to_nanoseconds(1e-10)
    system = libcosim()
    system.add("wave", fmu_paths["WaveExosystem"])
    with pytest.raises(KeyError, match=r"wave has no variable 'F_x'"):
        system.reference("wave", "F_x")
    with pytest.raises(KeyError, match=r"unknown instance 'plant'"):
        system.reference("plant", "w")
    with pytest.raises(ValueError, match=r"instance name 'wave' is already used"):
        system.add("wave", fmu_paths["WaveExosystem"])
    system.step(3)
    assert system.time == pytest.approx(0.03, abs=1e-15) and system.steps_taken == 3
    with pytest.raises(LibcosimError, match=r"Initial values must be set before simulation is started"):
        system.initial_values("wave", {"xi0[1]": 2.0})
