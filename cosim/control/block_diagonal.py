r"""Block-diagonal exosystems: G = blockdiag(G_1, ..., G_m) with 2x2 blocks, one per wave component.

A sea of l components has 2 l states but only l blocks (``docs/method.md``), so everything the
design needs of G alone is a loop over 2x2 matrices instead of one dense computation on a
(2 l x 2 l) matrix: eigenvalues, the exact sampling e^{G h}, and (in :mod:`cosim.control.checks`,
:mod:`cosim.control.synthesis`, :mod:`cosim.control.observer`) observability, the Sylvester and
Francis equations, and the Kalman gain. Blocks are stored as an (m, 2, 2) array.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "BLOCK",
    "assemble",
    "block_columns",
    "block_eigenvalues",
    "block_exponentials",
    "diagonal_blocks",
]

#: The size of a diagonal block: one harmonic oscillator (v_j, v_j').
BLOCK = 2


def diagonal_blocks(G: Any) -> np.ndarray | None:
    """The (m, 2, 2) diagonal blocks of ``G`` if every entry outside them is exactly zero, else None.

    ``G`` must be square with an even size; a matrix with any nonzero entry coupling two blocks
    (or an odd size) has no such structure, and None tells the caller to use dense methods.
    """
    G = np.asarray(G, dtype=float)
    if G.ndim != 2 or G.shape[0] != G.shape[1] or G.shape[0] % BLOCK or G.shape[0] == 0:
        return None
    m = G.shape[0] // BLOCK
    tiles = G.reshape(m, BLOCK, m, BLOCK).transpose(0, 2, 1, 3)  # tiles[i, j] = block row i, column j
    diagonal = np.arange(m)
    blocks = tiles[diagonal, diagonal].copy()
    outside = tiles.copy()
    outside[diagonal, diagonal] = 0.0
    if np.any(outside != 0.0):
        return None
    return blocks


def assemble(blocks: Any) -> np.ndarray:
    """The dense ``blockdiag(blocks[0], ..., blocks[m - 1])``."""
    blocks = np.asarray(blocks)
    m = blocks.shape[0]
    dense = np.zeros((m * BLOCK, m * BLOCK), dtype=blocks.dtype)
    for k in range(BLOCK):
        for j in range(BLOCK):
            dense[np.arange(m) * BLOCK + k, np.arange(m) * BLOCK + j] = blocks[:, k, j]
    return dense


def block_columns(M: np.ndarray) -> np.ndarray:
    """The columns of ``M`` (p, 2 m) grouped by block: an (m, p, 2) array, ``[k] = M[:, 2k:2k+2]``."""
    p, n = M.shape
    return M.reshape(p, n // BLOCK, BLOCK).transpose(1, 0, 2)


def block_eigenvalues(blocks: np.ndarray) -> np.ndarray:
    """The eigenvalues of ``blockdiag(blocks)``, block by block: (m, 2) complex."""
    return np.linalg.eigvals(np.asarray(blocks, dtype=float))


def block_exponentials(blocks: np.ndarray, h: float) -> np.ndarray:
    r"""The blocks of :math:`e^{G h} = \operatorname{blockdiag}(e^{G_1 h}, \dots, e^{G_m h})`, (m, 2, 2).

    ``scipy.linalg.expm`` of the stacked blocks (Pade approximation with scaling and squaring,
    each block on its own), remembered by its inputs as every scipy.linalg result of the design
    is (:mod:`cosim.control.linalg`).
    """
    from cosim.control import linalg

    return linalg.expm(np.asarray(blocks, dtype=float) * h)


#: Exosystems of up to this many states are designed with the dense solvers, as they always were
#: (their designs stay the same bits); larger block-diagonal ones block by block.
DENSE_STATES = 32


def structured_blocks(G: Any) -> np.ndarray | None:
    """The diagonal blocks of ``G`` when it is block diagonal and larger than :data:`DENSE_STATES`,
    else None (the dense methods are used)."""
    G = np.asarray(G)
    if G.ndim != 2 or G.shape[0] <= DENSE_STATES:
        return None
    return diagonal_blocks(G)


def unobservable_modes(blocks: np.ndarray, C: np.ndarray | None = None, *, gram: np.ndarray | None = None, tol: float) -> np.ndarray:
    r"""The unobservable eigenvalues of (blockdiag(blocks), C), by the Popov-Belevitch-Hautus test.

    An eigenvalue lambda of A = blockdiag(A_1, ..., A_m) is unobservable when
    ``rank [A - lambda I; C] < n``. For a block A_k whose eigenvalue lambda no other block shares,
    A_j - lambda I is invertible for every other j, so a null vector of the stacked matrix lives in
    block k alone and the test is the (2 + p) x 2 matrix [A_k - lambda I; C_k]; blocks whose
    eigenvalues lie within a cluster distance of each other are tested together on their columns.
    A singular value at or below ``tol`` counts as zero. Complex eigenvalues are tested once per
    conjugate pair (A and C are real). Where the test finds a deficiency, the staircase of
    :func:`cosim.control.checks.controllable_subspace` on those few blocks alone gives the
    unobservable eigenvalues with their algebraic multiplicity, as the staircase on all of A would.

    Parameters
    ----------
    blocks
        (m, 2, 2) diagonal blocks of A.
    C
        (p, 2 m) output matrix; or, instead of it,
    gram
        the (2 m, 2 m) Gram matrix C^T C (e.g. a noise covariance W, for the modes W excites: the
        uncontrollable modes of (A^T, W^(1/2)) are the unobservable ones of (A, W^(1/2) transposed)).
        The test depends on C only through C^T C, so a factor of each block's part is used.
    tol
        Singular values at or below it count as zero.

    Returns
    -------
    numpy.ndarray
        The unobservable eigenvalues, each as often as its algebraic multiplicity in the
        unobservable subspace (empty when observable).
    """
    m = blocks.shape[0]
    if C is not None:
        columns = block_columns(np.asarray(C, dtype=float))  # (m, p, 2)

        def outputs(group: list[int]) -> np.ndarray:
            return np.hstack([columns[j] for j in group])

        alone_outputs = columns
    else:
        assert gram is not None
        gram = np.asarray(gram, dtype=float)

        def outputs(group: list[int]) -> np.ndarray:
            index = np.concatenate([np.arange(BLOCK * j, BLOCK * j + BLOCK) for j in group])
            return _factor(gram[np.ix_(index, index)])

        index = np.arange(m)[:, None] * BLOCK + np.arange(BLOCK)
        alone_outputs = _factor(gram[index[:, :, None], index[:, None, :]])
    values = block_eigenvalues(blocks)  # (m, 2)
    scale = max(1.0, float(np.max(np.abs(values))))
    cluster = 1e-6 * scale
    flat = values.ravel()
    # Which blocks share an eigenvalue (to the cluster distance) with another block: each block's
    # eigenvalues against all others', a chunk of blocks at a time.
    near = np.zeros(m, dtype=bool)
    for start in range(0, m, 256):
        chosen = np.arange(start, min(m, start + 256))
        distance = np.abs(values[chosen].reshape(-1)[:, None] - flat[None, :])
        own = chosen[:, None] * BLOCK + np.arange(BLOCK)  # (chunk, 2): a block's own eigenvalues
        distance[np.arange(chosen.size * BLOCK)[:, None], np.repeat(own, BLOCK, axis=0)] = np.inf
        near[chosen] = (distance <= cluster).reshape(chosen.size, -1).any(axis=1)
    found: list[complex] = []
    # Blocks alone with their eigenvalues: every (2 + p) x 2 test at once, at each distinct
    # eigenvalue of the block (a conjugate pair once, at its upper member; a double one once).
    alone = np.flatnonzero(~near)
    if alone.size:
        first, second = values[alone, 0], values[alone, 1]
        double = np.abs(first - second) <= cluster
        upper = np.where(first.imag >= second.imag, first, second)
        points = [np.where(double, 0.5 * (first + second), upper)]
        owners = [alone]
        distinct_real = ~double & (first.imag == 0.0) & (second.imag == 0.0)
        points.append(np.where(first.imag >= second.imag, second, first)[distinct_real])
        owners.append(alone[distinct_real])
        for lam, k in zip(points, owners):
            if not k.size:
                continue
            shifted = blocks[k].astype(complex) - lam[:, None, None] * np.eye(BLOCK)
            stacked = np.concatenate([shifted, alone_outputs[k].astype(complex)], axis=1)
            singular = np.linalg.svd(stacked, compute_uv=False)  # (count, 2)
            for value, block, deficient in zip(lam, k, np.any(singular <= tol, axis=1)):
                if deficient:
                    found += _unobservable_near(blocks, outputs, [int(block)], complex(value), tol=tol, cluster=cluster)
    # Blocks that share an eigenvalue: tested together at each of their eigenvalues.
    shared_blocks = np.flatnonzero(near)
    done: list[complex] = []
    for block in shared_blocks:
        for lam in values[block]:
            if lam.imag < 0.0 or any(abs(lam - d) <= cluster for d in done):
                continue
            done.append(complex(lam))
            group = [int(j) for j in shared_blocks if np.any(np.abs(values[j] - lam) <= cluster)]
            A = assemble(blocks[group]).astype(complex) - lam * np.eye(BLOCK * len(group))
            stacked = np.vstack([A, outputs(group).astype(complex)])
            if np.any(np.linalg.svd(stacked, compute_uv=False) <= tol):
                found += _unobservable_near(blocks, outputs, group, complex(lam), tol=tol, cluster=cluster)
    return np.array(found, dtype=complex)


def _factor(gram: np.ndarray) -> np.ndarray:
    """F with F^T F = gram for symmetric positive semidefinite matrices (stacked: (..., k, k))."""
    eigenvalues, vectors = np.linalg.eigh(0.5 * (gram + np.swapaxes(gram, -1, -2)))
    # Eigenvalues within rounding of zero are zero: their square roots (1e-8 for 1e-16) would look
    # like outputs that see the mode (as cosim.control.checks.square_root_factor drops them).
    floor = 10.0 * gram.shape[-1] * np.finfo(float).eps * np.max(np.abs(eigenvalues), axis=-1, keepdims=True)
    kept = np.where(eigenvalues > floor, eigenvalues, 0.0)
    return np.sqrt(kept)[..., :, None] * np.swapaxes(vectors, -1, -2)


def _unobservable_near(blocks: np.ndarray, outputs: Any, group: list[int], lam: complex, *, tol: float, cluster: float) -> list[complex]:
    """The unobservable eigenvalues at lambda (and its conjugate) of the blocks ``group`` alone, by
    the staircase of :func:`cosim.control.checks.controllable_subspace` on that small subsystem:
    the PBH test finds a deficient eigenvalue, the staircase counts its algebraic multiplicity
    (a Jordan block unobserved in both states is two states, one eigenvector)."""
    from cosim.control.checks import controllable_subspace

    _, unobservable = controllable_subspace(assemble(blocks[group]).T, outputs(group).T, tol=tol)
    near = (np.abs(unobservable - lam) <= cluster) | (np.abs(unobservable - np.conj(lam)) <= cluster)
    return [complex(value) for value in unobservable[near]]


def update_eigenvalues(blocks: np.ndarray, L: np.ndarray, H: np.ndarray, *, max_sweeps: int = 200) -> np.ndarray | None:
    r"""The eigenvalues of blockdiag(blocks) - L H (an observer's error dynamics), or None.

    In the blocks' eigenvectors, :math:`\Phi - L H = T (D - a b) T^{-1}` with D diagonal and a b
    of the rank r of H, so the eigenvalues are the n roots of

    .. math::

        p(z) = \prod_i (z - \mu_i) \det\left(I_r + \sum_i \frac{b_i a_i^T}{z - \mu_i}\right)

    (matrix determinant lemma), found all at once by the Aberth-Ehrlich iteration at O(n^2 r^2)
    per sweep, started from the first-order estimates mu_i - a_i^T b_i. The roots are checked by
    their sum, the trace of D - a b. None when a block is not diagonalisable (to working
    accuracy), or the iteration does not converge or fails the check: the caller then computes
    the eigenvalues of the dense matrix.
    """
    values, vectors = np.linalg.eig(np.asarray(blocks, dtype=float))
    if np.any(np.linalg.cond(vectors) > 1e8):
        return None
    U, s, Vt = np.linalg.svd(H, full_matrices=False)
    rank = int(np.sum(s > max(H.shape) * np.finfo(float).eps * s[0])) if s.size and s[0] > 0 else 0
    if rank == 0:
        return values.ravel()
    m = blocks.shape[0]
    left = np.linalg.inv(vectors)  # (m, 2, 2)
    a = np.einsum("kij,kju->kiu", left, (L @ U[:, :rank]).reshape(m, BLOCK, rank)).reshape(BLOCK * m, rank)
    b = np.einsum("skj,kji->ski", (s[:rank, None] * Vt[:rank]).reshape(rank, m, BLOCK), vectors).reshape(rank, BLOCK * m)
    mu = values.ravel()
    # First-order estimates mu_i - a_i^T b_i, but no farther from their pole than a quarter of
    # the distance to the next pole, so that no two starts coincide and each starts near its own.
    shift = np.einsum("iu,ui->i", a, b)
    gap = np.abs(mu[:, None] - mu[None, :])
    np.fill_diagonal(gap, np.inf)
    reach = 0.25 * np.min(gap, axis=1)
    z = mu - np.where(np.abs(shift) <= reach, shift, reach * np.exp(1j * np.angle(shift)))
    scale = max(1.0, float(np.max(np.abs(mu))))
    rng = np.random.default_rng(0)
    active = np.ones(z.size, dtype=bool)  # roots still moving; converged ones stay as the others'
    eye = np.eye(rank)
    for _ in range(max_sweeps):
        index = np.flatnonzero(active)
        if index.size == 0:
            break
        current = z[index]
        with np.errstate(all="ignore"):
            weights = 1.0 / (current[:, None] - mu[None, :])  # (roots, poles)
            F = eye + np.einsum("ki,si,iu->ksu", weights, b, a)
            dF = -np.einsum("ki,si,iu->ksu", weights**2, b, a)
            # p'/p = sum_i 1 / (z - mu_i) + tr(F^-1 F'); at an exact root F is singular and the
            # Newton step p / p' is zero.
            exact = np.linalg.det(F) == 0.0
            logarithmic = weights.sum(axis=1)
            logarithmic[~exact] += np.trace(np.linalg.solve(F[~exact], dF[~exact]), axis1=1, axis2=2)
            newton = np.where(exact, 0.0, 1.0 / logarithmic)
            others = 1.0 / (current[:, None] - z[None, :])
            others[np.arange(index.size), index] = 0.0
            step = newton / (1.0 - newton * others.sum(axis=1))
        bad = ~np.isfinite(step)
        # On a pole or on another root: move off it a little and go on.
        step[bad] = 1e-9 * scale * np.exp(2j * np.pi * rng.random(int(bad.sum())))
        z[index] = current - step
        active[index[~bad & (np.abs(step) <= 1e-15 * scale)]] = False
    else:
        return None
    trace = np.sum(mu) - np.sum(shift)
    if not np.all(np.isfinite(z)) or abs(np.sum(z) - trace) > 1e-9 * z.size * scale:
        return None
    return z


def multiply(blocks: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``blockdiag(blocks) @ X`` for X (2 m, k), at O(m k) cost."""
    m = blocks.shape[0]
    return np.einsum("kab,kbj->kaj", blocks, X.reshape(m, BLOCK, -1)).reshape(X.shape)


def sandwich(blocks: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``A X A^T`` for A = blockdiag(blocks) and X (2 m, 2 m)."""
    return multiply(blocks, multiply(blocks, X).T).T
