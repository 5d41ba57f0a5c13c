"""The FMUs compute what they claim, each checked against an independent computation.

The linear FMUs against scipy's matrix exponential (and closed-form sinusoids), the nonlinear plant
against solve_ivp of the same equations written out here from the coefficient file, its
finite-difference linearisation against A = M^-1 C, B = M^-1 D, input and output derivatives
against their exact counterparts, FMU states by bit-identical replay, and variable step sizes.
All FMUs are driven through FMPy's low-level FMU2Slave API with t_k computed from k.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml
from fmu_support import Slave
from scipy.integrate import solve_ivp

PAPER_A = np.array([[-1.040, 0.865, -0.020, 0.0], [6.000, -0.681, 0.708, 0.0], [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, -2.0, 0.0]])
PAPER_B = np.array([-0.072, -0.722, 0.0, 0.0])
STATES = ["w", "q", "theta", "z"]
FORCES = ["F_w", "F_q", "F_theta", "F_z"]
PAPER_H = np.array([[1.1, 0.0], [0.8, 0.0], [1.3, 0.0], [1.5, 0.0]])
CASE_1 = np.array([[0.0, 1.0], [-1.0, 0.0]])
CASE_2 = np.array([[-0.2, 2.3], [-2.1, -0.4]])

_REPO = Path(__file__).resolve().parents[1]
COEFFICIENT_FILES = [_REPO.parent / "shared" / "data" / "remus_prestero2001.yaml", _REPO / "cosim" / "plant" / "remus_prestero2001.yaml"]


def _relative_error(found: np.ndarray, expected: np.ndarray, *, per_time: bool = False) -> float:
    """Largest deviation relative to the largest magnitude of the expected trajectory, or, per_time,
    the largest of ||found(t_k) - expected(t_k)|| / ||expected(t_k)|| (for trajectories that never pass 0)."""
    if per_time:
        return float(np.max(np.linalg.norm(found - expected, axis=1) / np.linalg.norm(expected, axis=1)))
    return float(np.max(np.abs(found - expected)) / np.max(np.abs(expected)))


# ---------------------------------------------------------------------------- driving the FMUs


def _matrix_parameters(name: str, matrix: np.ndarray) -> dict[str, float]:
    if matrix.ndim == 1:
        return {f"{name}[{i + 1}]": float(v) for i, v in enumerate(matrix)}
    return {f"{name}[{i + 1},{j + 1}]": float(matrix[i, j]) for i in range(matrix.shape[0]) for j in range(matrix.shape[1])}


def _linear_exact(a: np.ndarray, b: np.ndarray, x0: np.ndarray, u: np.ndarray, du: np.ndarray, times: np.ndarray):
    """x(t) of x' = A x + Bu (u0 + du t) by expm of the augmented system [[A, Bu, 0], [0, 0, I], [0, 0, 0]]."""
    n, m = a.shape[0], b.shape[1]
    ramp = bool(np.any(du))
    big = np.zeros((n + (2 if ramp else 1) * m,) * 2)
    big[:n, :n], big[:n, n : n + m] = a, b
    if ramp:
        big[n : n + m, n + m :] = np.eye(m)
    z0 = np.concatenate([x0, u, du] if ramp else [x0, u])
    return np.array([(scipy.linalg.expm(big * t) @ z0)[:n] for t in times])


def _plant_inputs_matrix(b: np.ndarray) -> np.ndarray:
    """The input matrix of [delta_s, F_w, F_q, F_theta, F_z]: B for the fin, I for F."""
    return np.column_stack([b, np.eye(4)])


# ---------------------------------------------------------------------------- AuvLinear


