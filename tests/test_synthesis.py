"""Controller synthesis: reference gains, independent cross-checks, closed forms, error paths."""

from __future__ import annotations

import json
import re

import control
import numpy as np
import pytest
import scipy.linalg

from cosim.control.checks import (
    as_matrix,
    as_vector,
    check_detectable,
    check_observable,
    controllable_subspace,
)
from cosim.control.synthesis import (
    Design,
    design_lqr,
    design_odrc,
    design_regulator,
    solve_francis,
)
from cosim.errors import SynthesisError

# Paper eq. 31 and section 4 (docs/method.md).
A = np.array(
    [
        [-1.040, 0.865, -0.020, 0.0],
        [6.000, -0.681, 0.708, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [1.0, 0.0, -2.0, 0.0],
    ]
)
B = np.array([[-0.072], [-0.722], [0.0], [0.0]])
H = np.array([[1.1, 0.0], [0.8, 0.0], [1.3, 0.0], [1.5, 0.0]])
G1 = np.array([[0.0, 1.0], [-1.0, 0.0]])
G2 = np.array([[-0.2, 2.3], [-2.1, -0.4]])
Q = np.eye(4)
R = np.eye(1)
ALPHA = 0.5
C_DEPTH = np.array([[0.0, 0.0, 0.0, 1.0]])

# Reference values of docs/method.md (6 significant digits).
K_REF = np.array([[-6.149321, -8.18931, -19.630701, 4.302381]])
EIG_REF = np.array([-3.393048, -2.59032, -1.046533 - 0.308002j, -1.046533 + 0.308002j])
K_XI_REF_1 = np.array([[-19.379655, 2.802179]])
K_XI_REF_2 = np.array([[-9.598405, -5.679266]])


def _riccati_residual(P: np.ndarray, alpha: float) -> float:
    A_a = A + alpha * np.eye(4)
    S = B @ np.linalg.solve(R, B.T)
    terms = [A_a.T @ P, P @ A_a, -P @ S @ P, Q]
    return float(np.linalg.norm(sum(terms)) / sum(np.linalg.norm(t) for t in terms))


def _sorted(eigenvalues: np.ndarray) -> np.ndarray:
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    return eigenvalues[np.lexsort((eigenvalues.imag, eigenvalues.real))]


# --- reference numbers of docs/method.md ----------------------------------------------------------


def test_case1_gains_match_spec_reference():
    design = design_odrc(A, B, Q, R, alpha=ALPHA, G=G1, H=H)
    np.testing.assert_allclose(design.K, K_REF, rtol=1e-6)
    np.testing.assert_allclose(design.K_xi, K_XI_REF_1, rtol=1e-6)
    np.testing.assert_allclose(_sorted(design.closed_loop_eigenvalues), EIG_REF, atol=1e-6)


def test_case2_feedforward_matches_spec_reference():
    design = design_odrc(A, B, Q, R, alpha=ALPHA, G=G2, H=H)
    np.testing.assert_allclose(design.K_xi, K_XI_REF_2, rtol=1e-6)
    # K does not depend on the exosystem.
    np.testing.assert_allclose(design.K, K_REF, rtol=1e-6)


# --- independent cross-checks ---------------------------------------------------------------


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.5])
def test_riccati_agrees_with_python_control_on_shifted_plant(alpha):
    design = design_lqr(A, B, Q, R, alpha=alpha)
    K_ctrl, P_ctrl, E_ctrl = control.lqr(A + alpha * np.eye(4), B, Q, R)
    np.testing.assert_allclose(design.K, K_ctrl, rtol=1e-9)
    np.testing.assert_allclose(design.P, P_ctrl, rtol=1e-9)
    # control.lqr reports eig(A_a - B K) = eig(A - B K) + alpha.
    np.testing.assert_allclose(_sorted(design.closed_loop_eigenvalues), _sorted(np.asarray(E_ctrl) - alpha), atol=1e-9)
    assert np.max(design.closed_loop_eigenvalues.real) < -alpha
    own = _riccati_residual(design.P, alpha)
    assert own < 1e-11
    assert design.residuals["riccati"] < 1e-11


