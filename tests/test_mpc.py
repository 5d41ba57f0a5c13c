"""The constrained MPC (cosim/control/mpc.py): its QP against independent computations, its
predictions against step-by-step simulation and the AuvNonlinear FMU, its fallback and its
fin-rate limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import linalg, optimize

from cosim.control.mpc import MpcController, MpcSettings, make
from cosim.control.mpc_prediction import NonlinearPrediction, sample_model
from cosim.control.plugins import ControllerContext
from cosim.control.qp import kkt_residual
from cosim.errors import SynthesisError
from cosim.plant.design_models import remus_model
from cosim.plant.remus_dynamics import RemusDynamics

H_STEP = 0.01
A_REMUS, B_REMUS = remus_model(u=1.54)


def _sea(n: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Two wave components on the heave and pitch channels."""
    omegas = [0.8, 1.3][: n // 2]
    G = linalg.block_diag(*[np.array([[0.0, 1.0], [-w * w, 0.0]]) for w in omegas])
    H = np.zeros((4, n))
    H[0, 0::2] = 0.05
    H[1, 0::2] = -0.02
    return G, H


def _controller(**settings: object) -> MpcController:
    G, H = _sea()
    limit = settings.pop("fin_limit", 0.2374)
    return MpcController(
        A_REMUS, B_REMUS, G, H, h=H_STEP, Q=np.eye(4), R=np.eye(1), fin_limit=limit, alpha=0.1, settings=MpcSettings(**settings)
    )


def _first_qp(controller: MpcController, x: np.ndarray, xi: np.ndarray, ref: float = 0.0):
    z0 = np.append(x, 0.0)
    prediction = controller.linear.predict(z0, xi)
    return controller.problem(prediction, ref, xi, 0.0)


# --- the sampled model ------------------------------------------------------------------------


@pytest.mark.parametrize("ramp", [False, True])
def test_sampled_model_is_the_step_by_step_simulation(ramp: bool) -> None:
    # Independent: integrate the plant over each communication step with the fin and the wave
    # force held (the master's sample and hold), by the matrix exponential of the step.
    G, H = _sea()
    model = sample_model(A_REMUS, B_REMUS, G, H, h=H_STEP, Ts=0.2, ramp=ramp)
    rng = np.random.default_rng(3)
    x, xi, previous, move = rng.normal(size=4) * 0.1, rng.normal(size=2), 0.05, -0.1
    step = linalg.expm(np.block([[A_REMUS, np.eye(4)], [np.zeros((4, 8))]]) * H_STEP)
    state = x.copy()
    for i in range(model.steps):
        fraction = (i + 1) / model.steps if ramp else 1.0
        fin = previous + fraction * (move - previous)
        forcing = B_REMUS[:, 0] * fin + H @ linalg.expm(G * i * H_STEP) @ xi
        state = step[:4, :4] @ state + step[:4, 4:] @ forcing
    predicted = model.A @ np.append(x, previous) + model.B * move + model.E @ xi
    np.testing.assert_allclose(predicted[:4], state, rtol=0, atol=1e-13)
    assert predicted[4] == move
    np.testing.assert_allclose(model.Phi, linalg.expm(G * 0.2), rtol=1e-13, atol=1e-14)


def test_sample_time_not_a_multiple_of_h_is_refused() -> None:
    with pytest.raises(SynthesisError, match=r"sample_time must be a whole multiple of the communication step h = 0.01 s; found 0.125 s"):
        _controller(sample_time=0.125)


# --- the QP against independent computations ---------------------------------------------------


def test_unconstrained_mpc_is_the_discrete_lqr() -> None:
    # Without constraints and waves the MPC's first move is the infinite-horizon discrete LQR law
    # of the rho-weighted cost, here from python-control's dlqr on the scaled system.
    import control  # python-control, a test dependency

    controller = _controller(fin_limit=None)
    model, Ts = controller.model, controller.model.Ts
    s = np.sqrt(np.exp(2 * 0.1 * Ts))
    Qz = np.diag([Ts] * 4 + [0.0])
    K, _, _ = control.dlqr(s * model.A, s * model.B[:, None], Qz, np.array([[Ts]]))
    x = np.array([0.1, -0.05, 0.02, 0.5])
    problem = _first_qp(controller, x, np.zeros(2))
    U = np.linalg.solve(problem.H, -problem.g)
    assert U[0] == pytest.approx(float(-K[0] @ np.append(x, 0.0)), rel=1e-8)


def test_unconstrained_mpc_with_waves_is_the_lq_feedforward_law() -> None:
    # With waves (alpha = 0), the first move equals the infinite-horizon LQ law with feedforward,
    # found independently by the backward Riccati recursion of the joint system (x, u_prev, xi)
    # over a long horizon (no terminal cost): u = -K_joint [z; xi].
    G, H = _sea()
    controller = MpcController(
        A_REMUS, B_REMUS, G, H, h=H_STEP, Q=np.eye(4), R=np.eye(1), fin_limit=None, alpha=0.0, settings=MpcSettings(horizon=20)
    )
    model, Ts = controller.model, controller.model.Ts
    F = np.block([[model.A, model.E], [np.zeros((2, 5)), model.Phi]])
    Bj = np.concatenate([model.B, np.zeros(2)])[:, None]
    Qj = np.diag([Ts] * 4 + [0.0] * 3)
    P = np.zeros((7, 7))
    for _ in range(4000):
        gain = np.linalg.solve(Ts + Bj.T @ P @ Bj, Bj.T @ P @ F)
        P = Qj + F.T @ P @ (F - Bj @ gain)
    x, xi = np.array([0.05, 0.0, -0.03, 0.2]), np.array([1.0, -0.4])
    problem = _first_qp(controller, x, xi)
    U = np.linalg.solve(problem.H, -problem.g)
    expected = float(-gain[0] @ np.concatenate([x, [0.0], xi]))
    assert U[0] == pytest.approx(expected, rel=1e-7)
    assert controller.terminal.residuals["stein"] < 1e-10


def test_constrained_qp_matches_a_second_solver_and_its_kkt_conditions() -> None:
    controller = _controller(fin_rate_limit=0.5)
    x, xi = np.array([0.3, 0.1, -0.2, 2.0]), np.array([3.0, 1.0])
    problem = _first_qp(controller, x, xi)
    from cosim.control.qp import solve_qp

    solution = solve_qp(problem)
    assert solution.solved
    U = solution.x
    assert np.sum(np.isclose(np.abs(U), 0.2374, atol=1e-12)) >= 3  # the fin limit is active
    rate = np.diff(np.concatenate([[0.0], U]))
    assert np.max(np.abs(rate)) <= 0.5 * 0.2 + 1e-12
    assert np.any(np.isclose(np.abs(rate), 0.1, atol=1e-12))  # and the rate limit too
    assert kkt_residual(problem, U, solution.lam) < 1e-9
    # A second solver, scipy's trust-region method with the same constraints.
    constraints = [optimize.LinearConstraint(problem.A, problem.A_lower, problem.A_upper)]
    other = optimize.minimize(
        lambda u: 0.5 * u @ problem.H @ u + problem.g @ u,
        np.zeros_like(U),
        jac=lambda u: problem.H @ u + problem.g,
        hess=lambda u: problem.H,
        bounds=optimize.Bounds(problem.lower, problem.upper),
        constraints=constraints,
        method="trust-constr",
        options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 5000},
    )
    cost = 0.5 * U @ problem.H @ U + problem.g @ U
    assert cost <= other.fun + 1e-9 * abs(other.fun)
    np.testing.assert_allclose(U, other.x, atol=1e-5)


