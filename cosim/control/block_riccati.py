r"""The steady-state Kalman filter of a block-diagonal exosystem, without a dense Riccati solver.

The sampled exosystem of a sea is :math:`\Phi = \operatorname{blockdiag}(\Phi_1, \dots,
\Phi_m)` with 2x2 blocks; its measurement ``F = H xi`` has a handful of rows (a sea state's H has
rank one). The filter Riccati equation

.. math::

    \Sigma = \Phi \Sigma \Phi^T - \Phi \Sigma H^T (H \Sigma H^T + V)^{-1} H \Sigma \Phi^T + W

couples every block through H, so Sigma is dense: no block-by-block formula exists. A dense
solver (``scipy.linalg.solve_discrete_are``, a QZ on a 4 m x 4 m pencil) takes minutes at 256
components. :func:`solve_filter_riccati` solves the same equation by Newton's method (Hewer's
iteration) in which each step's Stein equation is solved through the structure:

1. Whitening and compression: with V = R R^T and the SVD R^-1 H = U_r S_r V_r^T of rank r, the
   output ``C = S_r V_r^T`` (r x n) with unit noise gives the same Sigma (the rest of the whitened
   F is noise independent of xi).
2. Newton: from a stabilising gain L_0, solve
   ``X - (Phi - L C) X (Phi - L C)^T = W + L L^T`` for X, take ``L <- Phi X C^T (C X C^T + I)^-1``,
   until L stops changing; Sigma is the last X.
3. The Stein equation in the unknown ``Y = X C^T`` (n x r) only: for blocks I != J,
   ``X_IJ - Phi_I X_IJ Phi_J^T = R_IJ(Y)`` with R affine in Y, solved by the 4 x 4 inverses of
   ``I - Phi_I (x) Phi_J`` computed once; the diagonal blocks, singular for undamped components
   (|eig| = 1), are eliminated locally: their three unknowns from the 3 + 2 r equations of the
   block (its own Stein equation and its rows of Y = X C^T). What remains is one dense linear
   system of r n unknowns per step, instead of the n^2 of X.

L_0 comes from a norm in which Phi does not grow: block by block, the invariant quadratic form
of an undamped block (Phi_k^T P_k Phi_k = P_k) or the Stein solution of a damped one; then
``L_0 = epsilon Phi P^-1 C^T`` makes ``Phi - L_0 C`` a contraction in that norm, strictly on every
observable mode. The caller checks the result by its residual in the original coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.control.block_diagonal import BLOCK

__all__ = ["solve_filter_riccati"]

#: Newton steps at most; from L_0 about 15 are needed, the last ones at the accuracy floor.
MAX_STEPS = 80
#: Relative change of the gain below which Newton has converged.
GAIN_RTOL = 1e-13

# Symmetric 2x2 matrices as 3-vectors [z00, z01, z11]; _SYM maps them to the 4 entries (row-major).
_SYM = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
_UNSYM = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.5, 0.0], [0.0, 0.0, 0.0, 1.0]])


def solve_filter_riccati(blocks: np.ndarray, H: np.ndarray, W: np.ndarray, V: np.ndarray) -> np.ndarray | None:
    """The stabilising Sigma of the filter Riccati equation for Phi = blockdiag(blocks).

    Parameters
    ----------
    blocks
        (m, 2, 2) diagonal blocks of Phi, every eigenvalue in |z| <= 1.
    H
        (p, 2 m) measurement matrix, (Phi, H) observable.
    W, V
        Process (2 m x 2 m, positive semidefinite) and measurement (p x p, positive definite)
        covariances.

    Returns
    -------
    numpy.ndarray or None
        Sigma (2 m x 2 m), or None where the method does not apply (a block growing or
        non-diagonalisable on the unit circle, two blocks whose Stein operator is singular, a
        block its outputs do not reach, or Newton not converging): the caller then uses the
        dense solver.
    """
    m = blocks.shape[0]
    n = BLOCK * m
    C = _whitened_output(H, V)
    r = C.shape[0]
    Cb = C.reshape(r, m, BLOCK).transpose(1, 0, 2)  # (m, r, 2): C_J = C[:, 2J:2J+2]
    norm = _contraction_norm(blocks)
    if norm is None:
        return None
    inverses = _stein_inverses(blocks)
    if inverses is None:
        return None
    local = _local_elimination(blocks, Cb)
    if local is None:
        return None
    Wb = W.reshape(m, BLOCK, m, BLOCK).transpose(0, 2, 1, 3)  # (m, m, 2, 2) blocks of W
    # The constant parts of the step's linear system (see _stein_in_y), each already multiplied
    # by N2_I, the part of the local elimination that acts on the rows of Y = X C^T.
    N2 = local[1][:, :, 3:].reshape(m, 2 * r, 2, r)
    P4 = np.einsum("ijabpq,jsb->ijaspq", inverses, Cb, optimize=True)  # (m, m, 2, r, 2, 2)
    # Laid out so that each step contracts them with the gain by one matrix product.
    N2P4 = np.einsum("itas,ijaspq->itpjq", N2, P4, optimize=True)  # (m, 2r, 2, m, 2)
    constants = _Constants(
        N2P2=np.ascontiguousarray(np.einsum("itpjq,jqc->itjcp", N2P4, blocks, optimize=True)).reshape(m, 2 * r * m * 2, 2),
        N2P3=np.ascontiguousarray(np.einsum("itpjq,ipc->itcjq", N2P4, blocks, optimize=True)).reshape(m * 2 * r * 2, m * 2),
        N2P4=N2P4.reshape(m * 2 * r * 2, m * 2),
        N2T0W=np.einsum("itpjq,ijpq->it", N2P4, Wb, optimize=True),
        W_own=Wb[np.arange(m), np.arange(m)].copy(),
    )
    gain = _initial_gain(blocks, C, norm)
    previous = np.inf
    stalled = 0
    for _ in range(MAX_STEPS):
        Y = _stein_in_y(blocks, Cb, gain, constants, local)
        if Y is None:
            return None
        M = np.einsum("ksc,kcu->su", Cb, Y)  # C Y = C X C^T (r x r)
        new = np.linalg.solve((M + np.eye(r)).T, np.einsum("kab,kbu->kau", blocks, Y).reshape(n, r).T).T.reshape(m, BLOCK, r)
        change = float(np.linalg.norm(new - gain) / max(np.linalg.norm(new), np.finfo(float).tiny))
        gain_used, gain = gain, new
        if not np.all(np.isfinite(new)):
            return None
        if change <= GAIN_RTOL:
            break
        stalled = stalled + 1 if change >= 0.5 * previous and change < 1e-8 else 0
        previous = change
        if stalled >= 3:  # at the accuracy floor: further steps only move rounding errors
            break
    else:
        return None
    # Sigma is the Stein solution X of the last step (for the gain that produced Y).
    return _stein_solution(blocks, Cb, Wb, gain_used, Y, inverses, local)


def _whitened_output(H: np.ndarray, V: np.ndarray) -> np.ndarray:
    """C (r x n) with unit measurement noise and the same Sigma: R^-1 H = U_r S_r V_r^T, C = S_r V_r^T."""
    R = np.linalg.cholesky(V)
    whitened = np.linalg.solve(R, H)
    _, s, Vt = np.linalg.svd(whitened, full_matrices=False)
    rank = int(np.sum(s > max(whitened.shape) * np.finfo(float).eps * s[0])) if s.size and s[0] > 0 else 0
    return s[:rank, None] * Vt[:rank]


def _contraction_norm(blocks: np.ndarray) -> np.ndarray | None:
    """P_k > 0 with Phi_k^T P_k Phi_k <= P_k for every block, or None if some block grows."""
    m = blocks.shape[0]
    values = np.linalg.eigvals(blocks)
    radius = np.abs(values)
    if np.any(radius > 1.0 + 1e-12):
        return None
    # The operator P -> P - Phi^T P Phi on symmetric 2x2 matrices, as 3 x 3.
    operator = _UNSYM @ (np.eye(4)[None] - np.einsum("kpa,kqb->kabpq", blocks, blocks).reshape(m, 4, 4)) @ _SYM
    norms = np.empty((m, 2, 2))
    for k in range(m):
        if np.all(radius[k] < 1.0 - 1e-9):  # damped: P = Phi^T P Phi + I
            p = np.linalg.solve(operator[k], np.array([1.0, 0.0, 1.0]))
        else:  # undamped: the invariant form, the null vector of the operator
            _, s, vt = np.linalg.svd(operator[k])
            if s[-1] > 1e-8 * max(1.0, s[0]) or s[-2] <= 1e-8 * max(1.0, s[0]):
                return None  # not one invariant form: a Jordan block or a mixed block
            p = vt[-1]
        P = (_SYM @ p).reshape(2, 2)
        if P[0, 0] < 0:
            P = -P
        if np.linalg.eigvalsh(P)[0] <= 1e-12 * np.abs(P).max():
            return None
        norms[k] = P
    return norms


def _stein_inverses(blocks: np.ndarray) -> np.ndarray | None:
    """(m, m, 2, 2, 2, 2): for I != J the inverse of Z -> Z - Phi_I Z Phi_J^T on 2x2 matrices
    (row-major), zero for I = J; None if one of them is singular (two blocks at reciprocal
    eigenvalues)."""
    m = blocks.shape[0]
    # The operator's eigenvalues are 1 - mu_I mu_J over the blocks' eigenvalues.
    values = np.linalg.eigvals(blocks)  # (m, 2)
    gaps = np.abs(1.0 - values[:, None, :, None] * values[None, :, None, :]).min(axis=(2, 3))
    np.fill_diagonal(gaps, np.inf)
    if np.any(gaps <= 1e-12):
        return None
    operators = np.eye(4)[None, None] - np.einsum("iap,jbq->ijabpq", blocks, blocks).reshape(m, m, 4, 4)
    operators[np.arange(m), np.arange(m)] = np.eye(4)
    inverses = np.linalg.inv(operators)
    inverses[np.arange(m), np.arange(m)] = 0.0
    return inverses.reshape(m, m, 2, 2, 2, 2)


def _local_elimination(blocks: np.ndarray, Cb: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Per block: A_I ((3 + 2 r) x 3), the equations in its diagonal block x = sym(X_II), and
    N_I (2 r x (3 + 2 r)) with N_I A_I = 0; None if some A_I has not full column rank."""
    m, r = Cb.shape[0], Cb.shape[1]
    stein = _UNSYM @ (np.eye(4)[None] - np.einsum("kap,kbq->kabpq", blocks, blocks).reshape(m, 4, 4)) @ _SYM  # (m, 3, 3)
    # x -> X_II C_I^T, row-major (a, s): sum_b X[a, b] C_I[s, b].
    unit = _SYM.reshape(2, 2, 3)  # X[a, b] per unit of x
    outputs = np.einsum("abx,ksb->kasx", unit, Cb).reshape(m, 2 * r, 3)
    A = np.concatenate([stein, outputs], axis=1)
    U, s, _ = np.linalg.svd(A, full_matrices=True)
    if np.any(s[:, -1] <= 1e-10 * s[:, 0]):
        return None
    return A, np.swapaxes(U[:, :, 3:], 1, 2)


