"""Disturbance observer design: placed spectra, Kalman cross-checks, exact error decay."""

from __future__ import annotations

import json
import re

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from cosim.control.observer import (
    DiscreteObserver,
    discrete_kalman_observer,
    discrete_observer_from_poles,
    kalman_observer_gain,
    observer_gain,
    observer_to_dict,
    observer_update,
    zoh_observer,
)
from cosim.errors import SynthesisError

H = np.array([[1.1, 0.0], [0.8, 0.0], [1.3, 0.0], [1.5, 0.0]])  # rank one, as in the paper
H_FULL = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.0, 0.0]])  # rank two
G1 = np.array([[0.0, 1.0], [-1.0, 0.0]])
G2 = np.array([[-0.2, 2.3], [-2.1, -0.4]])
XI0 = np.array([1.0, 0.0])


def _sorted(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=complex)
    return values[np.lexsort((values.imag, values.real))]


def _true_xi(k: int, h: float) -> np.ndarray:
    # Closed form of xi' = G1 xi, xi(0) = [1, 0]: independent of any matrix exponential.
    t = k * h
    return np.array([np.cos(t), -np.sin(t)])


def _run(observer: DiscreteObserver, steps: int, h: float) -> np.ndarray:
    """Estimation errors e_k = xi_k - xi_hat_k for k = 0..steps under the case-1 wave."""
    xi_hat = np.zeros(2)
    errors = np.empty((steps + 1, 2))
    for k in range(steps + 1):
        xi = _true_xi(k, h)
        errors[k] = xi - xi_hat
        xi_hat = observer_update(observer, xi_hat, H @ xi)
    return errors


# --- continuous gains -----------------------------------------------------------------------


@pytest.mark.parametrize("G", [G1, G2], ids=["case1", "case2"])
@pytest.mark.parametrize("poles", [[-2.0, -3.0], [-2.0 + 1.0j, -2.0 - 1.0j], [-0.5, -8.0]])
def test_observer_gain_places_error_dynamics(G, poles):
    K_o = observer_gain(G, H, poles)
    assert K_o.shape == (2, 4)
    np.testing.assert_allclose(_sorted(np.linalg.eigvals(G - K_o @ H)), _sorted(poles), atol=1e-10)
    # The gain only listens to the range of H: F components the exosystem cannot make are ignored.
    projector_off_range = np.eye(4) - H @ np.linalg.pinv(H)
    np.testing.assert_allclose(K_o @ projector_off_range, 0.0, atol=1e-12)


def test_observer_gain_with_full_rank_output_allows_repeated_poles():
    K_o = observer_gain(G1, H_FULL, [-2.0, -2.0])
    np.testing.assert_allclose(np.linalg.eigvals(G1 - K_o @ H_FULL), [-2.0, -2.0], atol=1e-7)


def test_kalman_gain_agrees_with_python_control_lqe():
    W = np.diag([0.3, 1.0])
    V = 0.1 * np.eye(4) + 0.02
    K_o = kalman_observer_gain(G1, H, process_noise=W, measurement_noise=V)
    L_ctrl, Sigma, _ = control.lqe(G1, np.eye(2), H, W, V)
    np.testing.assert_allclose(K_o, L_ctrl, rtol=1e-9, atol=1e-12)
    residual = G1 @ Sigma + Sigma @ G1.T - Sigma @ H.T @ np.linalg.solve(V, H @ Sigma) + W
    assert np.linalg.norm(residual) < 1e-10 * np.linalg.norm(W)
    assert np.max(np.linalg.eigvals(G1 - K_o @ H).real) < 0.0


def test_kalman_gain_accepts_scalar_covariances():
    np.testing.assert_allclose(
        kalman_observer_gain(G2, H, process_noise=0.5, measurement_noise=0.2),
        kalman_observer_gain(G2, H, process_noise=0.5 * np.eye(2), measurement_noise=0.2 * np.eye(4)),
    )


# --- discrete observers ---------------------------------------------------------------------