def test_kkt_residual_sees_a_wrong_answer() -> None:
    controller = _controller()
    problem = _first_qp(controller, np.array([0.3, 0.1, -0.2, 2.0]), np.array([3.0, 1.0]))
    from cosim.control.qp import solve_qp

    solution = solve_qp(problem)
    wrong = solution.x.copy()
    wrong[-1] = 0.5 * wrong[-1] + 0.01
    assert kkt_residual(problem, wrong, solution.lam) > 1e-4


# --- fallback and deadline ---------------------------------------------------------------------


def test_failed_solve_falls_back_to_the_clipped_lqr_and_is_counted() -> None:
    # An iteration limit of 1 leaves DAQP short of the solution when several constraints become
    # active: the solve fails (exit flag -4) and the move comes from the fallback.
    controller = _controller(iteration_limit=1, warm_start=False)
    x = np.array([0.3, 0.1, -0.2, 2.0])
    move = controller.step(0.0, x, np.zeros(4), 0.0)
    assert controller.failures == 1 and controller.fallbacks == 1
    report = dict(zip(controller.signals, controller.report()))
    assert report["fallback"] == 1.0 and report["sample"] == 1.0
    expected = float(np.clip(-controller.terminal.K @ np.append(x, 0.0), -0.2374, 0.2374))
    assert move == expected
    # The same problem with the default limit is solved.
    solved = _controller(warm_start=False)
    solved.step(0.0, x, np.zeros(4), 0.0)
    assert solved.failures == 0 and solved.fallbacks == 0