@pytest.mark.parametrize("model", ["paper", "modified"])
def test_auv_linear_matches_matrix_exponential(open_slave, model: str) -> None:
    h, steps = 0.01, 3000
    a, b = PAPER_A.copy(), PAPER_B.copy()
    plant = open_slave("AuvLinear")
    x0 = np.array([0.0, 0.0, 5.0, 0.0])
    parameters = {"theta0": 5.0}
    if model == "modified":  # a pitch-stable model, set through the A and B parameters
        a[0, 2], a[1, 2], b = 0.02, -0.708, np.array([-0.125, -0.709, 0.0, 0.0])
        x0 = np.array([0.1, -0.2, 5.0, 1.0])
        parameters = {"w0": 0.1, "q0": -0.2, "theta0": 5.0, "z0": 1.0, **_matrix_parameters("A", a), **_matrix_parameters("B", b[:, None])}
    plant.initialize(parameters)
    u = np.array([0.1, 0.05, -0.02, 0.03, -0.1])
    plant.set(dict(zip(["delta_s", *FORCES], u)))
    found = [plant.get(STATES)]
    for k in range(steps):
        plant.fmu.doStep(k * h, h)
        found.append(plant.get(STATES))
    times = np.arange(steps + 1) * h
    expected = _linear_exact(a, _plant_inputs_matrix(b), x0, u, np.zeros(5), times)
    assert found[0].tolist() == x0.tolist()
    assert _relative_error(np.array(found), expected, per_time=True) < 1e-9


def test_auv_linear_defaults_are_paper_eq_31(open_slave) -> None:
    plant = open_slave("AuvLinear")
    assert np.array_equal([[float(plant.start[f"A[{i},{j}]"]) for j in range(1, 5)] for i in range(1, 5)], PAPER_A)
    plant.initialize()
    assert np.array_equal(plant.get([f"B[{i},1]" for i in range(1, 5)]), PAPER_B)


def test_auv_linear_ramp_inputs_through_input_derivatives(open_slave) -> None:
    """With fmi2SetRealInputDerivatives the FMU integrates the ramp exactly, not a staircase."""
    h, steps = 0.01, 1000
    u0 = np.array([0.1, 0.05, -0.02, 0.03, -0.1])
    du = np.array([-0.02, 0.01, 0.03, -0.01, 0.02])
    names = ["delta_s", *FORCES]

    def run(with_derivatives: bool) -> np.ndarray:
        plant = open_slave("AuvLinear").initialize({"theta0": 5.0})
        vrs = [plant.vr[n] for n in names]
        found = [plant.get(STATES)]
        for k in range(steps):
            t = k * h
            plant.set(dict(zip(names, u0 + du * t)))
            if with_derivatives:
                plant.fmu.setRealInputDerivatives(vrs, [1] * 5, list(du))
            plant.fmu.doStep(t, h)
            found.append(plant.get(STATES))
        return np.array(found)

    times = np.arange(steps + 1) * h
    expected = _linear_exact(PAPER_A, _plant_inputs_matrix(PAPER_B), np.array([0, 0, 5.0, 0]), u0, du, times)
    assert _relative_error(run(True), expected, per_time=True) < 1e-9
    assert _relative_error(run(False), expected, per_time=True) > 1e-5  # zero-order hold is measurably different


# ---------------------------------------------------------------------------- WaveExosystem