def _initial_gain(blocks: np.ndarray, C: np.ndarray, norm: np.ndarray) -> np.ndarray:
    """L_0 = epsilon Phi P^-1 C^T, epsilon = 1 / lambda_max(C P^-1 C^T): a stabilising gain."""
    m, r = blocks.shape[0], C.shape[0]
    Cb = C.reshape(r, m, BLOCK).transpose(1, 2, 0)  # (m, 2, r) = C^T by blocks
    scaled = np.linalg.solve(norm, Cb)  # P^-1 C^T
    epsilon = 1.0 / float(np.linalg.eigvalsh(np.einsum("kbs,kbu->su", Cb, scaled))[-1])
    return epsilon * np.einsum("kab,kbu->kau", blocks, scaled)


@dataclass(frozen=True)
class _Constants:
    """What Newton's steps share: the maps of the Stein equation that do not depend on the gain."""

    N2P2: np.ndarray  # (m, 2r m 2, 2) from (i, t, j, c, p): Y_J -> T_I through -L_I Y_J^T Phi_J^T, before L_I
    N2P3: np.ndarray  # (m 2r 2, m 2) from (i, t, c, j, q): Y_I -> T_I through -Phi_I Y_I L_J^T, before L_J
    N2P4: np.ndarray  # (m 2r 2, m 2) from (i, t, p, j, q): the L_I M L_J^T and L L^T terms, before L
    N2T0W: np.ndarray  # (m, 2r): N2_I T_I of W alone
    W_own: np.ndarray  # (m, 2, 2): the diagonal blocks of W