@pytest.mark.parametrize("G", [G1, G2], ids=["case1", "case2"])
def test_sylvester_solution_agrees_with_kron_solve(G):
    design = design_odrc(A, B, Q, R, alpha=ALPHA, G=G, H=H)
    P = design.P
    S = B @ np.linalg.solve(R, B.T)
    X = (A + ALPHA * np.eye(4)).T - P @ S
    Y = ALPHA * np.eye(2) + G
    # vec(X P_xi + P_xi Y) = (I (x) X + Y^T (x) I) vec(P_xi)
    M = np.kron(np.eye(2), X) + np.kron(Y.T, np.eye(4))
    P_xi = np.linalg.solve(M, (-P @ H).ravel(order="F")).reshape((4, 2), order="F")
    np.testing.assert_allclose(design.P_xi, P_xi, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(design.K_xi, np.linalg.solve(R, B.T @ P_xi), rtol=1e-10)
    own = np.linalg.norm(X @ design.P_xi + design.P_xi @ Y + P @ H) / np.linalg.norm(P @ H)
    assert own < 1e-12
    assert design.residuals["sylvester"] < 1e-12
    assert design.residuals["riccati"] < 1e-12


def test_odrc_with_alpha_zero_minimises_average_cost_feedforward():
    # With alpha = 0 the Sylvester equation reads (A - S P)^T P_xi + P_xi G = -P H; check the
    # classical LQ tracking-feedforward form directly.
    design = design_odrc(A, B, Q, R, alpha=0.0, G=G1, H=H)
    A_cl = A - B @ design.K
    np.testing.assert_allclose(A_cl.T @ design.P_xi + design.P_xi @ G1, -design.P @ H, atol=1e-10)


def test_lqr_baseline_has_same_k_and_zero_feedforward():
    lqr = design_lqr(A, B, Q, R, alpha=ALPHA, G=G1, H=H)
    odrc = design_odrc(A, B, Q, R, alpha=ALPHA, G=G1, H=H)
    assert lqr.kind == "lqr"
    assert lqr.K_xi.shape == (1, 2)
    assert not lqr.K_xi.any()
    np.testing.assert_array_equal(lqr.K, odrc.K)
    assert lqr.P_xi is None and lqr.Pi is None and lqr.Gamma is None
    assert design_lqr(A, B, Q, R).K_xi.shape == (1, 0)


# --- exact output regulation ------------------------------------------------------------


@pytest.mark.parametrize("G", [G1, G2], ids=["case1", "case2"])
def test_regulator_solves_francis_equations(G):
    design = design_regulator(A, B, Q, R, alpha=ALPHA, G=G, H=H, C=C_DEPTH)
    Pi, Gamma = design.Pi, design.Gamma
    np.testing.assert_allclose(C_DEPTH @ Pi, 0.0, atol=1e-12)
    francis = Pi @ G - A @ Pi - B @ Gamma - H
    assert np.linalg.norm(francis) / np.linalg.norm(H) < 1e-12
    np.testing.assert_allclose(design.K_xi, -(Gamma + design.K @ Pi), rtol=1e-12)
    assert design.residuals["francis"] < 1e-12
    assert design.residuals["francis_output"] < 1e-12


def _closed_loop_states(design: Design, G: np.ndarray, times: np.ndarray) -> np.ndarray:
    """x(t) of x' = (A - B K) x + (H - B K_xi) xi, xi' = G xi by the matrix exponential."""
    top = np.hstack([A - B @ design.K, H - B @ design.K_xi])
    bottom = np.hstack([np.zeros((2, 4)), G])
    augmented = np.vstack([top, bottom])
    z0 = np.array([0.0, 0.0, 5.0, 0.0, 1.0, 0.0])
    return np.array([scipy.linalg.expm(augmented * t) @ z0 for t in times])


def test_regulator_drives_depth_to_zero_under_persistent_wave():
    design = design_regulator(A, B, Q, R, alpha=ALPHA, G=G1, H=H, C=C_DEPTH)
    times = np.linspace(35.0, 35.0 + 2 * np.pi, 25)
    states = _closed_loop_states(design, G1, times)
    depth = states[:, 3]
    assert np.max(np.abs(depth)) < 1e-9
    # And the state settles on the regulator manifold x = Pi xi.
    np.testing.assert_allclose(states[:, :4], states[:, 4:] @ design.Pi.T, atol=1e-9)


def test_odrc_feedforward_leaves_a_steady_depth_error():
    # docs/method.md: LQ feedforward does not give zero steady depth error; the regulator does.
    design = design_odrc(A, B, Q, R, alpha=ALPHA, G=G1, H=H)
    times = np.linspace(35.0, 35.0 + 2 * np.pi, 25)
    depth = _closed_loop_states(design, G1, times)[:, 3]
    assert np.max(np.abs(depth)) > 1e-2


def test_francis_with_more_inputs_than_outputs_returns_a_solution():
    B2 = np.hstack([B, np.array([[0.0], [0.0], [0.0], [1.0]])])
    Pi, Gamma, residuals = solve_francis(A, B2, C_DEPTH, G1, H)
    np.testing.assert_allclose(C_DEPTH @ Pi, 0.0, atol=1e-12)
    np.testing.assert_allclose(Pi @ G1, A @ Pi + B2 @ Gamma + H, atol=1e-10)
    assert residuals["francis"] < 1e-12


# --- the Design object ----------------------------------------------------------------------


def test_to_dict_is_json_ready_and_round_trips():
    design = design_regulator(A, B, Q, R, alpha=ALPHA, G=G1, H=H, C=C_DEPTH)
    data = json.loads(json.dumps(design.to_dict()))
    assert data["kind"] == "regulator"
    np.testing.assert_array_equal(np.array(data["K"]), design.K)
    np.testing.assert_array_equal(np.array(data["Pi"]), design.Pi)
    assert data["P_xi"] is None
    pairs = np.array(data["closed_loop_eigenvalues"])
    assert pairs.shape == (4, 2)
    np.testing.assert_array_equal(pairs[:, 0] + 1j * pairs[:, 1], design.closed_loop_eigenvalues)
    assert set(data["residuals"]) == {"riccati", "francis", "francis_output"}


def test_design_arrays_are_read_only():
    design = design_odrc(A, B, Q, R, alpha=ALPHA, G=G1, H=H)
    with pytest.raises(ValueError):
        design.K[0, 0] = 0.0
    with pytest.raises(AttributeError):
        design.alpha = 1.0  # type: ignore[misc]


def test_designs_leave_the_callers_matrices_alone_and_return_read_only_gains():
    # A design may symmetrise Q or shift A by alpha: on copies, never in the caller's arrays.
    Q_user = np.array([[1.0, 1e-12, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])  # symmetric to 1e-12
    operands = {"A": A.copy(), "B": B.copy(), "Q": Q_user, "R": np.array([[1.0]]), "G": G1.copy(), "H": H.copy()}
    before = {k: v.copy() for k, v in operands.items()}
    o = operands
    designs = [
        design_lqr(o["A"], o["B"], o["Q"], o["R"], alpha=ALPHA, G=o["G"], H=o["H"]),
        design_odrc(o["A"], o["B"], o["Q"], o["R"], alpha=ALPHA, G=o["G"], H=o["H"]),
        design_regulator(o["A"], o["B"], o["Q"], o["R"], alpha=ALPHA, G=o["G"], H=o["H"], C=[[0, 0, 0, 1]]),
    ]
    for name, value in operands.items():
        assert np.array_equal(value, before[name]), f"{name} was modified by a design"
    for design in designs:
        for gain in (design.K, design.K_xi, design.P):
            with pytest.raises(ValueError, match="read-only"):
                gain[0, 0] = 1.0


def test_stabilisable_but_uncontrollable_plant_is_accepted_when_asked():
    # A fifth, stable, uncontrolled state beyond -alpha.
    A5 = scipy.linalg.block_diag(A, [[-5.0]])
    B5 = np.vstack([B, [[0.0]]])
    Q5 = np.eye(5)
    with pytest.raises(SynthesisError, match=r"rank 4, expected 5"):
        design_lqr(A5, B5, Q5, R, alpha=ALPHA)
    design = design_lqr(A5, B5, Q5, R, alpha=ALPHA, require_controllable=False)
    assert np.max(design.closed_loop_eigenvalues.real) < -ALPHA
    assert np.any(np.isclose(design.closed_loop_eigenvalues, -5.0))


# --- structural checks ----------------------------------------------------------------------


def _hidden_uncontrollable() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Uncontrollable mode at 0.7, hidden by an orthogonal change of coordinates so no zero
    # pattern gives it away.
    T, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(4, 4)))
    A_diag = np.array([[-1.0, 2.0, 0.0, 0.3], [0.0, -2.0, 1.0, 0.5], [0.0, 0.0, -3.0, 0.2], [0.0, 0.0, 0.0, 0.7]])
    B_diag = np.array([[0.0], [0.0], [1.0], [0.0]])
    return T @ A_diag @ T.T, T @ B_diag, np.array([0.7])


