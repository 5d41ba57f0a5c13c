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
