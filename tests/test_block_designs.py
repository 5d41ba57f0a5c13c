"""Designs on large block-diagonal exosystems (cosim.control.block_diagonal, block_riccati).

Every structured computation is checked against the dense one it replaces, computed here
independently: the PBH rank test on the assembled matrices (and unobservable modes known by
construction), scipy.linalg's solve_sylvester and solve_discrete_are, numpy's eigenvalues, the
Kronecker form of the Francis equations, and each equation's residual.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from cosim.control.block_diagonal import (
    assemble,
    block_exponentials,
    diagonal_blocks,
    sandwich,
    structured_blocks,
    unobservable_modes,
    update_eigenvalues,
)
from cosim.control.block_riccati import solve_filter_riccati
from cosim.control.checks import check_observable
from cosim.control.observer import discrete_kalman_observer, observer_to_dict
from cosim.control.synthesis import design_odrc, design_regulator
from cosim.errors import SynthesisError
from cosim.plant.design_models import paper_model, remus_model
from cosim.waves.sea_state import exosystem_from_spectrum

RNG = np.random.default_rng(20261221)


def sea(components: int, **changes):
    spectrum = {"type": "jonswap", "Hs": 2.0, "Tp": 8.0, "components": components, "omega": [0.3, 2.5], "seed": 7}
    spectrum.update(changes)
    if "gains" not in spectrum:
        spectrum["force_model"] = "long_wave"
    return exosystem_from_spectrum(spectrum, depth=10.0)


def oscillators(omegas) -> np.ndarray:
    return np.array([[[0.0, 1.0], [-w * w, 0.0]] for w in omegas])


def matched(found: np.ndarray, expected: np.ndarray) -> float:
    """Largest distance between two spectra after the best pairing."""
    distance = np.abs(np.asarray(found)[:, None] - np.asarray(expected)[None, :])
    rows, cols = linear_sum_assignment(distance)
    return float(distance[rows, cols].max()) if rows.size else 0.0


# ---------------------------------------------------------------------------- structure


def test_diagonal_blocks_need_exact_zeros_outside():
    blocks = RNG.standard_normal((5, 2, 2))
    G = assemble(blocks)
    np.testing.assert_array_equal(diagonal_blocks(G), blocks)
    G[0, 3] = 1e-300
    assert diagonal_blocks(G) is None
    assert diagonal_blocks(np.zeros((3, 3))) is None
    assert structured_blocks(assemble(blocks)) is None  # 10 states: the dense methods
    assert structured_blocks(assemble(RNG.standard_normal((17, 2, 2)))) is not None


OMEGAS = RNG.uniform(0.3, 2.5, 20)
MIXED = np.concatenate(
    [oscillators(OMEGAS[:16]), [[[0.0, 1.0], [0.0, 0.0]], [[-0.2, 2.3], [-2.1, -0.4]], 2.0 * np.eye(2), [[-3.0, 1.0], [0.5, -150.0]]]]
)


def _without(C: np.ndarray, columns: slice) -> np.ndarray:
    C = C.copy()
    C[:, columns] = 0.0
    return C


def _pair(omega: float) -> list[complex]:
    return [1j * omega, -1j * omega]


# (name, blocks, C, the unobservable eigenvalues by construction)
SYSTEMS = [
    ("a sea, rank-one output", oscillators(OMEGAS), np.where(np.arange(40) % 2 == 0, RNG.standard_normal((1, 40)), 0.0), []),
    (
        "two frequencies twice, rank one",
        oscillators(np.concatenate([OMEGAS[:18], OMEGAS[:2]])),
        RNG.standard_normal((1, 40)),
        _pair(OMEGAS[0]) + _pair(OMEGAS[1]),
    ),
    ("two frequencies twice, rank two", oscillators(np.concatenate([OMEGAS[:18], OMEGAS[:2]])), RNG.standard_normal((2, 40)), []),
    ("a component the output misses", oscillators(OMEGAS), _without(RNG.standard_normal((4, 40)), slice(10, 12)), _pair(OMEGAS[5])),
    # A scalar block 2 I seen by one output: one of its two states is unobservable.
    ("Jordan, scalar, damped and real blocks", MIXED, RNG.standard_normal((1, 40)), [2.0]),
    ("a Jordan block unobserved in both states", MIXED, _without(RNG.standard_normal((1, 40)), slice(32, 34)), [0.0, 0.0, 2.0]),
    ("a scalar block unobserved", MIXED, _without(RNG.standard_normal((1, 40)), slice(36, 38)), [2.0, 2.0]),
]


def _tolerance(A: np.ndarray, C: np.ndarray) -> float:
    n = A.shape[0]
    return n * n * np.finfo(float).eps * max(np.linalg.norm(A, 1), np.linalg.norm(C, 1), 1.0)


@pytest.mark.parametrize("name, blocks, C, expected", SYSTEMS, ids=[s[0] for s in SYSTEMS])
def test_unobservable_modes_by_construction_and_dense_pbh(name, blocks, C, expected):
    A = assemble(blocks)
    found = unobservable_modes(blocks, C, tol=_tolerance(A, C))
    assert found.size == len(expected)
    assert matched(found, np.array(expected, dtype=complex)) < 1e-9
    # The dense PBH test on the assembled matrices: rank [A - lambda I; C] < n exactly there.
    for lam in np.unique(np.round(np.linalg.eigvals(A), 9)):
        singular = np.linalg.svd(np.vstack([A - lam * np.eye(A.shape[0]), C]), compute_uv=False)
        deficient = singular[-1] <= 1e-9 * singular[0]
        assert deficient == any(abs(lam - e) < 1e-6 for e in expected), lam
    # The Gram form of the same test (the noise-excitation check) sees the same modes.
    assert unobservable_modes(blocks, gram=C.T @ C, tol=_tolerance(A, C)).size == len(expected)


@pytest.mark.parametrize("seed", range(8))
def test_unobservable_modes_are_the_dense_pbh_tests(seed):
    # Random small seas, perhaps with a frequency twice or a component unseen: the eigenvalues
    # where rank [A - lambda I; C] < n on the assembled matrices, with their deficiency (the blocks
    # are diagonalisable, so geometric and algebraic multiplicities agree). The orthogonal
    # staircase gets these wrong: with one output the chain of 12 rank-one stages accumulates
    # rounding above its tolerance and reports a repeated frequency as observable.
    rng = np.random.default_rng(seed)
    blocks = oscillators(rng.uniform(0.3, 2.5, 6))
    source, target = rng.integers(6), rng.integers(6)
    blocks[target] = blocks[source]
    C = rng.standard_normal((int(rng.integers(1, 3)), 12))
    C[:, 2 * rng.integers(6) + np.arange(2)] *= rng.integers(2)
    A = assemble(blocks)
    expected = []
    for lam in np.unique(np.round(np.linalg.eigvals(A), 9)):
        singular = np.linalg.svd(np.vstack([A - lam * np.eye(12), C]), compute_uv=False)
        expected += [lam] * int(np.sum(singular <= 1e-9 * singular[0]))
    found = unobservable_modes(blocks, C, tol=_tolerance(A, C))
    assert found.size == len(expected) and matched(found, np.array(expected, dtype=complex)) < 1e-8


def test_check_observable_names_the_repeated_frequency():
    exo = sea(40, gains=[1.0, 0.5, 0.0, 0.0])
    G = exo.G.copy()
    G[2:4, 2:4] = G[4:6, 4:6]  # components 2 and 3 now share a frequency
    omega = np.sqrt(-G[5, 4])
    with pytest.raises(SynthesisError, match=r"observability matrix has rank 78, expected 80; unobservable eigenvalue\(s\) of G") as info:
        check_observable(G, exo.H, names=("G", "H"))
    assert f"{omega:.6g}j" in str(info.value)


# ---------------------------------------------------------------------------- the ODRC's equations


@pytest.mark.parametrize("components", [32, 200])
def test_sylvester_by_blocks_against_scipy(components):
    exo = sea(components)
    A, B = remus_model(u=1.54)
    design = design_odrc(A, B, np.eye(4), 1.0, alpha=0.1, G=exo.G, H=exo.H)
    S = B @ B.T
    left = (A + 0.1 * np.eye(4)).T - design.P @ S
    right = 0.1 * np.eye(exo.n) + exo.G
    dense = scipy.linalg.solve_sylvester(left, right, -design.P @ exo.H)
    assert np.abs(design.P_xi - dense).max() <= 1e-10 * np.abs(dense).max()
    assert design.residuals["sylvester"] < 1e-14
    np.testing.assert_allclose(design.K_xi, B.T @ design.P_xi, rtol=1e-12, atol=0)


def test_francis_by_blocks_against_the_kronecker_system():
    exo = sea(24, gains=[0.11, 0.08, 0.13, 0.15])
    A, B = paper_model()
    C = np.array([[0.0, 0.0, 0.0, 1.0]])
    design = design_regulator(A, B, np.eye(4), 1.0, alpha=0.5, G=exo.G, H=exo.H, C=C)
    n, q = 4, exo.n
    system = np.block(
        [[np.kron(exo.G.T, np.eye(n)) - np.kron(np.eye(q), A), -np.kron(np.eye(q), B)], [np.kron(np.eye(q), C), np.zeros((q, q))]]
    )
    solution = np.linalg.lstsq(system, np.concatenate([exo.H.ravel(order="F"), np.zeros(q)]), rcond=None)[0]
    Pi = solution[: n * q].reshape((n, q), order="F")
    assert np.abs(design.Pi - Pi).max() <= 1e-10 * np.abs(Pi).max()
    assert design.residuals["francis"] < 1e-13 and design.residuals["francis_output"] < 1e-13


# ---------------------------------------------------------------------------- the Kalman gain


def _dense(Phi, H, W, V):
    Sigma = scipy.linalg.solve_discrete_are(Phi.T, H.T, W, V)
    return Sigma, np.linalg.solve(H @ Sigma @ H.T + V, H @ Sigma @ Phi.T).T


def _residual(Phi, H, W, V, Sigma):
    innovation = H @ Sigma @ H.T + V
    L = np.linalg.solve(innovation, H @ Sigma @ Phi.T).T
    terms = (Phi @ Sigma @ Phi.T, L @ innovation @ L.T, W, Sigma)
    return np.linalg.norm(terms[0] - terms[1] + W - Sigma) / sum(np.linalg.norm(t) for t in terms)


@pytest.mark.parametrize(
    "case",
    ["sea, rank one", "damped and undamped blocks, rank two", "correlated noise"],
)
def test_block_riccati_against_scipy(case):
    h = 0.01
    if case == "sea, rank one":
        exo = sea(48)
        blocks, H = block_exponentials(diagonal_blocks(exo.G), h), exo.H
        W, V = 1e-6 * np.eye(exo.n), 1e-10 * np.eye(4)
    else:
        G = oscillators(RNG.uniform(0.3, 2.5, 24))
        G[::3] = G[::3] - 0.3 * np.eye(2)  # every third component decays
        blocks = block_exponentials(G, h)
        H = RNG.standard_normal((4, 48)) * np.array([[1.0], [0.5], [0.0], [0.0]])
        M = RNG.standard_normal((48, 48))
        W = 1e-4 * (M @ M.T / 48 + np.eye(48)) if case == "correlated noise" else 1e-5 * np.eye(48)
        R = RNG.standard_normal((4, 4))
        V = 1e-6 * (R @ R.T + np.eye(4))
    Phi = assemble(blocks)
    Sigma = solve_filter_riccati(blocks, H, W, V)
    assert Sigma is not None
    expected, L_expected = _dense(Phi, H, W, V)
    assert _residual(Phi, H, W, V, Sigma) < 1e-11
    # The equation is ill-conditioned (observer modes near the unit circle): both solutions
    # agree to its condition times their residuals.
    assert np.linalg.norm(Sigma - expected) <= 1e-5 * np.linalg.norm(expected)
    L = np.linalg.solve(H @ Sigma @ H.T + V, H @ Sigma @ Phi.T).T
    assert np.linalg.norm(L - L_expected) <= 1e-5 * np.linalg.norm(L_expected)
    np.testing.assert_allclose(sandwich(blocks, Sigma), Phi @ Sigma @ Phi.T, rtol=0, atol=1e-12 * np.abs(Sigma).max())


def test_block_riccati_declines_what_it_cannot_solve():
    blocks = block_exponentials(oscillators(RNG.uniform(0.3, 2.5, 20)), 0.01)
    H = RNG.standard_normal((1, 40))
    growing = blocks.copy()
    growing[3] *= 1.01
    assert solve_filter_riccati(growing, H, 1e-6 * np.eye(40), 1e-8 * np.eye(1)) is None
    jordan = blocks.copy()
    jordan[5] = [[1.0, 0.01], [0.0, 1.0]]  # omega_e = 0: a double integrator sampled
    assert solve_filter_riccati(jordan, H, 1e-6 * np.eye(40), 1e-8 * np.eye(1)) is None


def test_kalman_observer_of_a_large_sea_is_the_dense_one():
    exo = sea(40)
    observer = discrete_kalman_observer(exo.G, exo.H, h=0.01, process_noise=1e-6, measurement_noise=1e-10)
    Phi = scipy.linalg.expm(exo.G * 0.01)
    np.testing.assert_allclose(observer.Phi, Phi, rtol=0, atol=1e-13)
    _, L = _dense(Phi, exo.H, 1e-6 * np.eye(exo.n), 1e-10 * np.eye(4))
    assert np.linalg.norm(observer.L - L) <= 1e-5 * np.linalg.norm(L)
    assert matched(observer.eigenvalues, np.linalg.eigvals(observer.Phi_e)) < 1e-12
    assert np.max(np.abs(observer.eigenvalues)) < 1.0


def test_record_of_a_large_observer_gives_phi_by_its_blocks():
    exo = sea(20)
    observer = discrete_kalman_observer(exo.G, exo.H, h=0.01, process_noise=1e-6, measurement_noise=1e-10)
    data = json.loads(json.dumps(observer_to_dict(observer)))
    assert "Phi" not in data and "Phi_e" not in data
    np.testing.assert_array_equal(scipy.linalg.block_diag(*data["Phi_blocks"]), observer.Phi)
    np.testing.assert_array_equal(np.array(data["L"]), observer.L)
    assert len(data["eigenvalues"]) == exo.n


def test_kalman_observer_with_a_growing_component_uses_the_dense_solver():
    exo = sea(20)
    G = exo.G.copy()
    G[0:2, 0:2] += 0.01 * np.eye(2)  # a slowly growing component: no contraction norm
    observer = discrete_kalman_observer(G, exo.H, h=0.01, process_noise=1e-6, measurement_noise=1e-10)
    _, L = _dense(scipy.linalg.expm(G * 0.01), exo.H, 1e-6 * np.eye(exo.n), 1e-10 * np.eye(4))
    assert np.linalg.norm(observer.L - L) <= 1e-8 * np.linalg.norm(L)


# ---------------------------------------------------------------------------- error dynamics' eigenvalues


@pytest.mark.parametrize("rank", [1, 3])
def test_update_eigenvalues_are_numpys(rank):
    blocks = block_exponentials(oscillators(RNG.uniform(0.3, 2.5, 60)), 0.05)
    H = RNG.standard_normal((rank, 120))
    L = 0.02 * RNG.standard_normal((120, rank))
    found = update_eigenvalues(blocks, L, H)
    assert found is not None
    assert matched(found, np.linalg.eigvals(assemble(blocks) - L @ H)) < 1e-12


def test_update_eigenvalues_decline_a_defective_block():
    blocks = block_exponentials(oscillators(RNG.uniform(0.3, 2.5, 20)), 0.05)
    blocks[0] = [[1.0, 0.05], [0.0, 1.0]]
    assert update_eigenvalues(blocks, np.ones((40, 1)), np.ones((1, 40))) is None
