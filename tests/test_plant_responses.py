"""The models of an input's path (cosim.plant.responses) against responses integrated independently.

The responses are integrated here with scipy's Runge-Kutta solver (``solve_ivp``, split at the
delay's and the ramp's kinks), not with the matrix exponentials the module uses; the module
must find back the lag, delay or rate and the input column it was given.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from cosim.plant.design_models import paper_model, remus_model
from cosim.plant.responses import classify_input, grid_integrals, linear_range, predicted_range, prediction_error, state_errors

H, STEPS = 0.01, 100
TIMES = H * np.arange(STEPS + 1)
AMPLITUDES = (1e-4, 1e-2)


def integrate(rhs, *, z0: np.ndarray | None = None, extra: int = 0) -> np.ndarray:
    """z at TIMES of z' = rhs(t, z), z(0) = z0 (zeros)."""
    return piecewise(rhs, rhs, TIMES[-1], z0=z0, extra=extra)


def piecewise(before, after, kink: float, *, z0: np.ndarray | None = None, extra: int = 0) -> np.ndarray:
    """z at TIMES of z' = before(t, z) until ``kink``, then after(t, z): two integrations, so that
    the solver never steps across the kink."""
    z = np.zeros(4 + extra) if z0 is None else np.asarray(z0, dtype=float)
    kink = min(kink, TIMES[-1])
    options = {"rtol": 1e-12, "atol": 1e-14, "method": "DOP853"}
    early = TIMES[kink >= TIMES]
    first = solve_ivp(before, (0.0, kink), z, t_eval=np.unique(np.r_[early, kink]), **options) if kink > 0 else None
    rows = [z[None, :]] if first is None else [first.y.T[: len(early)]]
    late = TIMES[kink < TIMES]
    if late.size:
        start = z if first is None else first.y[:, -1]
        rows.append(solve_ivp(after, (kink, TIMES[-1]), start, t_eval=late, **options).y.T)
    return np.vstack(rows)


def lag_response(A: np.ndarray, b: np.ndarray, T: float) -> np.ndarray:
    r = integrate(lambda t, z: np.r_[A @ z[:4] + b * z[4], (1.0 - z[4]) / T], extra=1)[:, :4]
    return np.stack([r] * len(AMPLITUDES))


def delay_response(A: np.ndarray, b: np.ndarray, L: float) -> np.ndarray:
    r = piecewise(lambda t, z: A @ z, lambda t, z: A @ z + b, L)
    return np.stack([r] * len(AMPLITUDES))


def rate_response(A: np.ndarray, b: np.ndarray, R: float) -> np.ndarray:
    # Per unit input the fin rises as t / ramp until it reaches the command, ramp = a / R.
    return np.stack([piecewise(lambda t, z, r=a / R: A @ z + b * t / r, lambda t, z: A @ z + b, a / R) for a in AMPLITUDES])


def classify(A: np.ndarray, b: np.ndarray, responses: np.ndarray, probe=None):
    probe_B = np.zeros(4) if probe is None else probe
    return classify_input("delta_s", A=A, h=H, responses=responses, amplitudes=AMPLITUDES, probe_B=probe_B, probe_B_2tau=probe_B * 4)


MODELS = {"paper": paper_model(), "remus": remus_model(u=1.54)}


@pytest.mark.parametrize("T", [0.05, 0.1, 0.3])
@pytest.mark.parametrize("model", list(MODELS))
def test_a_lag_is_found_with_its_time_constant_and_column(model: str, T: float) -> None:
    A, B = MODELS[model]
    found = classify(A, B[:, 0], lag_response(A, B[:, 0], T))
    assert found.kind == "lag" and not found.predicts
    assert found.parameter == pytest.approx(T, rel=1e-5)
    np.testing.assert_allclose(found.B, B[:, 0], rtol=0, atol=1e-6 * np.abs(B).max())
    # Without the lag no B predicts the response within 1 %.
    direct = found.fit("direct")
    assert direct is not None and direct.error > 0.02