def _stein_in_y(
    blocks: np.ndarray, Cb: np.ndarray, L: np.ndarray, c: _Constants, local: tuple[np.ndarray, np.ndarray]
) -> np.ndarray | None:
    r"""Y = X C^T (m, 2, r) of the Stein equation X - (Phi - L C) X (Phi - L C)^T = W + L L^T.

    With R(Y) = W + L L^T - L Y^T Phi^T - Phi Y L^T + L M L^T (M = C Y), the off-diagonal blocks
    are X_IJ = S_IJ^-1 R_IJ(Y), so T_I(Y) = sum_{J != I} X_IJ C_J^T is affine in Y; each block's
    own equations, [sym R_II(Y); vec(Y_I - T_I(Y))] = A_I sym(X_II), give with N_I A_I = 0 the
    2 r equations N_I [sym R_II(Y); vec(Y_I - T_I(Y))] = 0 of block I, r n in all.
    """
    m, r = Cb.shape[0], Cb.shape[1]
    size = 2 * r * m
    N = local[1]
    N3, N2 = N[:, :, :3], N[:, :, 3:]
    own = np.arange(m)
    flat_L = L.reshape(2 * m, r)
    rows = np.matmul(c.N2P2, L).reshape(m, 2 * r, m, 2 * r)  # -N2 T through Y_J
    # N2 Y_I, and -N2 T through Y_I.
    diagonal = N2 + (c.N2P3 @ flat_L).reshape(m, 2 * r, 2, r).reshape(m, 2 * r, 2 * r)
    # sym R_II through Y_I: -(L_I Y_I^T Phi_I^T + Phi_I Y_I L_I^T).
    d_own = -(np.einsum("ipu,iqc->ipqcu", L, blocks) + np.einsum("ipc,iqu->ipqcu", blocks, L)).reshape(m, 4, 2 * r)
    N3_sym = N3 @ _UNSYM  # (m, 2r, 4)
    diagonal += N3_sym @ d_own
    rows[own, :, own, :] += diagonal
    # Through M = C Y: -N2 T has N2G4 M, sym R_II has L_I M L_I^T; dM[u, v] / dY_K[c, v'] = C_K[u, c] delta(v, v').
    N2G4 = np.einsum("itpv,ipu->ituv", (c.N2P4 @ flat_L).reshape(m, 2 * r, 2, r), L)
    on_m = -N2G4 + np.einsum("ite,ieuv->ituv", N3_sym, np.einsum("ipu,iqv->ipquv", L, L).reshape(m, 4, r, r))
    rows += np.einsum("ituv,kuc->itkcv", on_m, Cb).reshape(m, 2 * r, m, 2 * r)
    R0 = c.W_own + np.einsum("ipu,iqu->ipq", L, L)
    constant = np.einsum("ite,ie->it", N3_sym, R0.reshape(m, 4)) - (c.N2T0W + np.einsum("ituu->it", N2G4))
    try:
        solution = np.linalg.solve(rows.reshape(size, size), -constant.reshape(size))
    except np.linalg.LinAlgError:
        return None
    return solution.reshape(m, 2, r)