def test_staircase_finds_hidden_uncontrollable_mode():
    A_h, B_h, expected = _hidden_uncontrollable()
    rank, uncontrollable = controllable_subspace(A_h, B_h)
    assert rank == 3
    np.testing.assert_allclose(uncontrollable, expected, atol=1e-12)


def test_staircase_is_sound_where_krylov_rank_fails():
    # Distinct, well separated poles and a full input vector: controllable. The Krylov matrix
    # [B, AB, ..., A^(n-1) B] is so badly graded that its default numerical rank is deficient.
    n = 16
    A_d = np.diag(-np.arange(1.0, n + 1.0))
    B_d = np.ones((n, 1))
    krylov = np.hstack([np.linalg.matrix_power(A_d, k) @ B_d for k in range(n)])
    assert np.linalg.matrix_rank(krylov) < n
    rank, uncontrollable = controllable_subspace(A_d, B_d)
    assert rank == n
    assert uncontrollable.size == 0


def test_detectable_check_names_the_unstable_unobservable_mode():
    C_h = np.array([[1.0, 0.0]])
    with pytest.raises(SynthesisError, match=r"detectable.*found \[2\]"):
        check_detectable(np.diag([-1.0, 2.0]), C_h, names=("A", "C"))
    check_detectable(np.diag([2.0, -1.0]), C_h, names=("A", "C"))