@pytest.mark.parametrize("h", [0.01, 0.1, 0.5])
@pytest.mark.parametrize("poles", [[-2.0, -3.0], [-1.5 + 2.0j, -1.5 - 2.0j]])
def test_discrete_poles_are_exactly_the_mapped_continuous_poles(h, poles):
    observer = discrete_observer_from_poles(G1, H, poles, h=h)
    expected = np.exp(np.asarray(poles) * h)
    np.testing.assert_allclose(_sorted(observer.eigenvalues), _sorted(expected), atol=1e-12)
    np.testing.assert_allclose(
        _sorted(np.linalg.eigvals(observer.Phi - observer.L @ observer.H)),
        _sorted(expected),
        atol=1e-12,
    )
    # The exosystem model is the exact rotation over one step.
    rotation = np.array([[np.cos(h), np.sin(h)], [-np.sin(h), np.cos(h)]])
    np.testing.assert_allclose(observer.Phi, rotation, atol=1e-14)
    assert observer.kind == "poles" and observer.h == h


def test_predictor_error_decays_as_the_placed_poles_predict():
    h = 0.01
    observer = discrete_observer_from_poles(G1, H, [-1.0, -4.0], h=h)
    steps = 400
    errors = _run(observer, steps, h)
    # Exactly e_k = Phi_e^k e_0: no discretisation error at the samples.
    for k in (1, 50, 400):
        predicted = np.linalg.matrix_power(observer.Phi_e, k) @ errors[0]
        np.testing.assert_allclose(errors[k], predicted, atol=1e-12)
    # Once the fast pole has died out (exp(-4 t) / exp(-t) = 6e-6 at t = 4), the error shrinks
    # by exp(-1 h) per step: the slow pole.
    rate = np.log(np.linalg.norm(errors[steps]) / np.linalg.norm(errors[steps - 1])) / h
    assert rate == pytest.approx(-1.0, abs=1e-4)


def test_predictor_is_unbiased_where_zoh_observer_is_not():
    # The predictor on expm(G h) converges to the true wave state; the held-input ZOH of the
    # continuous observer keeps an O(h) error under the persistent sinusoid.
    K_o = observer_gain(G1, H, [-2.0, -3.0])
    steady = {}
    for h in (0.02, 0.01):
        steps = int(round(20.0 / h))
        predictor = _run(discrete_observer_from_poles(G1, H, [-2.0, -3.0], h=h), steps, h)
        zoh = _run(zoh_observer(G1, H, K_o, h=h), steps, h)
        tail = slice(int(round(15.0 / h)), None)
        assert np.max(np.abs(predictor[tail])) < 1e-11
        steady[h] = np.max(np.linalg.norm(zoh[tail], axis=1))
        assert steady[h] > 1e-3
    assert steady[0.02] / steady[0.01] == pytest.approx(2.0, rel=0.05)


def test_zoh_observer_matches_independent_discretisation():
    h = 0.05
    K_o = observer_gain(G2, H, [-2.0, -3.0])
    observer = zoh_observer(G2, H, K_o, h=h)
    A_d, B_d, *_ = scipy.signal.cont2discrete((G2 - K_o @ H, K_o, np.eye(2), np.zeros((2, 4))), h, method="zoh")
    np.testing.assert_allclose(observer.Phi_e, A_d, atol=1e-13)
    np.testing.assert_allclose(observer.L, B_d, atol=1e-13)
    np.testing.assert_allclose(observer.Phi, A_d + B_d @ H, atol=1e-13)
    # Its poles are exp(p h) too; its model of the wave is not expm(G h).
    np.testing.assert_allclose(_sorted(observer.eigenvalues), _sorted(np.exp([-3 * h, -2 * h])))
    assert np.max(np.abs(observer.Phi - scipy.linalg.expm(G2 * h))) > 1e-4
    assert observer.kind == "zoh"