def _stein_solution(
    blocks: np.ndarray,
    Cb: np.ndarray,
    Wb: np.ndarray,
    L: np.ndarray,
    Y: np.ndarray,
    inverses: np.ndarray,
    local: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    """X of the Stein equation from its Y: off-diagonal blocks through the 4 x 4 inverses, the
    diagonal ones from their local equations (least squares of the consistent system)."""
    m, r = Cb.shape[0], Cb.shape[1]
    A, _ = local
    M = np.einsum("ksc,kcu->su", Cb, Y)
    R = (
        Wb
        + np.einsum("ipu,jqu->ijpq", L, L)
        - np.einsum("ipu,jcu,jqc->ijpq", L, Y, blocks, optimize=True)
        - np.einsum("ipc,icu,jqu->ijpq", blocks, Y, L, optimize=True)
        + np.einsum("ipu,uv,jqv->ijpq", L, M, L, optimize=True)
    )
    X = np.einsum("ijabpq,ijpq->ijab", inverses, R, optimize=True)
    T = np.einsum("ijab,jsb->ias", X, Cb)  # diagonal blocks of X are still zero here
    own = np.arange(m)
    rhs = np.concatenate([np.einsum("xe,ie->ix", _UNSYM, R[own, own].reshape(m, 4)), (Y - T).reshape(m, 2 * r)], axis=1)
    x = np.einsum("kxe,ke->kx", np.linalg.pinv(A), rhs)
    X[own, own] = (_SYM @ x[:, :, None])[:, :, 0].reshape(m, 2, 2)
    dense = X.transpose(0, 2, 1, 3).reshape(BLOCK * m, BLOCK * m)
    return 0.5 * (dense + dense.T)
