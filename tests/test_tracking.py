"""Depth commands, constant disturbances and integral action, against closed forms.

The closed loops here run on the exact linear plant (AuvLinear with the paper's eq. 31, which is
also the design model), so a sampled-data recursion of the same law with the matrix exponential
of the plant is an independent computation of every row: the co-simulation must equal it.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from cosim.control.reference import Prefilter, ReferenceSchedule
from cosim.control.tracking import bias_feedforward, reference_feedforward
from cosim.errors import InputError
from cosim.plant.design_models import paper_model
from cosim.scenario import validate
from cosim.sim.closed_loop import run_scenario
from cosim.sim.prepare import prepare

H_STEP = 0.01
CASE2 = {"G": [[-0.2, 2.3], [-2.1, -0.4]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]}  # a decaying sea


def _document(controller: dict, *, reference: dict | None, disturbance: dict | None = None, stop: float = 40.0) -> dict:
    document = {
        "name": "tracking",
        "time": {"start": 0.0, "stop": stop, "step": H_STEP},
        "plant": {"fmu": "AuvLinear"},
        "controller": {"alpha": 0.5, **controller},
        "output": {"csv": "unused.csv"},
    }
    if reference is not None:
        document["reference"] = reference
    if disturbance is not None:
        document["disturbance"] = disturbance
    return document


def _sampled(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A_d, B_d, E_d of x' = A x + B u + F with u and F held over h."""
    n = A.shape[0]
    M = np.zeros((2 * n + 1, 2 * n + 1))
    M[:n, :n], M[:n, n : n + 1], M[:n, n + 1 :] = A, B, np.eye(n)
    E = scipy.linalg.expm(M * h)
    return E[:n, :n], E[:n, n : n + 1], E[:n, n + 1 :]


def _recursion(prepared, steps: int, z_ref: np.ndarray, z_rate: np.ndarray) -> np.ndarray:
    """The same law and plant, sampled exactly and iterated step by step: the rows [w, q, theta, z]."""
    A, B = paper_model()
    A_d, B_d, E_d = _sampled(A, B, H_STEP)
    spec = prepared.law.spec
    exo, observer = prepared.exosystem, prepared.observer
    x, xi_hat = np.zeros(4), (np.zeros(observer.Phi.shape[0]) if observer is not None else None)
    rows = np.zeros((steps + 1, 4))
    for k in range(steps + 1):
        rows[k] = x
        F = np.zeros(4) if exo is None else exo.H @ scipy.linalg.expm(exo.G * k * H_STEP) @ exo.xi0
        ff = xi_hat if xi_hat is not None and spec.K_ff.size else np.zeros(0)
        u = -spec.K @ x - spec.K_ff @ ff - spec.K_track @ np.array([z_ref[k], z_rate[k]])
        if k == steps:
            break
        x = A_d @ x + B_d.ravel() * u + E_d @ F
        if xi_hat is not None:
            xi_hat = (observer.Phi - observer.L @ observer.H) @ xi_hat + observer.L @ F
    return rows


@pytest.mark.parametrize(
    "controller",
    [
        {"type": "lqr"},
        {"type": "odrc", "observer": {"poles": [-2, -3]}},
        {"type": "regulator", "observer": {"poles": [-2, -3]}},
    ],
    ids=["lqr", "odrc", "regulator"],
)
def test_every_built_in_controller_tracks_a_5_m_step_as_the_closed_form_says(tmp_path, controller):
    disturbance = None if controller["type"] == "lqr" else CASE2
    # 100 s: the decaying sea (rate 0.3 /s) and the observer's error are gone to the last digits.
    document = _document(controller, reference={"z": [[1.0, 5.0]]}, disturbance=disturbance, stop=100.0)
    scenario = validate(document, source="t.yaml", base_dir=tmp_path)
    prepared = prepare(scenario)
    outcome = run_scenario(scenario)
    data = outcome.result.data
    columns = outcome.columns
    z_ref = data[:, columns.index("z_ref")]
    assert np.array_equal(z_ref, np.where(data[:, 0] >= 1.0, 5.0, 0.0))
    expected = _recursion(prepared, len(data) - 1, z_ref, np.zeros(len(data)))
    states = data[:, [columns.index(c) for c in ("w", "q", "theta", "z")]]
    assert np.max(np.abs(states - expected)) <= 1e-9 * 5.0
    assert abs(states[-1, 3] - 5.0) <= 1e-9 and np.max(np.abs(states[-1, :3])) <= 1e-9  # no steady error, at rest


def test_a_ramp_is_tracked_exactly_between_its_corners_and_held_after(tmp_path):
    reference = {"z": [[0.0, 0.0], [10.0, 5.0], [20.0, 5.0]], "interpolation": "linear"}
    scenario = validate(_document({"type": "lqr"}, reference=reference, stop=60.0), source="t.yaml", base_dir=tmp_path)
    outcome = run_scenario(scenario)
    t, z, z_ref = (outcome.result.column(c) for c in ("time", "z", "z_ref"))
    assert np.allclose(z_ref, np.interp(t, [0, 10, 20, 60], [0, 5, 5, 5]), rtol=0, atol=1e-12)
    ramp = (t > 8.0) & (t < 10.0)  # the error of the ramp's start has decayed; the model follows the ramp itself
    assert np.max(np.abs(z[ramp] - z_ref[ramp])) < 1e-3 and abs(z[-1] - 5.0) < 1e-9