def test_late_solve_keeps_the_previous_plan() -> None:
    controller = _controller()
    x = np.array([0.3, 0.1, -0.2, 2.0])
    controller.step(0.0, x, np.zeros(4), 0.0)  # solved in time: the plan
    plan = controller._plan.copy()
    controller.settings = dataclasses.replace(controller.settings, deadline=1e-12)  # every solve from now on is late
    for k in range(1, controller.model.steps + 1):
        move = controller.step(k * H_STEP, x, np.zeros(4), 0.0)
    assert controller.late == 1 and controller.failures == 0 and controller.fallbacks == 1
    assert move == plan[0]


# --- the rate limit in a closed loop -----------------------------------------------------------


def test_fin_rate_limit_respected_at_every_step() -> None:
    G, H = _sea()
    rate = 0.3
    controller = _controller(fin_rate_limit=rate)
    step = linalg.expm(np.block([[A_REMUS, B_REMUS, np.eye(4)], [np.zeros((5, 9))]]) * H_STEP)
    # Half a metre off (the open-loop unstable vehicle with a 0.2374 rad fin cannot come back
    # from much farther, with or without a rate limit).
    x, xi = np.array([0.0, 0.0, 0.0, 0.5]), np.array([2.0, 0.0])
    Phi_h = linalg.expm(G * H_STEP)
    fins = []
    for k in range(600):
        F = H @ xi
        fin = controller.step(k * H_STEP, x, F, 0.0)
        fins.append(fin)
        x = step[:4, :4] @ x + step[:4, 4] * fin + step[:4, 5:] @ F
        xi = Phi_h @ xi
    fins = np.array(fins)
    change = np.abs(np.diff(np.concatenate([[0.0], fins])))
    assert np.max(change) <= rate * H_STEP * (1 + 1e-9)
    assert np.max(change) > 0.99 * rate * H_STEP  # the limit is reached, so it was needed
    assert np.max(np.abs(fins)) <= 0.2374
    assert controller.fallbacks == 0
    assert abs(x[3]) < 0.2  # and the depth is brought back


# --- the nonlinear model and prediction --------------------------------------------------------


def test_remus_dynamics_is_the_auv_nonlinear_fmu(auv_nonlinear_fmu) -> None:
    from fmpy import simulate_fmu

    t = np.arange(0.0, 5.0 + 1e-9, 0.01)
    signals = np.zeros(
        len(t), dtype=[("time", float), ("delta_s", float), ("F_w", float), ("F_q", float), ("F_theta", float), ("F_z", float)]
    )
    signals["time"] = t
    signals["delta_s"] = 0.3 * np.sin(1.3 * t)  # beyond the 0.2374 limit at times: saturation
    signals["F_w"] = 0.2 * np.cos(0.7 * t)
    signals["F_q"] = 0.1
    signals["F_z"] = 0.01 * t
    start = {"u": 1.54, "q0": 0.2, "theta0": 0.1, "w0": -0.1}
    result = simulate_fmu(
        str(auv_nonlinear_fmu), start_values=start, input=signals, output_interval=0.01, stop_time=5.0, output=["w", "q", "theta", "z"]
    )
    model = RemusDynamics.from_coefficients(u=1.54)
    x = np.array([-0.1, 0.2, 0.1, 0.0])
    states = [x]
    for k in range(len(t) - 1):
        F = np.array([signals["F_w"][k], signals["F_q"][k], 0.0, signals["F_z"][k]])
        for _ in range(10):  # the FMU's internal step, max_internal_step = 0.001 s
            x = model.rk4(x, signals["delta_s"][k], (F, F, F), 0.001)
        states.append(x)
    fmu = np.column_stack([result[name] for name in ("w", "q", "theta", "z")])
    np.testing.assert_allclose(np.array(states)[: len(fmu)], fmu, rtol=0, atol=1e-12)
    assert np.max(np.abs(fmu[:, 1])) > 0.1  # the quadratic drag and the saturation were exercised