def _sea(components: int = 16, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """G, H, xi0 of a sum of sinusoids v_j = L_j cos(omega_j t - eps_j), and the closed form's parameters."""
    rng = np.random.default_rng(seed)
    omega = np.linspace(0.4, 2.5, components)
    amplitude = rng.uniform(0.1, 1.0, components)
    phase = rng.uniform(0.0, 2 * np.pi, components)
    n = 2 * components
    g = np.zeros((n, n))
    xi0 = np.zeros(n)
    for j in range(components):
        g[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] = [[0.0, 1.0], [-(omega[j] ** 2), 0.0]]
        xi0[2 * j : 2 * j + 2] = amplitude[j] * np.cos(phase[j]), amplitude[j] * omega[j] * np.sin(phase[j])
    h = np.zeros((4, n))
    h[:, 0::2] = np.array([1.1, 0.8, 1.3, 1.5])[:, None]
    h[1, 1::2] = 0.05  # a velocity term too, so that every entry of H matters
    return g, h, xi0, np.stack([omega, amplitude, phase])


def _run_wave(slave: Slave, g: np.ndarray, h_matrix: np.ndarray, xi0: np.ndarray, times: np.ndarray) -> np.ndarray:
    n = len(xi0)
    slave.initialize({"n": n, **_matrix_parameters("G", g), **_matrix_parameters("H", h_matrix), **_matrix_parameters("xi0", xi0)})
    names = FORCES + [f"xi[{i + 1}]" for i in range(n)]
    found = [slave.get(names)]
    for k in range(len(times) - 1):
        slave.fmu.doStep(times[k], times[k + 1] - times[k])
        found.append(slave.get(names))
    return np.array(found)


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_wave_exosystem_paper_cases_match_expm(open_slave, case: str) -> None:
    g = CASE_1 if case == "case1" else CASE_2
    xi0 = np.array([1.0, 0.0])
    times = np.arange(3001) * 0.01
    found = _run_wave(open_slave("WaveExosystem"), g, PAPER_H, xi0, times)
    xi = np.array([scipy.linalg.expm(g * t) @ xi0 for t in times])
    assert _relative_error(found[:, 4:], xi, per_time=True) < 1e-9
    assert _relative_error(found[:, :4], xi @ PAPER_H.T) < 1e-9
    if case == "case1":  # and the closed form: xi = [cos t, -sin t]
        assert np.max(np.abs(found[:, 4] - np.cos(times))) < 1e-9
        assert np.max(np.abs(found[:, 5] + np.sin(times))) < 1e-9


def test_wave_exosystem_irregular_sea_of_16_components(open_slave) -> None:
    g, h_matrix, xi0, (omega, amplitude, phase) = _sea()
    times = np.arange(3001) * 0.01
    found = _run_wave(open_slave("WaveExosystem"), g, h_matrix, xi0, times)
    v = amplitude * np.cos(np.outer(times, omega) - phase)  # closed form of each component
    dv = -amplitude * omega * np.sin(np.outer(times, omega) - phase)
    xi_exact = np.empty((len(times), 32))
    xi_exact[:, 0::2], xi_exact[:, 1::2] = v, dv
    assert _relative_error(found[:, 4:], xi_exact, per_time=True) < 1e-9
    assert _relative_error(found[:, :4], xi_exact @ h_matrix.T) < 1e-9
    xi_expm = np.array([scipy.linalg.expm(g * t) @ xi0 for t in times[::300]])
    assert _relative_error(found[::300, 4:], xi_expm) < 1e-9


def test_wave_output_derivatives_are_h_g_xi(open_slave) -> None:
    g, h_matrix, xi0, _ = _sea(components=8, seed=5)
    g[:2, :2] = CASE_2  # a non-symmetric block as well
    wave = open_slave("WaveExosystem")
    wave.initialize({"n": 16, **_matrix_parameters("G", g), **_matrix_parameters("H", h_matrix), **_matrix_parameters("xi0", xi0)})
    xi_names = [f"xi[{i + 1}]" for i in range(16)]
    vrs = [wave.vr[n] for n in FORCES + xi_names]
    for k in range(40):
        if k % 10 == 0:
            xi = wave.get(xi_names)
            for order in (1, 2):
                found = np.array(wave.fmu.getRealOutputDerivatives(vrs, [order] * len(vrs)))
                gk = np.linalg.matrix_power(g, order)
                np.testing.assert_allclose(found[:4], h_matrix @ gk @ xi, rtol=1e-12, atol=1e-12)
                np.testing.assert_allclose(found[4:], gk @ xi, rtol=1e-12, atol=1e-12)
        wave.fmu.doStep(k * 0.05, 0.05)


# ---------------------------------------------------------------------------- AuvNonlinear


@pytest.fixture(scope="module")
def coefficients() -> dict[str, float]:
    """The REMUS coefficients, flattened from the shared coefficient file."""
    path = next((p for p in COEFFICIENT_FILES if p.is_file()), None)
    if path is None:
        pytest.fail(f"coefficient file not found: expected one of {[str(p) for p in COEFFICIENT_FILES]}")
    data = yaml.safe_load(path.read_text())
    flat: dict[str, float] = {}
    for group in ("rigid_body", "added_mass", "lift_and_moment", "crossflow_drag", "fins"):
        flat.update({k: float(v) for k, v in data[group].items()})
    return flat


def test_auv_nonlinear_defaults_are_the_coefficient_file(open_slave, coefficients: dict[str, float]) -> None:
    plant = open_slave("AuvNonlinear")
    for name in ("x_G", "x_B", "z_B"):  # the model assumes these are zero
        assert coefficients[name] == 0.0
    names = [n for n in coefficients if n not in ("x_G", "x_B", "z_B")]
    assert {n: float(plant.start[n]) for n in names} == {n: coefficients[n] for n in names}
    plant.initialize()
    assert plant.get(names).tolist() == [coefficients[n] for n in names]
    assert plant.get(["u"]).tolist() == [2.0]  # the paper's forward speed (eq. 31), not the thesis' 1.54


def _nonlinear_rhs(c: dict[str, float], u: float, delta, force):
    """Seed paper eq. (1) with x_G = x_B = z_B = 0, written out from the model's documentation.

    delta (the commanded fin angle) and force (F) are constants or functions of t.
    """
    m, zg, W, B = c["m"], c["z_G"], c["W"], c["B"]
    mass = np.array([[m - c["Z_wdot"], -c["Z_qdot"]], [-c["M_wdot"], c["Iyy"] - c["M_qdot"]]])
    command = delta if callable(delta) else (lambda t: delta)
    disturbance = force if callable(force) else (lambda t: force)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        w, q, theta, _ = x
        d = np.clip(command(t), -c["delta_max"], c["delta_max"])
        heave = (
            m * u * q
            + m * zg * q**2
            + c["Z_uq"] * u * q
            + c["Z_uw"] * u * w
            + c["Z_ww"] * w * abs(w)
            + c["Z_qq"] * q * abs(q)
            + (W - B) * np.cos(theta)
            + c["Z_uu_delta"] * u**2 * d
        )
        pitch = (
            -m * zg * w * q
            + c["M_uq"] * u * q
            + c["M_uw"] * u * w
            + c["M_ww"] * w * abs(w)
            + c["M_qq"] * q * abs(q)
            - zg * W * np.sin(theta)
            + c["M_uu_delta"] * u**2 * d
        )
        wdot, qdot = np.linalg.solve(mass, [heave, pitch])
        return np.array([wdot, qdot, q, w * np.cos(theta) - u * np.sin(theta)]) + disturbance(t)

    return rhs


def _fin_command(t: float) -> float:
    """Beyond the fin limit (0.2374 rad) in the first and third phase, inside it in between."""
    return 0.4 if t < 3.0 else (-0.1 if t < 5.0 else (-0.6 if t < 7.0 else 0.05))


def test_auv_nonlinear_matches_solve_ivp(open_slave, coefficients: dict[str, float]) -> None:
    h, steps = 0.01, 1000
    x0 = np.array([0.1, -0.05, 0.2, 0.0])
    force = np.array([0.05, -0.02, 0.0, 0.01])
    plant = open_slave("AuvNonlinear").initialize(dict(zip(["w0", "q0", "theta0", "z0"], x0)))
    plant.set(dict(zip(FORCES, force)))
    times = np.arange(steps + 1) * h
    commands = np.array([_fin_command(t) for t in times[:-1]])
    found, applied = [plant.get(STATES)], []
    for k in range(steps):
        plant.set({"delta_s": commands[k]})
        applied.append(plant.get(["delta_s_applied"])[0])
        plant.fmu.doStep(k * h, h)
        found.append(plant.get(STATES))
    found = np.array(found)
    # The reference integrates each phase of constant command separately, so DOP853 never steps
    # across a discontinuity.
    expected = [x0]
    x = x0
    edges = [0] + [k for k in range(1, steps) if commands[k] != commands[k - 1]] + [steps]
    for start, stop in zip(edges[:-1], edges[1:]):
        rhs = _nonlinear_rhs(coefficients, 2.0, commands[start], force)
        sol = solve_ivp(rhs, (times[start], times[stop]), x, method="DOP853", rtol=1e-11, atol=1e-13, t_eval=times[start + 1 : stop + 1])
        expected.extend(sol.y.T)
        x = sol.y[:, -1]
    expected = np.array(expected)
    assert np.max(np.abs(found - expected)) < 1e-6
    assert np.array_equal(applied, np.clip(commands, -0.2374, 0.2374))
    assert np.sum(np.abs(commands) > 0.2374) > 300  # the manoeuvre is saturated a good part of the time
    assert np.max(np.abs(found[:, 0])) > 0.1  # heave fast enough that the w|w| drag matters


def test_auv_nonlinear_ramp_inputs_through_input_derivatives(open_slave, coefficients: dict[str, float]) -> None:
    """RK4 evaluates the interpolated inputs inside each step: delta_s = d0 + dd t, F_w = f0 + df t."""
    h, steps = 0.01, 1000
    d0, dd, f0, df = -0.1, 0.03, 0.02, -0.01
    x0 = np.array([0.05, 0.0, 0.1, 0.0])
    plant = open_slave("AuvNonlinear").initialize(dict(zip(["w0", "q0", "theta0", "z0"], x0)))
    vrs = [plant.vr["delta_s"], plant.vr["F_w"]]
    found = [plant.get(STATES)]
    for k in range(steps):
        t = k * h
        plant.set({"delta_s": d0 + dd * t, "F_w": f0 + df * t})
        plant.fmu.setRealInputDerivatives(vrs, [1, 1], [dd, df])
        plant.fmu.doStep(t, h)
        found.append(plant.get(STATES))
    times = np.arange(steps + 1) * h
    rhs = _nonlinear_rhs(coefficients, 2.0, lambda t: d0 + dd * t, lambda t: np.array([f0 + df * t, 0, 0, 0]))
    sol = solve_ivp(rhs, (0.0, times[-1]), x0, method="DOP853", rtol=1e-11, atol=1e-13, t_eval=times)
    assert np.max(np.abs(np.array(found) - sol.y.T)) < 1e-6
    assert d0 + dd * times[-1] < coefficients["delta_max"]  # the ramp stays inside the fin limit


def _coefficient_model(c: dict[str, float], u: float) -> tuple[np.ndarray, np.ndarray]:
    """A = M^-1 C, B = M^-1 D (linearisation_notes of the coefficient file)."""
    m = c["m"]
    mass = np.array([[m - c["Z_wdot"], -c["Z_qdot"], 0, 0], [-c["M_wdot"], c["Iyy"] - c["M_qdot"], 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    cc = np.array(
        [[c["Z_uw"] * u, (m + c["Z_uq"]) * u, 0, 0], [c["M_uw"] * u, c["M_uq"] * u, -c["z_G"] * c["W"], 0], [0, 1, 0, 0], [1, 0, -u, 0]]
    )
    dd = np.array([c["Z_uu_delta"] * u**2, c["M_uu_delta"] * u**2, 0, 0])
    return np.linalg.solve(mass, cc), np.linalg.solve(mass, dd)


def test_auv_nonlinear_linearisation_matches_coefficient_model(open_slave, coefficients: dict[str, float]) -> None:
    """Central differences of x' (through one very short doStep) about straight and level flight at 2 m/s.

    The net buoyancy (W - B) cos(theta) makes x' nonzero there; the central difference removes it.
    """
    plant = open_slave("AuvNonlinear")
    tau, eps = 1e-6, 1e-6
    names = ["w0", "q0", "theta0", "z0"]

    def derivative(x: np.ndarray, delta: float) -> np.ndarray:
        plant.fmu.reset()
        plant.initialize(dict(zip(names, x)))
        plant.set({"delta_s": delta})
        plant.fmu.doStep(0.0, tau)  # one RK4 step: (x(tau) - x) / tau = f(x) + O(tau)
        return (plant.get(STATES) - x) / tau

    a = np.column_stack([(derivative(eps * e, 0.0) - derivative(-eps * e, 0.0)) / (2 * eps) for e in np.eye(4)])
    b = (derivative(np.zeros(4), eps) - derivative(np.zeros(4), -eps)) / (2 * eps)
    a_expected, b_expected = _coefficient_model(coefficients, 2.0)
    np.testing.assert_allclose(a, a_expected, rtol=0, atol=1e-4)
    np.testing.assert_allclose(b, b_expected, rtol=0, atol=1e-4)
    assert np.linalg.norm(derivative(np.zeros(4), 0.0)) > 0.05  # not an equilibrium: the buoyancy term


# ---------------------------------------------------------------------------- FMU state


def _stimulus(name: str, slave: Slave, k: int) -> None:
    if name != "WaveExosystem":
        slave.set({"delta_s": 0.3 * np.sin(0.1 * k), "F_w": 0.01 * k})


def _steps(name: str, slave: Slave, first: int, count: int, h: float = 0.01) -> np.ndarray:
    outputs = STATES if name != "WaveExosystem" else FORCES + ["xi[1]", "xi[2]"]
    found = []
    for k in range(first, first + count):
        _stimulus(name, slave, k)
        slave.fmu.doStep(k * h, h)
        found.append(slave.get(outputs))
    return np.array(found)


def _parameters(name: str) -> dict[str, float] | None:
    return {"theta0": 0.2} if name != "WaveExosystem" else {"G[1,1]": -0.05}


@pytest.mark.parametrize("name", ["AuvLinear", "AuvNonlinear", "WaveExosystem"])
def test_fmu_state_restores_bit_identically(open_slave, name: str) -> None:
    slave = open_slave(name).initialize(_parameters(name))
    _steps(name, slave, 0, 100)
    state = slave.fmu.getFMUstate()
    first = _steps(name, slave, 100, 100)
    slave.fmu.setFMUstate(state)
    replay = _steps(name, slave, 100, 100)
    assert np.array_equal(first, replay)
    assert not np.array_equal(first[0], first[-1])
    slave.fmu.freeFMUstate(state)


@pytest.mark.parametrize("name", ["AuvLinear", "AuvNonlinear", "WaveExosystem"])
def test_serialized_state_replays_in_a_fresh_instance(open_slave, name: str) -> None:
    slave = open_slave(name, "original").initialize(_parameters(name))
    _steps(name, slave, 0, 100)
    state = slave.fmu.getFMUstate()
    data = slave.fmu.serializeFMUstate(state)
    slave.fmu.freeFMUstate(state)
    first = _steps(name, slave, 100, 100)
    fresh = open_slave(name, "fresh")  # only instantiated: the state brings mode, parameters and time
    restored = fresh.fmu.deSerializeFMUstate(data)
    fresh.fmu.setFMUstate(restored)
    fresh.fmu.freeFMUstate(restored)
    assert np.array_equal(_steps(name, fresh, 100, 100), first)


# ---------------------------------------------------------------------------- variable step size


def _variable_grid(seed: int = 11, stop: float = 10.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    steps = rng.uniform(0.001, 0.05, 600)
    times = np.concatenate([[0.0], np.cumsum(steps)])
    return times[times <= stop]


def test_variable_step_size_auv_linear(open_slave) -> None:
    times = _variable_grid()
    plant = open_slave("AuvLinear").initialize({"theta0": 5.0})
    u = np.array([0.1, 0.0, 0.02, 0.0, -0.05])
    plant.set(dict(zip(["delta_s", *FORCES], u)))
    found = [plant.get(STATES)]
    for k in range(len(times) - 1):
        plant.fmu.doStep(times[k], times[k + 1] - times[k])
        found.append(plant.get(STATES))
    expected = _linear_exact(PAPER_A, _plant_inputs_matrix(PAPER_B), np.array([0, 0, 5.0, 0]), u, np.zeros(5), times)
    assert len(set(np.round(np.diff(times), 12))) > 100
    assert _relative_error(np.array(found), expected, per_time=True) < 1e-9


def test_variable_step_size_wave_exosystem(open_slave) -> None:
    times = _variable_grid(seed=12)
    found = _run_wave(open_slave("WaveExosystem"), CASE_2, PAPER_H, np.array([1.0, 0.0]), times)
    xi = np.array([scipy.linalg.expm(CASE_2 * t) @ [1.0, 0.0] for t in times])
    assert _relative_error(found[:, 4:], xi, per_time=True) < 1e-9


def test_variable_step_size_auv_nonlinear(open_slave, coefficients: dict[str, float]) -> None:
    times = _variable_grid(seed=13, stop=5.0)
    x0 = np.array([0.0, 0.1, 0.1, 0.0])
    plant = open_slave("AuvNonlinear").initialize(dict(zip(["w0", "q0", "theta0", "z0"], x0)))
    plant.set({"delta_s": 0.3})
    found = [plant.get(STATES)]
    for k in range(len(times) - 1):
        plant.fmu.doStep(times[k], times[k + 1] - times[k])
        found.append(plant.get(STATES))
    sol = solve_ivp(
        _nonlinear_rhs(coefficients, 2.0, 0.3, np.zeros(4)), (0.0, times[-1]), x0, method="DOP853", rtol=1e-11, atol=1e-13, t_eval=times
    )
    assert np.max(np.abs(np.array(found) - sol.y.T)) < 1e-6
