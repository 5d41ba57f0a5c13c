"""Controllability of a pair (A, B) in numbers: the rank, the uncontrollable modes, the PBH margin.

For a pair estimated from an FMU by finite differences (:mod:`cosim.plant.linearize`) a yes/no
rank is not enough; the Popov-Belevitch-Hautus margin says how far from uncontrollable it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.control.checks import controllable_subspace, format_complex

__all__ = ["Controllability", "controllability"]


@dataclass(frozen=True)
class Controllability:
    """Controllability of (A, B): rank, uncontrollable modes, and the PBH margin.

    ``pbh_margin`` is ``min over eigenvalues lambda of A of sigma_min([A - lambda I, B])``: the
    Popov-Belevitch-Hautus test in numbers, zero exactly when a mode is uncontrollable, and a
    measure of how far from uncontrollable the pair is (compare it with the accuracy of A, B).
    """

    rank: int
    n: int
    uncontrollable: np.ndarray
    eigenvalues: np.ndarray
    pbh_margin: float
    pbh_eigenvalue: complex

    @property
    def controllable(self) -> bool:
        return self.rank == self.n

    def to_dict(self) -> dict[str, Any]:
        return {
            "controllable": self.controllable,
            "rank": self.rank,
            "n": self.n,
            "uncontrollable_eigenvalues": [[float(e.real), float(e.imag)] for e in self.uncontrollable],
            "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues],
            "pbh_margin": self.pbh_margin,
            "pbh_eigenvalue": [float(self.pbh_eigenvalue.real), float(self.pbh_eigenvalue.imag)],
        }

    def summary(self) -> str:
        """One line: ``controllable (rank 4 of 4), PBH margin 0.0123 at eigenvalue -1.2``."""
        margin = f"PBH margin {self.pbh_margin:.3g} at eigenvalue {format_complex(self.pbh_eigenvalue)}"
        if self.controllable:
            return f"controllable (rank {self.rank} of {self.n}), {margin}"
        modes = ", ".join(format_complex(e) for e in self.uncontrollable)
        return f"NOT controllable: rank {self.rank} of {self.n}, uncontrollable eigenvalue(s) {modes}"


def controllability(A: Any, B: Any, *, tol: float | None = None) -> Controllability:
    """Rank of the controllability matrix of (A, B), the uncontrollable modes and the PBH margin.

    The rank and the uncontrollable eigenvalues come from the orthogonal staircase of
    :func:`cosim.control.checks.controllable_subspace` (``tol`` as there: singular values at or
    below it count as zero). For a pair estimated by finite differences, pass a ``tol`` of the
    order of the estimation error, or read the PBH margin against it.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float)
    B = B.reshape(A.shape[0], -1) if B.ndim < 2 else B
    if A.shape[0] != A.shape[1] or B.shape[0] != A.shape[0]:
        raise ValueError(f"Incompatible dimensions of A and B; expected (n, n) and (n, m) but found {A.shape} and {B.shape}")
    rank, uncontrollable = controllable_subspace(A, B, tol=tol)
    eigenvalues = np.linalg.eigvals(A)
    n = A.shape[0]
    margins = [np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)[-1] for lam in eigenvalues]
    worst = int(np.argmin(margins)) if margins else 0
    return Controllability(
        rank=int(rank),
        n=n,
        uncontrollable=np.asarray(uncontrollable, dtype=complex),
        eigenvalues=eigenvalues.astype(complex),
        pbh_margin=float(margins[worst]) if margins else 0.0,
        pbh_eigenvalue=complex(eigenvalues[worst]) if margins else 0j,
    )