def test_jacobians_and_rk4_sensitivities_match_finite_differences() -> None:
    model = RemusDynamics.from_coefficients(u=1.54)
    rng = np.random.default_rng(5)
    x, fin = rng.normal(size=(3, 4)) * 0.3, np.array([0.1, -0.05, 0.2])
    F = (np.zeros((3, 4)),) * 3
    J, b = model.jacobians(x)
    end, dx, du = model.rk4_sensitivities(x, fin, F, 0.1)
    np.testing.assert_array_equal(end, model.rk4(x, fin, F, 0.1))
    eps = 1e-7
    for i in range(4):
        e = np.zeros(4)
        e[i] = eps
        central = (model.derivatives(x + e, fin) - model.derivatives(x - e, fin)) / (2 * eps)
        np.testing.assert_allclose(J[..., :, i], central, atol=1e-6)
        central = (model.rk4(x + e, fin, F, 0.1) - model.rk4(x - e, fin, F, 0.1)) / (2 * eps)
        np.testing.assert_allclose(dx[..., :, i], central, atol=1e-6)
    central = (model.derivatives(x, fin + eps) - model.derivatives(x, fin - eps)) / (2 * eps)
    np.testing.assert_allclose(np.broadcast_to(b, central.shape), central, atol=1e-6)
    central = (model.rk4(x, fin + eps, F, 0.1) - model.rk4(x, fin - eps, F, 0.1)) / (2 * eps)
    np.testing.assert_allclose(du, central, atol=1e-6)


def test_nonlinear_prediction_is_exact_on_its_own_trajectory() -> None:
    # Linearised at the nonlinear rollout of U, the prediction reproduces that rollout at U, and
    # its sensitivity S is the rollout's derivative (central differences).
    G, H = _sea()
    model = sample_model(A_REMUS, B_REMUS, G, H, h=H_STEP, Ts=0.2, ramp=True)
    dynamics = RemusDynamics.from_coefficients(u=1.54)
    prediction = NonlinearPrediction(dynamics, model, G, H, horizon=8, substeps=2)
    xi0 = np.array([1.0, 0.5])
    xi = np.stack([np.linalg.matrix_power(model.Phi, j) @ xi0 for j in range(8)])

    def rollout(z0: np.ndarray, U: np.ndarray) -> np.ndarray:
        zbar, z = [z0], z0
        for j in range(8):
            f, _, _, _ = prediction.linearise(z[None, :], U[j : j + 1], xi[j : j + 1])
            z = f[0]
            zbar.append(z)
        return np.array(zbar)

    z0 = np.array([0.1, 0.2, -0.05, 0.3, 0.02])
    U = np.linspace(-0.2, 0.2, 8)
    Z = rollout(z0, U)
    condensed = prediction.predict(Z[:-1], U, xi)
    np.testing.assert_allclose(condensed.c + condensed.S @ U, Z[1:], atol=1e-13)
    eps = 1e-6
    for i in (0, 3, 7):
        e = np.zeros(8)
        e[i] = eps
        central = (rollout(z0, U + e)[1:] - rollout(z0, U - e)[1:]) / (2 * eps)
        np.testing.assert_allclose(condensed.S[:, :, i], central, atol=1e-7)


# --- the factory -------------------------------------------------------------------------------


def _context(**overrides: object) -> ControllerContext:
    G, H = _sea()
    values = {"h": H_STEP, "start": 0.0, "stop": 10.0, "A": A_REMUS, "B": B_REMUS, "G": G, "H": H, "xi0": np.zeros(2), "fin_limit": 0.2374}
    values.update(overrides)
    return ControllerContext(**values)  # type: ignore[arg-type]


def test_factory_defaults_and_refusals() -> None:
    controller = make(_context())
    assert (controller.settings.horizon, controller.settings.sample_time, controller.settings.prediction) == (25, 0.2, "linear")
    assert controller.alpha == 0.0  # no alpha in the context
    with pytest.raises(SynthesisError, match=r"mpc: unknown parameter\(s\) horizn; expected some of"):
        make(_context(), horizn=10)
    with pytest.raises(SynthesisError, match=r"mpc: prediction: expected linear or nonlinear, found 'quadratic'"):
        make(_context(), prediction="quadratic")
    with pytest.raises(SynthesisError, match=r"mpc: fin_rate_limit: expected a number > 0 \(or null\), found -1"):
        make(_context(), fin_rate_limit=-1)


def test_without_waves_the_mpc_regulates_from_its_state() -> None:
    controller = make(_context(G=None, H=None, xi0=None), horizon=10)
    assert controller.observer is None
    fin = controller.step(0.0, np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(4), 0.0)
    assert fin != 0.0 and abs(fin) <= 0.2374