def test_discrete_kalman_agrees_with_python_control_dlqe():
    h = 0.1
    W = np.diag([1e-3, 2e-3])
    V = 0.05 * np.eye(4)
    observer = discrete_kalman_observer(G1, H, h=h, process_noise=W, measurement_noise=V)
    Phi = scipy.linalg.expm(G1 * h)
    L_ctrl, Sigma, _ = control.dlqe(Phi, np.eye(2), H, W, V)
    np.testing.assert_allclose(observer.L, L_ctrl, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(observer.Phi, Phi, atol=1e-14)
    innovation = H @ Sigma @ H.T + V
    residual = Phi @ Sigma @ Phi.T - Phi @ Sigma @ H.T @ np.linalg.solve(innovation, H @ Sigma @ Phi.T) + W - Sigma
    assert np.linalg.norm(residual) < 1e-10 * np.linalg.norm(Sigma)
    assert np.max(np.abs(observer.eigenvalues)) < 1.0
    assert observer.kind == "kalman"


def test_discrete_kalman_estimate_converges():
    h = 0.05
    observer = discrete_kalman_observer(G1, H, h=h, process_noise=1e-2, measurement_noise=1e-2)
    errors = _run(observer, int(round(30.0 / h)), h)
    assert np.linalg.norm(errors[-1]) < 1e-6 * np.linalg.norm(errors[0])


def test_observer_is_plain_read_only_data():
    observer = discrete_observer_from_poles(G1, H, [-2.0, -3.0], h=0.01)
    data = json.loads(json.dumps(observer_to_dict(observer)))
    np.testing.assert_array_equal(np.array(data["L"]), observer.L)
    pairs = np.array(data["eigenvalues"])
    np.testing.assert_array_equal(pairs[:, 0] + 1j * pairs[:, 1], observer.eigenvalues)
    with pytest.raises(ValueError):
        observer.L[0, 0] = 1.0


# --- error paths ----------------------------------------------------------------------------

G_UNOBSERVABLE = np.diag([-1.0, -2.0])
UNOBSERVABLE = re.escape(
    "(G, H) must be observable for the disturbance observer; the observability matrix has "
    "rank 1, expected 2; unobservable eigenvalue(s) of G: [-2]"
)


@pytest.mark.parametrize(
    "build",
    [
        lambda: observer_gain(G_UNOBSERVABLE, H, [-2.0, -3.0]),
        lambda: kalman_observer_gain(G_UNOBSERVABLE, H, process_noise=1.0, measurement_noise=1.0),
        lambda: discrete_observer_from_poles(G_UNOBSERVABLE, H, [-2.0, -3.0], h=0.01),
        lambda: discrete_kalman_observer(G_UNOBSERVABLE, H, h=0.01, process_noise=1.0, measurement_noise=1.0),
        lambda: zoh_observer(G_UNOBSERVABLE, H, np.zeros((2, 4)), h=0.01),
    ],
)
def test_unobservable_exosystem_is_reported_everywhere(build):
    with pytest.raises(SynthesisError, match=UNOBSERVABLE):
        build()


@pytest.mark.parametrize(
    ("poles", "pattern"),
    [
        ([-2.0], r"Incompatible dimensions of poles; expected 2 entries but found 1"),
        ([-1.0, -2.0, -3.0], r"expected 2 entries but found 3"),
        ([-2.0, 0.5], r"observer poles must be stable; expected Re < 0 but found 0\.5"),
        ([-2.0, 0.0], r"observer poles must be stable; expected Re < 0 but found 0"),
        ([-2.0 + 1.0j, -3.0], r"complex-conjugate pairs; found -2\+1j without -2-1j"),
        ([-2.0, np.nan], r"poles has non-finite entries"),
        ([-2.0, -2.0], r"observer pole -2 is repeated 2 times but H has rank 1"),
    ],
)
def test_bad_poles(poles, pattern):
    with pytest.raises(SynthesisError, match=pattern):
        observer_gain(G1, H, poles)
    with pytest.raises(SynthesisError, match=pattern):
        discrete_observer_from_poles(G1, H, poles, h=0.01)


def test_shape_errors():
    message = "Incompatible dimensions of H matrix; expected (any, 2) but found (4, 3)"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        observer_gain(G1, np.ones((4, 3)), [-2.0, -3.0])
    message = "Incompatible dimensions of G matrix; expected (2, 2) but found (2, 3)"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        observer_gain(np.ones((2, 3)), H, [-2.0, -3.0])
    message = "Incompatible dimensions of K_o gain; expected (2, 4) but found (4, 2)"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        zoh_observer(G1, H, np.zeros((4, 2)), h=0.01)


def test_pathological_sampling_is_reported():
    # omega h = pi: both eigenvalues of G1 (+-1j) map to -1 and the phase of the wave is lost.
    message = "at the communication step h = 3.14159 (pathological sampling"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        discrete_observer_from_poles(G1, H, [-2.0, -3.0], h=np.pi)


@pytest.mark.parametrize("h", [0.0, -0.01, np.inf, "fast"])
def test_bad_step(h):
    with pytest.raises(SynthesisError, match=r"h must be a (finite|positive) number"):
        discrete_observer_from_poles(G1, H, [-2.0, -3.0], h=h)


def test_unstable_continuous_gain_is_rejected_by_zoh():
    message = "observer error dynamics are not stable; expected every eigenvalue in Re < 0"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        zoh_observer(G1, H, np.zeros((2, 4)), h=0.01)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        (
            {"process_noise": -np.eye(2)},
            r"process_noise matrix must be positive semidefinite; found eigenvalue -1",
        ),
        (
            {"measurement_noise": 0.0},
            r"measurement_noise matrix must be positive definite; found eigenvalue 0",
        ),
        (
            {"process_noise": np.eye(3)},
            r"dimensions of process_noise matrix; expected \(2, 2\) but found \(3, 3\)",
        ),
        (
            {"measurement_noise": np.eye(2)},
            r"dimensions of measurement_noise matrix; expected \(4, 4\) but found \(2, 2\)",
        ),
        ({"process_noise": 0.0}, r"process_noise does not excite the exosystem eigenvalue\(s\)"),
    ],
)
def test_bad_noise_covariances(kwargs, pattern):
    noise = {"process_noise": 1.0, "measurement_noise": 1.0}
    noise.update(kwargs)
    with pytest.raises(SynthesisError, match=pattern):
        kalman_observer_gain(G1, H, **noise)
    with pytest.raises(SynthesisError, match=pattern):
        discrete_kalman_observer(G1, H, h=0.01, **noise)


