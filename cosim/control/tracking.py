"""Depth commands and constant disturbances: the feedforward that tracks a reference and rejects a
constant force, and the integral action on the depth error (``docs/method.md``).

A reference held or ramped between the times of its schedule is, between two of them, the output
of the exosystem ``w_r' = S w_r``, ``w_r = [r, r']``, ``S = [[0, 1], [0, 0]]``, ``z_ref = [1, 0] w_r``;
a constant unmodelled force is the exosystem ``d' = 0`` entering the state derivative through E.
Each gets the steady-state feedforward of the Francis (regulator) equations,

.. math::

    \\Pi S = A \\Pi + B \\Gamma + E,\\qquad C \\Pi = C_r,
    \\qquad u = -K x + (\\Gamma + K \\Pi) w,

(E = 0, C_r = [1, 0] for the reference; S = 0, C_r = 0 for the constant force) which makes
``e = x - Pi w`` obey ``e' = (A - B K) e``: the depth follows ``z_ref`` (a step or a ramp) and a
constant force leaves no depth offset, exactly on the design model, for every state gain K that
stabilises it (lqr, odrc, regulator alike).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.contract import DEPTH_ROW
from cosim.control.checks import as_matrix, relative_residual
from cosim.errors import SynthesisError

__all__ = [
    "BIAS_INPUT",
    "REFERENCE_MODEL",
    "Feedforward",
    "bias_feedforward",
    "integral_model",
    "reference_feedforward",
    "steady_feedforward",
]

#: The reference exosystem S for [z_ref, z_ref'] (held or ramped between breakpoints).
REFERENCE_MODEL = np.array([[0.0, 1.0], [0.0, 0.0]])
#: How an unmodelled constant force and moment enter the state derivative [w', q', theta', z']:
#: a heave acceleration and a pitch acceleration.
BIAS_INPUT = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
#: Residual tolerance of the feedforward equations (relative).
RESIDUAL_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Feedforward:
    """A steady-state feedforward ``u_ff = -K_w w`` with ``K_w = -(Gamma + K Pi)`` and its residuals."""

    K_w: np.ndarray  # (1, r)
    Pi: np.ndarray  # (n, r)
    Gamma: np.ndarray  # (1, r)
    residual: float

    def to_dict(self) -> dict[str, Any]:
        return {"K_w": self.K_w.tolist(), "Pi": self.Pi.tolist(), "Gamma": self.Gamma.tolist(), "residual": self.residual}


def steady_feedforward(A: Any, B: Any, K: Any, *, S: Any, E: Any, C: Any, C_r: Any, what: str) -> Feedforward:
    """Solve ``Pi S = A Pi + B Gamma + E``, ``C Pi = C_r`` and return the feedforward gain.

    Solved as one linear system in ``vec(Pi), vec(Gamma)`` (column-major)::

        [ S^T (x) I_n - I_r (x) A   -I_r (x) B ] [vec Pi   ]   [vec E  ]
        [ I_r (x) C                  0         ] [vec Gamma] = [vec C_r]

    Raises
    ------
    SynthesisError
        The system is singular (an eigenvalue of S is a transmission zero of (A, B, C): the
        model cannot hold the output there), or the residual is above the tolerance; the
        message names ``what``.
    """
    A = as_matrix(A, "A")
    n = A.shape[0]
    B = as_matrix(B, "B", shape=(n, 1))
    K = as_matrix(K, "K", shape=(1, n))
    S = as_matrix(S, "S")
    r = S.shape[0]
    E = as_matrix(E, "E", shape=(n, r)) if np.ndim(E) == 2 else np.zeros((n, r))
    C = as_matrix(C, "C", shape=(1, n))
    C_r = as_matrix(C_r, "C_r", shape=(1, r))
    I_n, I_r = np.eye(n), np.eye(r)
    system = np.block([[np.kron(S.T, I_n) - np.kron(I_r, A), -np.kron(I_r, B)], [np.kron(I_r, C), np.zeros((r, r))]])
    rhs = np.concatenate([E.ravel(order="F"), C_r.ravel(order="F")])
    singular = np.linalg.svd(system, compute_uv=False)
    if singular[-1] <= 1e-10 * singular[0]:
        raise SynthesisError(
            f"{what}: the design model cannot hold the depth there (an eigenvalue of the reference model is a "
            f"transmission zero of (A, B, C)); the steady-state equations are singular"
        )
    solution = np.linalg.solve(system, rhs)
    Pi = solution[: n * r].reshape((n, r), order="F")
    Gamma = solution[n * r :].reshape((1, r), order="F")
    residual = max(
        relative_residual(Pi @ S - A @ Pi - B @ Gamma - E, Pi @ S, A @ Pi, B @ Gamma, E),
        relative_residual(C @ Pi - C_r, C @ Pi, C_r),
    )
    if not residual <= RESIDUAL_TOL:
        raise SynthesisError(f"{what}: residual {residual:.3g} of Pi S = A Pi + B Gamma + E, C Pi = C_r exceeds {RESIDUAL_TOL:g}")
    return Feedforward(-(Gamma + K @ Pi), Pi, Gamma, residual)


def reference_feedforward(A: Any, B: Any, K: Any) -> Feedforward:
    """The feedforward of a depth reference ``w_r = [z_ref, z_ref']``: ``u_ff = -K_w w_r`` makes the
    depth follow a step (held) or a ramp of ``z_ref`` with no steady error on the design model."""
    return steady_feedforward(A, B, K, S=REFERENCE_MODEL, E=None, C=np.array([DEPTH_ROW]), C_r=[[1.0, 0.0]], what="reference")


def bias_feedforward(A: Any, B: Any, K: Any, E: Any = BIAS_INPUT) -> Feedforward:
    """The feedforward of a constant force and moment ``d`` entering through ``E``: ``u_ff = -K_w d``
    leaves no steady depth offset on the design model."""
    E = np.asarray(E, dtype=float)
    return steady_feedforward(
        A, B, K, S=np.zeros((E.shape[1], E.shape[1])), E=E, C=np.array([DEPTH_ROW]), C_r=np.zeros((1, E.shape[1])), what="bias feedforward"
    )


def integral_model(A: Any, B: Any, Q: Any, *, weight: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The design model with the integral of the depth error as a fifth state, and its weight:

    .. math::

        \\begin{bmatrix} x \\\\ \\eta \\end{bmatrix}' =
        \\begin{bmatrix} A & 0 \\\\ C & 0 \\end{bmatrix}
        \\begin{bmatrix} x \\\\ \\eta \\end{bmatrix} + \\begin{bmatrix} B \\\\ 0 \\end{bmatrix} u,
        \\qquad \\eta = \\int (z - z_\\mathrm{ref})\\,dt,\\qquad Q_i = \\mathrm{diag}(Q, W).

    A design on it gives ``[K, k_i]``: ``u = -K x - k_i eta``.
    """
    A, B, Q = (np.asarray(M, dtype=float) for M in (A, B, Q))
    n = A.shape[0]
    A_i = np.zeros((n + 1, n + 1))
    A_i[:n, :n] = A
    A_i[n, :n] = DEPTH_ROW
    B_i = np.vstack([B, np.zeros((1, B.shape[1]))])
    Q_i = np.zeros((n + 1, n + 1))
    Q_i[:n, :n] = Q
    Q_i[n, n] = float(weight)
    return A_i, B_i, Q_i
