"""The co-simulated closed loop against independent monolithic computations."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.linalg import expm

from cosim.scenario import validate
from cosim.sim.closed_loop import prepare, run_prepared

PAPER_A = np.array([[-1.040, 0.865, -0.020, 0], [6.000, -0.681, 0.708, 0], [0, 1, 0, 0], [1, 0, -2, 0]])
PAPER_B = np.array([[-0.072], [-0.722], [0], [0]])
PAPER_H = np.array([[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]])
CASES = {"case1": [[0, 1], [-1, 0]], "case2": [[-0.2, 2.3], [-2.1, -0.4]]}


def paper_scenario(case: str, kind: str, observer=None, *, stop: float = 30.0, step: float = 0.01) -> dict:
    controller = {
        "type": kind,
        "design_model": {"A": PAPER_A.tolist(), "B": PAPER_B.tolist()},
        "Q": np.eye(4).tolist(),
        "R": [[1.0]],
        "alpha": 0.5,
    }
    if observer is not None:
        controller["observer"] = observer
    return {
        "name": f"{case}-{kind}",
        "time": {"start": 0.0, "stop": stop, "step": step},
        "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 5.0}},
        "disturbance": {"G": CASES[case], "H": PAPER_H.tolist(), "xi0": [1.0, 0.0]},
        "controller": controller,
    }


def run(data: dict, tmp_path: Path):
    scenario = validate(copy.deepcopy(data), source="test.yaml", base_dir=tmp_path)
    prepared = prepare(scenario)
    outcome = run_prepared(prepared)
    assert outcome.result.status == "complete", outcome.result.reason
    # The columns name the data's columns, time first: the API a user indexes by.
    assert outcome.columns[0] == "time" and len(outcome.columns) == outcome.result.data.shape[1]
    frame = {name: outcome.result.data[:, i] for i, name in enumerate(outcome.columns)}
    assert np.array_equal(outcome.to_frame().to_numpy(), outcome.result.data)
    return prepared, frame


def monolithic(A, B, H, G, xi0, x0, K, K_xi, *, h, steps, observer=None, feedforward="observer"):
    """The same sampled-data loop by matrix exponentials, with no FMU and no master.

    Plant x' = A x + B u + F with u_k and F_k = H xi_k held over [t_k, t_k + h] (zero-order
    hold, the coupling the master implements): z = [x; u; F], z' = [[A, B, I], [0, 0, 0]] z.
    Exosystem xi_k+1 = expm(G h) xi_k; observer xi_hat_k+1 = Phi_e xi_hat_k + L F_k.
    """
    n, nxi = A.shape[0], G.shape[0]
    M = np.zeros((n + 1 + n, n + 1 + n))
    M[:n, :n], M[:n, n : n + 1], M[:n, n + 1 :] = A, B, np.eye(n)
    plant_step = expm(M * h)[:n]
    wave_step = expm(G * h)
    x, xi, xi_hat = np.array(x0, float), np.array(xi0, float), np.zeros(nxi)
    rows = []
    for _ in range(steps + 1):
        if feedforward == "none":
            u = -K @ x
        else:
            u = -K @ x - K_xi @ (xi if feedforward == "ideal" else xi_hat)
        F = H @ xi
        rows.append(np.concatenate([x, u, F, xi, xi_hat]))
        x = plant_step @ np.concatenate([x, u, F])
        if observer is not None:
            xi_hat = observer.Phi_e @ xi_hat + observer.L @ F
        xi = wave_step @ xi
    return np.array(rows)


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("kind, observer", [("lqr", None), ("odrc", {"poles": [-2, -3]}), ("odrc", "ideal")])
def test_cosimulation_equals_monolithic_sampled_data(case, kind, observer, tmp_path):
    prepared, frame = run(paper_scenario(case, kind, observer), tmp_path)
    design = prepared.design
    feedforward = "none" if kind == "lqr" else ("ideal" if observer == "ideal" else "observer")
    expected = monolithic(
        PAPER_A,
        PAPER_B,
        PAPER_H,
        np.array(CASES[case], float),
        [1, 0],
        [0, 0, 5, 0],
        design.K,
        design.K_xi,
        h=0.01,
        steps=3000,
        observer=prepared.observer,
        feedforward=feedforward,
    )
    names = ["w", "q", "theta", "z", "delta_s", "F_w", "F_q", "F_theta", "F_z", "xi[1]", "xi[2]"]
    if feedforward == "observer":
        names += ["xi_hat[1]", "xi_hat[2]"]
    for i, name in enumerate(names):
        scale = max(1.0, np.abs(expected[:, i]).max())
        error = np.abs(frame[name] - expected[:, i]).max() / scale
        assert error < 1e-8, f"{name}: relative deviation {error:.3g}"
    assert np.allclose(frame["time"], 0.01 * np.arange(3001), rtol=0, atol=1e-12)


def continuous_closed_loop(A, B, H, G, K, K_xi, x0, xi0, t):
    """x' = (A - B K) x + (H - B K_xi) xi, xi' = G xi: the continuous-time ideal ODRC loop."""
    n, nxi = A.shape[0], G.shape[0]
    M = np.zeros((n + nxi, n + nxi))
    M[:n, :n], M[:n, n:], M[n:, n:] = A - B @ K, H - B @ K_xi, G
    z0 = np.concatenate([x0, xi0])
    return np.array([(expm(M * s) @ z0)[:n] for s in t])


def test_sampled_loop_converges_to_continuous_at_first_order(tmp_path):
    errors = []
    for h in (0.02, 0.01, 0.005):
        prepared, frame = run(paper_scenario("case1", "odrc", "ideal", stop=10.0, step=h), tmp_path)
        t = frame["time"][:: int(round(0.1 / h))]
        exact = continuous_closed_loop(
            PAPER_A, PAPER_B, PAPER_H, np.array(CASES["case1"], float), prepared.design.K, prepared.design.K_xi, [0, 0, 5, 0], [1, 0], t
        )
        states = np.column_stack([frame[s][:: int(round(0.1 / h))] for s in ("w", "q", "theta", "z")])
        errors.append(np.abs(states - exact).max())
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.8 < r < 2.2 for r in ratios), f"errors {errors}, ratios {ratios}"


def test_observer_error_decays_at_the_placed_poles(tmp_path):
    poles = [-2.0, -3.0]
    prepared, frame = run(paper_scenario("case1", "odrc", {"poles": poles}, stop=5.0), tmp_path)
    h = 0.01
    error = np.column_stack([frame["xi[1]"] - frame["xi_hat[1]"], frame["xi[2]"] - frame["xi_hat[2]"]])
    # eig(Phi_e) are exp(p h) by design; check the recorded error obeys e_k = Phi_e^k e_0 ...
    Phi_e = prepared.observer.Phi_e
    assert np.allclose(sorted(np.linalg.eigvals(Phi_e).real), sorted(np.exp(np.array(poles) * h)), rtol=1e-10)
    predicted = np.array([np.linalg.matrix_power(Phi_e, k) @ error[0] for k in range(len(error))])
    assert np.abs(error - predicted).max() < 1e-9
    # ... so in the eigenvector coordinates of Phi_e each component decays like exp(p_i t).
    eigenvalues, vectors = np.linalg.eig(Phi_e)
    modal = np.linalg.solve(vectors, error.T).T
    t = frame["time"]
    rates = sorted(np.polyfit(t, np.log(np.abs(modal[:, i])), 1)[0] for i in range(2))
    assert rates == pytest.approx(sorted(poles), abs=1e-6)


def test_regulator_removes_steady_depth_error_where_lqr_does_not(tmp_path):
    _, regulated = run(paper_scenario("case1", "regulator", "ideal", stop=40.0, step=0.001), tmp_path)
    _, lqr = run(paper_scenario("case1", "lqr", None, stop=40.0, step=0.001), tmp_path)
    late = regulated["time"] >= 30.0
    regulated_error = np.abs(regulated["z"][late]).max()
    lqr_error = np.abs(lqr["z"][late]).max()
    assert lqr_error > 0.1
    # Exact regulation holds for the continuous law; zero-order hold leaves an O(h) residual.
    assert regulated_error < 1e-2 * lqr_error


def test_gauss_seidel_option_runs_and_agrees_to_first_order(tmp_path):
    data = paper_scenario("case1", "odrc", "ideal", stop=10.0)
    _, jacobi = run(data, tmp_path)
    data["master"] = {"algorithm": "gauss-seidel"}
    _, seidel = run(data, tmp_path)
    difference = np.abs(jacobi["z"] - seidel["z"]).max()
    # The plant sees F at t_k+1 instead of t_k: different, but only by O(h).
    assert 1e-6 < difference < 0.05


def test_scenario_files_of_the_paper_validate(tmp_path):
    root = Path(__file__).resolve().parent.parent / "scenarios" / "paper"
    files = sorted(root.glob("paper-case*.yaml"))
    assert len(files) >= 6
    for file in files:
        data = yaml.safe_load(file.read_text())
        scenario = validate(data, source=str(file), base_dir=file.parent)
        assert prepare(scenario).plant.path.is_file()
