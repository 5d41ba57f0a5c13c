"""Controller synthesis: LQR with prescribed stability degree, ODRC, exact output regulation.

Plant and exosystem (``docs/method.md``; the paper calls the exosystem state ``w``, we call it
``xi`` because ``w`` is the heave velocity)::

    x'  = A x + B u + H xi,        xi' = G xi,        F = H xi.

All three designs share the gain K of the alpha-shifted Riccati equation (paper Theorem 1)

.. math::

    A_a^T P + P A_a - P S P + Q = 0,\\qquad A_a = A + \\alpha I,\\quad S = B R^{-1} B^T,
    \\qquad K = R^{-1} B^T P,

whose stabilising solution places every eigenvalue of ``A - B K`` in ``Re < -alpha``. They
differ only in the feedforward gain ``K_xi`` of the one control law every design uses,

.. math::

    u = -K x - K_\\xi \\xi,

so one controller block serves every kind:

* ``"lqr"``: ``K_xi = 0`` (the paper's "LQR" baseline),
* ``"odrc"``: ``K_xi = R^-1 B^T P_xi`` from the Sylvester equation (paper eq. 11-12),
* ``"regulator"``: ``K_xi = -(Gamma + K Pi)`` from the Francis equations (exact depth
  regulation, which the LQ feedforward does not give).

Every solution is verified by its relative residual and the numbers are kept in
:attr:`Design.residuals` so that results files can show them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.control import linalg
from cosim.control.block_diagonal import block_columns, block_eigenvalues, structured_blocks
from cosim.control.checks import (
    as_matrix,
    as_scalar,
    check_controllable,
    check_disjoint_spectra,
    check_no_imaginary_axis_modes,
    check_observable,
    check_positive_definite,
    check_positive_semidefinite,
    check_stabilisable,
    format_complex,
    relative_residual,
    square_root_factor,
)
from cosim.errors import SynthesisError

__all__ = [
    "RESIDUAL_TOL",
    "Design",
    "design_lqr",
    "design_odrc",
    "design_regulator",
    "solve_francis",
]

#: Largest relative residual accepted for any equation solved here. Backward-stable solvers
#: reach about n eps (1e-15); 1e-9 leaves room for ill-conditioned but still usable designs and
#: catches solver failures, which show up as residuals of order one.
RESIDUAL_TOL = 1e-9


def _read_only(array: np.ndarray | None) -> np.ndarray | None:
    # A frozen dataclass does not stop writes into its arrays; a design shared between runs of a
    # batch must not be changed by one of them.
    if array is None:
        return None
    array = np.array(array)
    array.setflags(write=False)
    return array


def _plain(array: np.ndarray | None) -> list | None:
    return None if array is None else np.asarray(array, dtype=float).tolist()


# eq=False: the generated __eq__ would compare numpy arrays element-wise and fail on truth value.
@dataclass(frozen=True, eq=False)
class Design:
    """A synthesised controller ``u = -K x - K_xi xi``.

    Attributes
    ----------
    kind : str
        ``"odrc"``, ``"lqr"`` or ``"regulator"``.
    K : numpy.ndarray
        State feedback gain, shape (m, n).
    K_xi : numpy.ndarray
        Exosystem feedforward gain, shape (m, nxi); zeros for ``"lqr"`` (shape (m, 0) when no
        exosystem was given).
    P : numpy.ndarray
        Stabilising solution of the alpha-shifted Riccati equation, (n, n).
    P_xi : numpy.ndarray or None
        Sylvester solution (n, nxi), ``"odrc"`` only.
    Pi, Gamma : numpy.ndarray or None
        Francis solution (n, nxi) and (m, nxi), ``"regulator"`` only.
    alpha : float
        Prescribed stability degree: every eigenvalue of ``A - B K`` has ``Re < -alpha``.
    closed_loop_eigenvalues : numpy.ndarray
        eig(A - B K), sorted by real part.
    residuals : dict of str to float
        Relative residual of every equation solved (``"riccati"``, ``"sylvester"``,
        ``"francis"``, ``"francis_output"``).
    """

    kind: str
    K: np.ndarray
    K_xi: np.ndarray
    P: np.ndarray | None
    alpha: float
    closed_loop_eigenvalues: np.ndarray
    residuals: dict[str, float] = field(default_factory=dict)
    P_xi: np.ndarray | None = None
    Pi: np.ndarray | None = None
    Gamma: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("K", "K_xi", "P", "P_xi", "Pi", "Gamma", "closed_loop_eigenvalues"):
            object.__setattr__(self, name, _read_only(getattr(self, name)))
        object.__setattr__(self, "residuals", {k: float(v) for k, v in self.residuals.items()})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready plain data: nested lists of floats, eigenvalues as ``[re, im]`` pairs."""
        return {
            "kind": self.kind,
            "alpha": float(self.alpha),
            "K": _plain(self.K),
            "K_xi": _plain(self.K_xi),
            "P": _plain(self.P),
            "P_xi": _plain(self.P_xi),
            "Pi": _plain(self.Pi),
            "Gamma": _plain(self.Gamma),
            "closed_loop_eigenvalues": [[float(ev.real), float(ev.imag)] for ev in self.closed_loop_eigenvalues],
            "residuals": dict(self.residuals),
        }