def test_noise_on_one_marginal_mode_only_is_enough_for_a_rotating_wave():
    # The rotation couples the two states, so noise on one of them reaches both modes.
    K_o = kalman_observer_gain(G1, H, process_noise=np.diag([1.0, 0.0]), measurement_noise=1.0)
    assert np.max(np.linalg.eigvals(G1 - K_o @ H).real) < 0.0


def test_a_remembered_placement_is_the_placement_bit_for_bit(tmp_path, monkeypatch):
    # The gain is remembered on disk by its exact inputs; found again, damaged or absent, it is
    # the gain scipy.signal.place_poles gives.
    from cosim.control.observer import _computed_place_dual, _place_dual

    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path))
    Phi = scipy.linalg.expm(G2 * 0.05)
    targets = np.exp(np.array([-2.0, -3.0]) * 0.05)
    direct = _computed_place_dual(Phi, H, targets)
    first = _place_dual(Phi, H, targets)
    (entry,) = (tmp_path / "remembered").iterdir()
    again = _place_dual(Phi, H, targets)
    entry.write_bytes(b"not an array")
    damaged = _place_dual(Phi, H, targets)
    for gain in (first, again, damaged):
        assert np.array_equal(gain.view(np.uint64), direct.view(np.uint64))
    other = _place_dual(Phi, H, np.exp(np.array([-2.0, -4.0]) * 0.05))  # other inputs: another entry
    assert len(list((tmp_path / "remembered").iterdir())) == 2
    assert not np.array_equal(other, direct)


@pytest.mark.parametrize(
    ("name", "arguments"),
    [
        ("expm", (G2 * 0.05,)),
        ("solve_continuous_are", (G2.T, H.T, np.eye(2), np.eye(4))),
        ("solve_discrete_are", (scipy.linalg.expm(G2 * 0.05).T, H.T, np.eye(2), np.eye(4))),
        ("solve_sylvester", (G2, G1 + np.eye(2), H[:2])),
    ],
)
def test_a_remembered_solver_result_is_scipys_bit_for_bit(tmp_path, monkeypatch, name, arguments):
    from cosim.control import linalg

    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path))
    direct = getattr(scipy.linalg, name)(*arguments)
    first = getattr(linalg, name)(*arguments)
    (entry,) = (tmp_path / "remembered").iterdir()
    assert entry.name.startswith(f"scipy.linalg.{name}-")
    again = getattr(linalg, name)(*arguments)
    entry.write_bytes(b"not an array")
    damaged = getattr(linalg, name)(*arguments)
    for found in (first, again, damaged):
        assert found.shape == direct.shape and np.array_equal(found.view(np.uint64), direct.view(np.uint64))