def test_the_prefilter_is_the_sampled_second_order_filter(tmp_path):
    reference = {"z": [[0.5, 2.0]], "prefilter": {"omega": 0.5, "zeta": 0.9}}
    scenario = validate(_document({"type": "lqr"}, reference=reference, stop=20.0), source="t.yaml", base_dir=tmp_path)
    outcome = run_scenario(scenario)
    t, z_ref = outcome.result.column("time"), outcome.result.column("z_ref")
    # The closed form of z_f'' = w^2 (2 - z_f) - 2 zeta w z_f' from rest at t = 0.5, sampled at the
    # grid (the filter sees the step from the grid point after it, t = 0.5 exactly here).
    w, zeta = 0.5, 0.9
    wd = w * np.sqrt(1 - zeta**2)
    s = np.clip(t - 0.5, 0.0, None)  # the state at t_k+1 has seen the step held over [t_k, t_k+1]
    closed = 2.0 * (1 - np.exp(-zeta * w * s) * (np.cos(wd * s) + zeta * w / wd * np.sin(wd * s)))
    assert np.max(np.abs(z_ref - np.where(t >= 0.5, closed, 0.0))) <= 1e-12 * 2.0


def test_the_feedforward_equations_hold():
    A, B = paper_model()
    K = np.array([[-6.149321, -8.18931, -19.630701, 4.302381]])
    ref = reference_feedforward(A, B, K)
    S = np.array([[0.0, 1.0], [0.0, 0.0]])
    assert np.allclose(ref.Pi @ S, A @ ref.Pi + B @ ref.Gamma, atol=1e-12) and np.allclose(ref.Pi[3], [1.0, 0.0])
    bias = bias_feedforward(A, B, K)
    E = np.array([[1.0, 0], [0, 1.0], [0, 0], [0, 0]])
    assert np.allclose(A @ bias.Pi + B @ bias.Gamma + E, 0.0, atol=1e-12) and np.allclose(bias.Pi[3], 0.0, atol=1e-15)
    assert np.allclose(ref.K_w, -(ref.Gamma + K @ ref.Pi)) and np.allclose(bias.K_w, -(bias.Gamma + K @ bias.Pi))


def test_the_schedule_is_held_or_interpolated_from_each_time_on():
    schedule = ReferenceSchedule((1.0, 3.0, 4.0), (5.0, 7.0, 6.0), "linear", Prefilter(1.0))
    value, slope = schedule.at([0.0, 1.0, 2.0, 3.0, 3.5, 9.0])
    assert value.tolist() == [0.0, 5.0, 6.0, 7.0, 6.5, 6.0] and slope.tolist() == [0.0, 1.0, 1.0, -1.0, -1.0, 0.0]
    held = ReferenceSchedule((1.0, 3.0), (5.0, 7.0))
    assert held.at([0.5, 2.9, 3.0])[0].tolist() == [0.0, 5.0, 7.0]


@pytest.mark.parametrize(
    ("reference", "message"),
    [
        ({"z": [[2.0, 5.0], [1.0, 6.0]]}, r"reference\.z\[1\]: times must increase, but t = 1\.0 follows t = 2\.0"),
        ({"z": [[50.0, 5.0]]}, r"reference\.z\[0\]: t = 50\.0 is outside the run's time \[0\.0, 40\.0\]"),
        ({"z": [[1.0, float("nan")]]}, r"reference\.z\[0\]\[1\]: expected a finite number"),
        ({"z": [[1.0]]}, r"reference\.z\[0\]"),
        ({"z": [[1.0, 5.0]], "interpolation": "cubic"}, r"reference\.interpolation: expected one of step, linear"),
    ],
)
def test_a_bad_reference_is_refused_naming_the_key(tmp_path, reference, message):
    with pytest.raises(InputError, match=message):
        validate(_document({"type": "lqr"}, reference=reference), source="t.yaml", base_dir=tmp_path)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"plant": {"fmu": "AuvLinear", "map": {"F_w": {"name": "F_w", "offset": 1.0}}}},
            r"plant\.map\.F_w\.offset: an offset is the operating point",
        ),
        (
            {"controller": {"type": "python", "factory": "x.py:make", "integral": {"weight": 1.0}}},
            r"controller\.integral: only used with controller types",
        ),
        (
            {"controller": {"type": "odrc", "anti_windup": True, "observer": "ideal"}},
            r"controller\.anti_windup: .* needs controller\.fin_limit",
        ),
    ],
)
def test_law_options_that_make_no_sense_are_refused(tmp_path, changes, message):
    document = _document({"type": "lqr"}, reference=None, disturbance=CASE2)
    document.update(changes)
    with pytest.raises(InputError, match=message):
        validate(document, source="t.yaml", base_dir=tmp_path)


def test_a_design_with_integral_action_is_not_taken_for_one_without(tmp_path):
    from cosim.sim.prepare import DesignCache

    designs = DesignCache()
    plain = prepare(validate(_document({"type": "lqr"}, reference=None), source="a.yaml", base_dir=tmp_path), designs=designs)
    document = _document({"type": "lqr", "integral": {"weight": 0.5}}, reference=None)
    integral = prepare(validate(document, source="b.yaml", base_dir=tmp_path), designs=designs)
    alone = prepare(validate(document, source="c.yaml", base_dir=tmp_path))
    assert plain.design.K.shape == (1, 4) and integral.design.K.shape == (1, 5)
    assert np.array_equal(integral.design.K, alone.design.K) and integral.law.spec.k_i != 0.0