@pytest.mark.parametrize("L", [0.033, 0.1, 0.25])
def test_a_delay_is_found(L: float) -> None:
    A, B = MODELS["remus"]
    found = classify(A, B[:, 0], delay_response(A, B[:, 0], L))
    assert found.kind == "delay" and not found.predicts
    assert found.parameter == pytest.approx(L, rel=1e-5)
    np.testing.assert_allclose(found.B, B[:, 0], rtol=0, atol=1e-6 * np.abs(B).max())


@pytest.mark.parametrize("R", [0.05, 0.1, 0.5])
def test_a_rate_limit_is_found_from_two_amplitudes(R: float) -> None:
    A, B = MODELS["paper"]
    responses = rate_response(A, B[:, 0], R)
    assert prediction_error(responses[1], responses[0]) > 0.01  # the two amplitudes differ: not linear
    found = classify(A, B[:, 0], responses)
    assert found.kind == "rate limit"
    assert found.parameter == pytest.approx(R, rel=1e-4)
    np.testing.assert_allclose(found.B, B[:, 0], rtol=0, atol=1e-5 * np.abs(B).max())


def test_a_direct_input_is_none_at_once_when_the_probe_steps_agree() -> None:
    A, B = MODELS["remus"]
    responses = np.stack([integrate(lambda t, z: A @ z + B[:, 0])] * 2)
    found = classify_input(
        "delta_s", A=A, h=H, responses=responses, amplitudes=AMPLITUDES, probe_B=B[:, 0], probe_B_2tau=B[:, 0] * (1 + 1e-9)
    )
    assert found.kind == "none" and found.predicts and found.fits == ()
    assert found.probe_error < 1e-9
    # A wrong probe B (a fast lag hides from the probe steps): the fits run, and the direct one wins.
    found = classify(A, B[:, 0], responses, probe=B[:, 0] * 1e-3)
    assert found.kind == "none" and found.predicts
    np.testing.assert_allclose(found.B, B[:, 0], rtol=0, atol=1e-9)