def test_a_cache_that_cannot_be_written_is_not_used_by_the_design(tmp_path, monkeypatch):
    # The design computes and remembers nothing; building an FMU there is what says why.
    from cosim.cache import cache_dir
    from cosim.control import linalg
    from cosim.errors import InputError

    (tmp_path / "file").write_text("a file, not a directory\n")
    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path / "file"))
    expected = scipy.linalg.expm(G2 * 0.05)
    assert np.array_equal(linalg.expm(G2 * 0.05).view(np.uint64), expected.view(np.uint64))
    assert (tmp_path / "file").read_text() == "a file, not a directory\n"
    with pytest.raises(InputError, match=r"^COSIM_FMU_CACHE: the FMU cache .*file cannot be used: cannot create the directory"):
        cache_dir()
    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path / "new" / "cache"))
    assert cache_dir() == tmp_path / "new" / "cache" and cache_dir().is_dir()  # a missing one is made


def test_a_batch_computes_its_designs_and_remembers_none(tmp_path, monkeypatch):
    # A Monte Carlo of a thousand seas must not leave a thousand entries.
    from cosim.cache import computed_not_remembered
    from cosim.control import linalg
    from cosim.control.observer import _place_dual

    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path))
    expected = scipy.linalg.expm(G2 * 0.05)
    with computed_not_remembered():
        assert np.array_equal(linalg.expm(G2 * 0.05).view(np.uint64), expected.view(np.uint64))
        _place_dual(expected, H, np.exp(np.array([-2.0, -3.0]) * 0.05))
    assert not (tmp_path / "remembered").exists()
    linalg.expm(G2 * 0.05)  # outside: remembered again
    assert len(list((tmp_path / "remembered").iterdir())) == 1


def test_a_solver_error_is_scipys_and_nothing_is_remembered(tmp_path, monkeypatch):
    from cosim.control import linalg

    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path))
    with pytest.raises(ValueError):
        linalg.solve_sylvester(np.eye(2), np.eye(3), np.eye(4))
    assert list((tmp_path / "remembered").glob("*.npy")) == []


# --- a sampled exosystem that overflows ------------------------------------------------------


@pytest.mark.parametrize("design", ["poles", "kalman"])
def test_growing_exosystem_over_a_long_step_names_the_matrix(design):
    # e^{0.1 h} with h = 1e4 is e^1000: expm(G h) overflows to inf, which used to reach an SVD
    # as a LinAlgError traceback.
    G = np.array([[0.1, 1.0], [-1.0, 0.1]])
    with pytest.raises(SynthesisError, match=r"expm\(G h\) is not finite at the communication step h = 10000") as info:
        if design == "poles":
            discrete_observer_from_poles(G, H, [-1.0, -2.0], h=1e4)
        else:
            discrete_kalman_observer(G, H, h=1e4, process_noise=1e-6, measurement_noise=1e-8)
    assert "largest real part of eig(G) is 0.1" in str(info.value)


# --- two components of one frequency ---------------------------------------------------------


@pytest.mark.parametrize("seed", [1, 3, 8, 12])
def test_two_components_of_one_frequency_are_unobservable(seed):
    # Six oscillators, two of them the same, one output: the repeated frequency cannot be split
    # between its two components. The staircase passed these as observable (its chain of
    # rank-one stages accumulates rounding above its tolerance); the block-wise PBH test does not.
    rng = np.random.default_rng(seed)
    omegas = rng.uniform(0.3, 2.5, 6)
    omegas[3] = omegas[1]
    G = scipy.linalg.block_diag(*[np.array([[0.0, 1.0], [-w * w, 0.0]]) for w in omegas])
    H_one = rng.standard_normal((1, 12))
    with pytest.raises(SynthesisError, match=rf"rank 10, expected 12; unobservable eigenvalue\(s\) of G: .*{omegas[1]:.6g}j"):
        discrete_kalman_observer(G, H_one, h=0.01, process_noise=1e-6, measurement_noise=1e-8)