# --- operand checks -------------------------------------------------------------------------


def _plant_operands(A: Any, B: Any, Q: Any, R: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    A = as_matrix(A, "A")
    n = A.shape[0]
    A = as_matrix(A, "A", shape=(n, n))
    B = as_matrix(B, "B", shape=(n, None))
    m = B.shape[1]
    if m == 0:
        raise SynthesisError("Incompatible dimensions of B matrix; expected at least one input column")
    Q = check_positive_semidefinite(as_matrix(Q, "Q", shape=(n, n)), "Q")
    R = check_positive_definite(as_matrix(R, "R", shape=(m, m)), "R")
    return A, B, Q, R


def _exosystem_operands(G: Any, H: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    G = as_matrix(G, "G")
    q = G.shape[0]
    G = as_matrix(G, "G", shape=(q, q))
    H = as_matrix(H, "H", shape=(n, q))
    return G, H


# --- equations ----------------------------------------------------------------------------


def _solve_riccati(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, alpha: float, *, require_controllable: bool, residual_tol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Solve the alpha-shifted ARE; return P, K, eig(A - B K) sorted, and the residual."""
    n = A.shape[0]
    A_a = A + alpha * np.eye(n)
    if require_controllable:
        check_controllable(A, B, reason=" (Lemma 1)")
    else:
        check_stabilisable(A_a, B, names=("A + alpha I", "B"), reason=f" for stability degree alpha = {alpha:g}")
    check_no_imaginary_axis_modes(
        A_a,
        square_root_factor(Q),
        names=("A + alpha I", "Q^(1/2)"),
        reason=" (the Riccati equation has no stabilising solution; weight those states in Q or change alpha)",
    )
    try:
        P = linalg.solve_continuous_are(A_a, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"Riccati equation A_a^T P + P A_a - P S P + Q = 0 failed: {exc}") from exc
    P = 0.5 * (P + P.T)
    S = B @ np.linalg.solve(R, B.T)
    residual = relative_residual(A_a.T @ P + P @ A_a - P @ S @ P + Q, A_a.T @ P, P @ A_a, P @ S @ P, Q)
    _check_residual("Riccati equation A_a^T P + P A_a - P S P + Q = 0", residual, residual_tol)
    K = np.linalg.solve(R, B.T @ P)
    eigenvalues = np.linalg.eigvals(A - B @ K)
    eigenvalues = eigenvalues[np.lexsort((eigenvalues.imag, eigenvalues.real))]
    worst = eigenvalues[np.argmax(eigenvalues.real)]
    if not worst.real < -alpha:
        raise SynthesisError(
            f"closed loop A - B K misses the stability degree: expected every eigenvalue in "
            f"Re < -alpha = {-alpha:g} but found {format_complex(worst)}"
        )
    return P, K, eigenvalues, residual


def _check_residual(equation: str, residual: float, tol: float) -> None:
    if not residual <= tol:
        raise SynthesisError(
            f"{equation}: relative residual {residual:.3e} exceeds {tol:.0e}; the solution cannot be trusted (ill-conditioned problem)"
        )


def solve_francis(
    A: Any, B: Any, C: Any, G: Any, H: Any, *, residual_tol: float = RESIDUAL_TOL
) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Solve the Francis regulator equations for Pi (n, nxi) and Gamma (m, nxi).

    .. math::

        \\Pi G = A \\Pi + B \\Gamma + H,\\qquad C \\Pi = 0,

    as one linear system in ``vec(Pi), vec(Gamma)`` (column-major ``vec``)::

        [ G^T (x) I_n - I_q (x) A   -I_q (x) B ] [vec Pi   ]   [vec H]
        [ I_q (x) C                  0         ] [vec Gamma] = [  0  ]

    The equations are solvable for every H if and only if, for every eigenvalue lambda of G,
    the Rosenbrock matrix ``[[A - lambda I, B], [C, 0]]`` has full row rank n + p, i.e. no
    eigenvalue of the exosystem is a transmission zero of (A, B, C). With more inputs than
    outputs the solution is not unique and the minimum-norm one is returned.

    Returns
    -------
    Pi, Gamma : numpy.ndarray
    residuals : dict
        ``"francis"``: relative residual of the first equation; ``"francis_output"``:
        ``||C Pi||_F / (||C||_F ||Pi||_F)``.

    Raises
    ------
    SynthesisError
        Naming the eigenvalue of G at which the rank condition fails.
    """
    A = as_matrix(A, "A")
    n = A.shape[0]
    A = as_matrix(A, "A", shape=(n, n))
    B = as_matrix(B, "B", shape=(n, None))
    C = as_matrix(C, "C", shape=(None, n))
    G, H = _exosystem_operands(G, H, n)
    m, p, q = B.shape[1], C.shape[0], G.shape[0]
    if p > m:
        raise SynthesisError(
            f"exact output regulation needs at least as many inputs as regulated outputs; expected C with at most {m} row(s) but found {p}"
        )
    rosenbrock_rows = n + p
    blocks = structured_blocks(G)
    eigenvalues = np.linalg.eigvals(G) if blocks is None else block_eigenvalues(blocks).ravel()
    lams = np.unique(np.round(eigenvalues, 12))
    rosenbrock = np.zeros((lams.size, n + p, n + m), dtype=complex)
    rosenbrock[:, :n, :n] = A[None, :, :] - lams[:, None, None] * np.eye(n)
    rosenbrock[:, :n, n:] = B
    rosenbrock[:, n:, :n] = C
    singular = np.linalg.svd(rosenbrock, compute_uv=False)
    # Near a transmission zero Pi grows like 1/sigma_min: below 1e-10 sigma_max the
    # "solution" is a gain nobody can use, so report it as the failure it nearly is.
    ranks = np.sum(singular > 1e-10 * singular[:, :1], axis=1)
    for lam, rank in zip(lams, ranks):
        if rank < rosenbrock_rows:
            raise SynthesisError(
                f"Francis regulator equations are not solvable: eigenvalue "
                f"{format_complex(lam)} of G is a transmission zero of (A, B, C); "
                f"rank [[A - lambda I, B], [C, 0]] is {int(rank)}, expected {rosenbrock_rows}"
            )
    if blocks is not None:
        Pi, Gamma = _francis_by_blocks(A, B, C, blocks, H)
        return Pi, Gamma, _francis_residuals(A, B, C, G, H, Pi, Gamma, residual_tol)
    I_n, I_q = np.eye(n), np.eye(q)
    system = np.block(
        [
            [np.kron(G.T, I_n) - np.kron(I_q, A), -np.kron(I_q, B)],
            [np.kron(I_q, C), np.zeros((q * p, q * m))],
        ]
    )
    rhs = np.concatenate([H.ravel(order="F"), np.zeros(q * p)])
    solution, *_ = np.linalg.lstsq(system, rhs, rcond=None)
    Pi = solution[: n * q].reshape((n, q), order="F")
    Gamma = solution[n * q :].reshape((m, q), order="F")
    return Pi, Gamma, _francis_residuals(A, B, C, G, H, Pi, Gamma, residual_tol)


def _francis_residuals(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, G: np.ndarray, H: np.ndarray, Pi: np.ndarray, Gamma: np.ndarray, tol: float
) -> dict[str, float]:
    residuals = {
        "francis": relative_residual(Pi @ G - A @ Pi - B @ Gamma - H, Pi @ G, A @ Pi, B @ Gamma, H),
        "francis_output": _scaled_norm(C @ Pi, float(np.linalg.norm(C) * np.linalg.norm(Pi))),
    }
    _check_residual("Francis equation Pi G = A Pi + B Gamma + H", residuals["francis"], tol)
    _check_residual("Francis equation C Pi = 0", residuals["francis_output"], tol)
    return residuals


def _francis_by_blocks(A: np.ndarray, B: np.ndarray, C: np.ndarray, blocks: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Francis equations for a block-diagonal G, block column by block column.

    The columns of block k decouple: ``Pi_k G_k = A Pi_k + B Gamma_k + H_k``, ``C Pi_k = 0``, the
    system of :func:`solve_francis` with G_k (2 x 2) for G; its minimum-norm solution for every
    block at once (the whole system is block diagonal, so its minimum-norm solution is the
    blocks' own).
    """
    n, m, p, l = A.shape[0], B.shape[1], C.shape[0], blocks.shape[0]
    eye_n, eye_2 = np.eye(n), np.eye(2)
    top_left = np.einsum("kji,ab->kiajb", blocks, eye_n).reshape(l, 2 * n, 2 * n) - np.kron(eye_2, A)[None]
    system = np.zeros((l, 2 * n + 2 * p, 2 * n + 2 * m))
    system[:, : 2 * n, : 2 * n] = top_left
    system[:, : 2 * n, 2 * n :] = -np.kron(eye_2, B)
    system[:, 2 * n :, : 2 * n] = np.kron(eye_2, C)
    rhs = np.zeros((l, 2 * n + 2 * p))
    rhs[:, : 2 * n] = block_columns(H).transpose(0, 2, 1).reshape(l, 2 * n)
    solution = np.einsum("kij,kj->ki", np.linalg.pinv(system), rhs)
    Pi = solution[:, : 2 * n].reshape(l, 2, n).transpose(2, 0, 1).reshape(n, 2 * l)
    Gamma = solution[:, 2 * n :].reshape(l, 2, m).transpose(2, 0, 1).reshape(m, 2 * l)
    return Pi, Gamma


def _scaled_norm(residual: np.ndarray, scale: float) -> float:
    norm = float(np.linalg.norm(residual))
    return norm / scale if scale > 0.0 else norm


def _sylvester_by_blocks(left: np.ndarray, right_blocks: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """X with ``left X + X blockdiag(right_blocks) = rhs``, block column by block column.

    With the right factor block diagonal, the columns of block k decouple:
    ``left X_k + X_k R_k = rhs_k`` for X_k (n x 2), which is the (2 n x 2 n) linear system
    ``(I_2 (x) left + R_k^T (x) I_n) vec(X_k) = vec(rhs_k)`` (column-major vec), solved for all
    blocks at once. The caller has checked that the spectra are disjoint, so each is regular.
    """
    n, m = left.shape[0], right_blocks.shape[0]
    eye_n = np.eye(n)
    systems = np.kron(np.eye(2), left)[None, :, :] + np.einsum("kji,ab->kiajb", right_blocks, eye_n).reshape(m, 2 * n, 2 * n)
    columns = block_columns(rhs)  # (m, n, 2)
    vectors = columns.transpose(0, 2, 1).reshape(m, 2 * n)  # column-major vec of each n x 2 block
    solved = np.linalg.solve(systems, vectors[:, :, None])[:, :, 0].reshape(m, 2, n)
    return solved.transpose(2, 0, 1).reshape(n, 2 * m)


# --- designs --------------------------------------------------------------------------------


def design_lqr(
    A: Any,
    B: Any,
    Q: Any,
    R: Any,
    *,
    alpha: float = 0.0,
    G: Any = None,
    H: Any = None,
    require_controllable: bool = True,
    residual_tol: float = RESIDUAL_TOL,
) -> Design:
    """LQR with prescribed stability degree alpha (no disturbance feedforward).

    Solves

    .. math::

        A_a^T P + P A_a - P S P + Q = 0,\\quad A_a = A + \\alpha I,\\quad S = B R^{-1} B^T,
        \\qquad K = R^{-1} B^T P,

    which minimises :math:`\\int_0^\\infty e^{2\\alpha t}(x^T Q x + u^T R u)\\,dt` and gives
    every eigenvalue of ``A - B K`` a real part below ``-alpha``.

    Parameters
    ----------
    A, B, Q, R
        Plant (n, n), (n, m); state weight (n, n) symmetric positive semidefinite; input weight
        (m, m) symmetric positive definite (a scalar is a (1, 1) matrix).
    alpha
        Stability degree, >= 0.
    G, H
        Optional exosystem (nxi, nxi) and disturbance input (n, nxi); only their size is used,
        to give ``K_xi = zeros((m, nxi))`` so the baseline plugs into the same controller.
    require_controllable
        Require (A, B) controllable (the paper's Lemma 1). If False, only stabilisability of
        (A + alpha I, B) is required.
    residual_tol
        Largest accepted relative residual.

    Returns
    -------
    Design
        ``kind="lqr"``.

    Raises
    ------
    SynthesisError
        Bad shapes or entries, Q not PSD, R not PD, (A, B) not controllable (not
        stabilisable), an unobservable mode of (A + alpha I, Q^(1/2)) on the imaginary axis,
        or a residual above ``residual_tol``.
    """
    A, B, Q, R = _plant_operands(A, B, Q, R)
    alpha = as_scalar(alpha, "alpha", inclusive=True)
    m = B.shape[1]
    if (G is None) != (H is None):
        raise SynthesisError("G and H must be given together (or neither)")
    q = 0
    if G is not None:
        G, H = _exosystem_operands(G, H, A.shape[0])
        q = G.shape[0]
    P, K, eigenvalues, residual = _solve_riccati(A, B, Q, R, alpha, require_controllable=require_controllable, residual_tol=residual_tol)
    return Design(
        kind="lqr", K=K, K_xi=np.zeros((m, q)), P=P, alpha=alpha, closed_loop_eigenvalues=eigenvalues, residuals={"riccati": residual}
    )


def design_odrc(
    A: Any, B: Any, Q: Any, R: Any, *, alpha: float, G: Any, H: Any, require_controllable: bool = True, residual_tol: float = RESIDUAL_TOL
) -> Design:
    """Optimal disturbance rejection control (paper Theorem 1, eq. 10-12).

    K comes from the alpha-shifted Riccati equation of :func:`design_lqr`; the feedforward
    from the Sylvester equation

    .. math::

        (A_a^T - P S) P_\\xi + P_\\xi (\\alpha I + G) = -P H,\\qquad
        K_\\xi = R^{-1} B^T P_\\xi,

    and the control is ``u = -R^-1 B^T (P x + P_xi xi) = -K x - K_xi xi``. The Sylvester
    equation has a unique solution if and only if eig(A_a - S P) and eig(-(alpha I + G)) are
    disjoint.

    With alpha > 0 the feedforward is optimal for the e^{2 alpha t}-weighted cost, not for the
    steady-state average cost; with alpha = 0 it minimises the average cost. It does not give
    zero steady depth error; use :func:`design_regulator` for that.

    Parameters
    ----------
    A, B, Q, R
        As in :func:`design_lqr`.
    alpha
        Stability degree, >= 0.
    G, H
        Exosystem ``xi' = G xi`` (nxi, nxi) and disturbance input ``F = H xi`` (n, nxi).
        (G, H) must be observable, since the feedforward runs on an observer's estimate.
    require_controllable, residual_tol
        As in :func:`design_lqr`.

    Returns
    -------
    Design
        ``kind="odrc"`` with ``P_xi`` and residuals ``"riccati"``, ``"sylvester"``.

    Raises
    ------
    SynthesisError
        Any failure of :func:`design_lqr`, (G, H) unobservable (naming the unobservable
        eigenvalue), the two spectra not disjoint (naming the closest pair), or a residual
        above ``residual_tol``.
    """
    A, B, Q, R = _plant_operands(A, B, Q, R)
    alpha = as_scalar(alpha, "alpha", inclusive=True)
    n = A.shape[0]
    G, H = _exosystem_operands(G, H, n)
    q = G.shape[0]
    check_observable(G, H, names=("G", "H"), reason=" for the disturbance observer")
    P, K, eigenvalues, riccati = _solve_riccati(A, B, Q, R, alpha, require_controllable=require_controllable, residual_tol=residual_tol)
    S = B @ np.linalg.solve(R, B.T)
    left = (A + alpha * np.eye(n)).T - P @ S
    right = alpha * np.eye(q) + G
    blocks = structured_blocks(G)
    check_disjoint_spectra(
        np.linalg.eigvals(left),
        np.linalg.eigvals(-right) if blocks is None else -(alpha + block_eigenvalues(blocks).ravel()),
        names=("A_a - S P", "-(alpha I + G)"),
        reason=" for the Sylvester equation to have a unique solution",
    )
    if blocks is None:
        P_xi = linalg.solve_sylvester(left, right, -P @ H)
    else:
        P_xi = _sylvester_by_blocks(left, alpha * np.eye(2) + blocks, -P @ H)
    sylvester = relative_residual(left @ P_xi + P_xi @ right + P @ H, left @ P_xi, P_xi @ right, P @ H)
    _check_residual(
        "Sylvester equation (A_a^T - P S) P_xi + P_xi (alpha I + G) = -P H",
        sylvester,
        residual_tol,
    )
    K_xi = np.linalg.solve(R, B.T @ P_xi)
    return Design(
        kind="odrc",
        K=K,
        K_xi=K_xi,
        P=P,
        P_xi=P_xi,
        alpha=alpha,
        closed_loop_eigenvalues=eigenvalues,
        residuals={"riccati": riccati, "sylvester": sylvester},
    )


def design_regulator(
    A: Any,
    B: Any,
    Q: Any,
    R: Any,
    *,
    alpha: float,
    G: Any,
    H: Any,
    C: Any,
    require_controllable: bool = True,
    residual_tol: float = RESIDUAL_TOL,
) -> Design:
    """Exact output regulation of ``y = C x`` (e.g. depth, ``C = [0, 0, 0, 1]``).

    Solves the Francis equations (:func:`solve_francis`)

    .. math::

        \\Pi G = A \\Pi + B \\Gamma + H,\\qquad C \\Pi = 0,

    and uses K of the alpha-shifted Riccati equation. With ``e = x - Pi xi`` the control

    .. math::

        u = -K x + (\\Gamma + K \\Pi)\\,\\xi = -K x - K_\\xi \\xi,
        \\qquad K_\\xi = -(\\Gamma + K \\Pi),

    gives ``e' = (A - B K) e``, so ``x -> Pi xi`` and ``y = C x -> C Pi xi = 0``.

    Parameters
    ----------
    A, B, Q, R, alpha
        As in :func:`design_lqr`.
    G, H
        Exosystem (nxi, nxi) and disturbance input (n, nxi). Observability of (G, H) is not
        required here (the ideal feedforward uses the true xi); the observer constructors
        check it.
    C
        Regulated output (p, n), p <= m.
    require_controllable, residual_tol
        As in :func:`design_lqr`.

    Returns
    -------
    Design
        ``kind="regulator"`` with ``Pi``, ``Gamma`` and residuals ``"riccati"``,
        ``"francis"``, ``"francis_output"``.

    Raises
    ------
    SynthesisError
        Any failure of :func:`design_lqr`, or of :func:`solve_francis` (naming the eigenvalue
        of G that is a transmission zero of (A, B, C)).
    """
    A, B, Q, R = _plant_operands(A, B, Q, R)
    alpha = as_scalar(alpha, "alpha", inclusive=True)
    Pi, Gamma, francis = solve_francis(A, B, C, G, H, residual_tol=residual_tol)
    P, K, eigenvalues, riccati = _solve_riccati(A, B, Q, R, alpha, require_controllable=require_controllable, residual_tol=residual_tol)
    return Design(
        kind="regulator",
        K=K,
        K_xi=-(Gamma + K @ Pi),
        P=P,
        Pi=Pi,
        Gamma=Gamma,
        alpha=alpha,
        closed_loop_eigenvalues=eigenvalues,
        residuals={"riccati": riccati, **francis},
    )