def test_a_fast_lag_is_named_and_predicted_with_the_best_column() -> None:
    """A 5 ms lag: x' = A x + B u predicts the response within 1 %, with the least-squares B (the
    lag's own B misses by 2 % at the start, where the lag delays the response)."""
    A, B = MODELS["remus"]
    responses = lag_response(A, B[:, 0], 0.005)
    found = classify(A, B[:, 0], responses)
    assert found.predicts and found.kind == "lag" and found.parameter == pytest.approx(0.005, rel=1e-5)
    lag, direct = found.fit("lag"), found.fit("direct")
    assert lag is not None and direct is not None
    np.testing.assert_allclose(lag.B, B[:, 0], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(found.B, direct.B)
    Gamma = grid_integrals(A, h=H, steps=STEPS).Gamma
    assert prediction_error(responses, np.broadcast_to(Gamma, responses.shape + (4,)) @ found.B) < 0.01
    assert prediction_error(responses, np.broadcast_to(Gamma, responses.shape + (4,)) @ B[:, 0]) > 0.01


def test_an_input_the_models_do_not_explain() -> None:
    """A lag followed by a delay: no single model of the path fits."""
    A, B = MODELS["paper"]
    T, L = 0.1, 0.1
    b = B[:, 0]
    r = piecewise(lambda t, z: np.r_[A @ z[:4], 0.0], lambda t, z: np.r_[A @ z[:4] + b * z[4], (1.0 - z[4]) / T], L, extra=1)[:, :4]
    responses = np.stack([r] * 2)
    found = classify(A, B[:, 0], responses)
    assert found.kind == "unexplained" and not found.predicts
    assert min(f.error for f in found.fits) > 0.01
    assert "explained by no model of the input path" in found.describe()


def test_the_free_response_of_a_linear_plant_follows_the_affine_model_everywhere() -> None:
    A, _ = MODELS["remus"]
    x, f = np.array([0.1, 0.0, 0.05, 10.0]), np.array([0.2, -0.1, 0.0, 0.3])
    # x(t) = x* + Gamma(t) f for x' = f + A (x - x*), integrated independently.
    free = x + integrate(lambda t, z: f + A @ z)
    g = grid_integrals(A, h=H, steps=STEPS)
    assert linear_range(free, x=x, f=f, integrals=g, tolerance=1e-2) == STEPS
    # A quadratic term (drag 5 w|w|) makes the plant leave its linearisation as it drifts.
    nonlinear = x + integrate(lambda t, z: f + A @ z - np.r_[5.0 * z[0] * abs(z[0]), 0.0, 0.0, 0.0])
    cut = linear_range(nonlinear, x=x, f=f, integrals=g, tolerance=1e-2)
    assert 0 < cut < STEPS
    deviation = np.abs(nonlinear - free)
    drift = np.abs(nonlinear - x)
    assert np.all(deviation[: cut + 1, 0] <= 1e-2 / 4 * np.maximum.accumulate(drift[: cut + 1, 0]) + 1e-8)
    assert deviation[cut + 1, 0] > 1e-2 / 4 * drift[: cut + 2, 0].max()


def test_state_responses_against_the_matrix_exponential() -> None:
    A, _ = MODELS["paper"]
    g = grid_integrals(A, h=H, steps=STEPS)
    exact = np.stack([integrate(lambda t, z: A @ z, z0=np.eye(4)[j]) for j in range(4)])
    np.testing.assert_allclose(g.E[:, :, 0], exact[0], rtol=0, atol=1e-10 * np.abs(exact).max())
    assert state_errors(exact, g).max() < 1e-9
    assert predicted_range(exact, g, limit=1e-3) == STEPS
    # A hidden state: theta also feeds a slow state that feeds back on q.
    hidden = np.zeros((5, 5))
    hidden[:4, :4], hidden[4, 2], hidden[1, 4], hidden[4, 4] = A, 1.0, -0.5, -0.5
    with_hidden = np.stack([integrate(lambda t, z: hidden @ z, z0=np.r_[np.eye(4)[j], 0.0])[:, :4] for j in range(4)])
    errors = state_errors(with_hidden, g)
    assert errors[2] > 0.01 and predicted_range(with_hidden, g, limit=1e-2) < STEPS


def test_the_grid_integrals_are_those_of_the_block_exponential() -> None:
    A, _ = MODELS["remus"]
    g = grid_integrals(A, h=H, steps=STEPS)
    n = 4
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n], M[:n, n : 2 * n], M[n : 2 * n, 2 * n :] = A, np.eye(n), np.eye(n)
    for k in (1, 37, 100):
        E = expm(M * k * H)
        np.testing.assert_allclose(g.E[k], E[:n, :n], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(g.Gamma[k], E[:n, n : 2 * n], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(g.Gamma2[k], E[:n, 2 * n :], rtol=1e-12, atol=1e-14)


def test_a_plant_nonlinear_at_the_larger_steps_is_linear_at_the_smaller() -> None:
    """Quadratic pitch damping (AuvNonlinear's kink at q = 0): the 0.01 steps stray from the
    linear model, and no rate limit explains it; at 1e-4 the model predicts the response."""
    A, B = MODELS["remus"]
    b = B[:, 0]

    def response(a: float) -> np.ndarray:
        # Per unit input; the drag acts on the state a * r, so relatively it grows with a.
        return integrate(lambda t, r: A @ r + b - np.r_[0.0, 40.0 * a * r[1] * abs(r[1]), 0.0, 0.0])

    responses = np.stack([response(a) for a in AMPLITUDES])
    found = classify_input("delta_s", A=A, h=H, responses=responses, amplitudes=AMPLITUDES, probe_B=b, probe_B_2tau=b)
    assert found.kind == "none" and found.predicts and found.probe_error < 0.01
    assert found.amplitude == 1e-2 and found.amplitude_error > 0.01
    rate = found.fit("rate limit")
    assert rate is not None and rate.error > 0.01


def test_a_rate_limit_hides_from_small_steps_but_not_from_large_ones() -> None:
    A, B = MODELS["paper"]
    responses = rate_response(A, B[:, 0], 0.1)
    Gamma = grid_integrals(A, h=H, steps=STEPS).Gamma
    assert prediction_error(responses[:1], Gamma @ B[:, 0]) < 0.01  # the 1e-4 steps ramp in 1 ms
    found = classify(A, B[:, 0], responses, probe=B[:, 0] / 4)  # the probe steps of 1e-5 s catch a quarter
    assert found.kind == "rate limit" and not found.predicts