# --- error paths ----------------------------------------------------------------------------


def _shape_message(name: str, expected: str, found: str) -> str:
    return re.escape(f"Incompatible dimensions of {name} matrix; expected {expected} but found {found}")


@pytest.mark.parametrize(
    ("kwargs", "name", "expected", "found"),
    [
        ({"Q": np.eye(3)}, "Q", "(4, 4)", "(3, 3)"),
        ({"R": np.eye(2)}, "R", "(1, 1)", "(2, 2)"),
        ({"B": np.ones((3, 1))}, "B", "(4, any)", "(3, 1)"),
        ({"A": np.ones((4, 3))}, "A", "(4, 4)", "(4, 3)"),
        ({"A": [1.0, 2.0]}, "A", "a 2-D array", "1-D array of shape (2,)"),
        ({"H": np.ones((3, 2))}, "H", "(4, 2)", "(3, 2)"),
        ({"G": np.ones((2, 3))}, "G", "(2, 2)", "(2, 3)"),
        ({"H": np.ones((4, 3))}, "H", "(4, 2)", "(4, 3)"),
    ],
)
def test_shape_errors_name_the_matrix(kwargs, name, expected, found):
    operands = {"A": A, "B": B, "Q": Q, "R": R, "G": G1, "H": H}
    operands.update(kwargs)
    with pytest.raises(SynthesisError, match=_shape_message(name, expected, found)):
        design_odrc(
            operands["A"],
            operands["B"],
            operands["Q"],
            operands["R"],
            alpha=ALPHA,
            G=operands["G"],
            H=operands["H"],
        )


def test_regulator_output_shape_error():
    with pytest.raises(SynthesisError, match=_shape_message("C", "(any, 4)", "(1, 3)")):
        design_regulator(A, B, Q, R, alpha=ALPHA, G=G1, H=H, C=[[0.0, 0.0, 1.0]])


def test_non_finite_entries_are_rejected():
    A_bad = A.copy()
    A_bad[1, 2] = np.nan
    with pytest.raises(SynthesisError, match=r"A matrix has non-finite entries.*nan at \[1, 2\]"):
        design_lqr(A_bad, B, Q, R)
    with pytest.raises(SynthesisError, match=r"H matrix has non-finite entries.*inf"):
        design_odrc(A, B, Q, R, alpha=ALPHA, G=G1, H=np.full((4, 2), np.inf))


def test_missing_and_non_numeric_operands():
    with pytest.raises(SynthesisError, match=r"Q matrix is required; found None"):
        design_lqr(A, B, None, R)
    with pytest.raises(SynthesisError, match=r"R matrix must be a numeric array"):
        design_lqr(A, B, Q, "one")
    with pytest.raises(SynthesisError, match=r"B matrix must be real"):
        design_lqr(A, B * 1j, Q, R)


def test_q_must_be_symmetric_positive_semidefinite():
    Q_asym = np.eye(4)
    Q_asym[0, 1] = 0.5
    message = "Q matrix must be symmetric; found Q[0, 1] = 0.5"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        design_lqr(A, B, Q_asym, R)
    with pytest.raises(SynthesisError, match="Q matrix must be positive semidefinite; found eigenvalue -2 < 0"):
        design_lqr(A, B, np.diag([1.0, 1.0, -2.0, 1.0]), R)


@pytest.mark.parametrize(("R_bad", "shown"), [(0.0, "0"), (-1.5, "-1.5")])
def test_r_must_be_positive_definite(R_bad, shown):
    message = f"R matrix must be positive definite; found eigenvalue {shown} <= 0"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        design_lqr(A, B, Q, R_bad)


def test_uncontrollable_plant_reports_rank_and_mode():
    A_h, B_h, _ = _hidden_uncontrollable()
    message = (
        "(A, B) must be controllable (Lemma 1); the controllability matrix has rank 3, expected 4; uncontrollable eigenvalue(s) of A: [0.7]"
    )
    with pytest.raises(SynthesisError, match=re.escape(message)):
        design_lqr(A_h, B_h, Q, R, alpha=ALPHA)


def test_unstabilisable_for_the_stability_degree():
    # The uncontrolled mode at -0.2 is stable but not faster than -alpha = -0.5.
    A5 = scipy.linalg.block_diag(A, [[-0.2]])
    B5 = np.vstack([B, [[0.0]]])
    message = (
        "(A + alpha I, B) must be stabilisable for stability degree alpha = 0.5; expected "
        "every uncontrollable eigenvalue in Re < 0 but found [0.3]"
    )
    with pytest.raises(SynthesisError, match=re.escape(message)):
        design_lqr(A5, B5, np.eye(5), R, alpha=ALPHA, require_controllable=False)


def test_unobservable_imaginary_axis_mode_of_q_is_rejected():
    # Depth is an integrator (eigenvalue 0 of A) that nothing else sees; with alpha = 0 and no
    # depth weight the Riccati equation has no stabilising solution.
    Q_no_depth = np.diag([1.0, 1.0, 1.0, 0.0])
    message = "(A + alpha I, Q^(1/2)) has unobservable eigenvalue(s) on the imaginary axis"
    with pytest.raises(SynthesisError, match=re.escape(message) + r".*: \[0\]"):
        design_lqr(A, B, Q_no_depth, R, alpha=0.0)
    # With alpha > 0 the shifted mode is at +0.5, off the axis: allowed, and stabilised.
    design = design_lqr(A, B, Q_no_depth, R, alpha=ALPHA)
    assert np.max(design.closed_loop_eigenvalues.real) < -ALPHA


def test_unobservable_exosystem_is_reported():
    G_bad = np.diag([-1.0, -2.0])
    message = (
        "(G, H) must be observable for the disturbance observer; the observability matrix has "
        "rank 1, expected 2; unobservable eigenvalue(s) of G: [-2]"
    )
    with pytest.raises(SynthesisError, match=re.escape(message)):
        design_odrc(A, B, Q, R, alpha=ALPHA, G=G_bad, H=H)
    with pytest.raises(SynthesisError, match=re.escape("(A, C) must be observable")):
        check_observable(G_bad, H)


def test_sylvester_not_uniquely_solvable_reports_closest_pair():
    lqr = design_lqr(A, B, Q, R, alpha=ALPHA)
    # Put -(alpha + g) exactly on the real eigenvalue -2.89305 of A_a - S P.
    lam = lqr.closed_loop_eigenvalues[0].real + ALPHA
    g = -ALPHA - lam
    G_bad = np.array([[g, 1.0], [0.0, 1.0]])  # observable through H's first column
    message = (
        "eig(A_a - S P) and eig(-(alpha I + G)) must be disjoint for the Sylvester equation to "
        "have a unique solution; closest pair -2.89305 and -2.89305"
    )
    with pytest.raises(SynthesisError, match=re.escape(message)):
        design_odrc(A, B, Q, R, alpha=ALPHA, G=G_bad, H=H)


def test_transmission_zero_at_exosystem_eigenvalue_is_reported():
    zeros = control.zeros(control.ss(A, B, C_DEPTH, 0))
    zero = float(np.real(zeros[np.argmin(np.abs(zeros + 2.5))]))
    G_bad = np.array([[zero, 1.0], [0.0, -1.0]])
    message = "eigenvalue -2.54858 of G is a transmission zero of (A, B, C); rank [[A - lambda I, B], [C, 0]] is 4, expected 5"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        design_regulator(A, B, Q, R, alpha=ALPHA, G=G_bad, H=H, C=C_DEPTH)


def test_regulator_needs_enough_inputs():
    message = "expected C with at most 1 row(s) but found 2"
    with pytest.raises(SynthesisError, match=re.escape(message)):
        design_regulator(A, B, Q, R, alpha=ALPHA, G=G1, H=H, C=np.eye(4)[2:])


@pytest.mark.parametrize("alpha", [-0.1, np.nan, "fast"])
def test_alpha_must_be_a_non_negative_number(alpha):
    with pytest.raises(SynthesisError, match=r"alpha must be a (finite|real) number >= 0"):
        design_lqr(A, B, Q, R, alpha=alpha)


def test_g_and_h_together():
    with pytest.raises(SynthesisError, match=r"G and H must be given together"):
        design_lqr(A, B, Q, R, G=G1)


def test_residual_check_rejects_an_untrustworthy_solution():
    # No solver is exact: a zero tolerance must trip the residual check and name the equation.
    with pytest.raises(SynthesisError, match=r"Riccati equation .* relative residual .* exceeds"):
        design_lqr(A, B, Q, R, alpha=ALPHA, residual_tol=0.0)


def test_vector_helper_errors():
    with pytest.raises(SynthesisError, match=r"poles; expected 2 entries but found 3"):
        as_vector([1.0, 2.0, 3.0], "poles", length=2)
    with pytest.raises(SynthesisError, match=r"poles must be real"):
        as_vector([1j, -1j], "poles")
    np.testing.assert_array_equal(as_vector([1j, -1j], "poles", complex_allowed=True), [1j, -1j])
    assert as_matrix(2.0, "R").shape == (1, 1)
