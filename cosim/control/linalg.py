"""The scipy.linalg solvers the design calls, remembered on disk by their exact inputs.

Importing scipy.linalg takes a quarter of a second, ten times the paper's whole co-simulation,
and a design asks it the same questions every time the same scenario runs. Each function here is
the scipy.linalg function of the same name, its result kept by :func:`cosim.cache.remembered_array`
(the exact bytes of the inputs, the numpy and scipy versions, the machine), so a result found again
is the same bits and a scenario run before imports no scipy at all. The design checks every
result with its own residual, found again or computed. Errors are scipy's, and nothing is kept.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.cache import remembered_array

__all__ = ["expm", "solve_continuous_are", "solve_discrete_are", "solve_sylvester"]


def _remembered(name: str, *arrays: Any) -> np.ndarray:
    inputs = [np.asarray(a, dtype=float) for a in arrays]

    def compute() -> np.ndarray:
        import scipy.linalg

        return np.asarray(getattr(scipy.linalg, name)(*inputs))

    return remembered_array(f"scipy.linalg.{name}", inputs, compute)


def expm(a: Any) -> np.ndarray:
    """``scipy.linalg.expm(a)``."""
    return _remembered("expm", a)


def solve_continuous_are(a: Any, b: Any, q: Any, r: Any) -> np.ndarray:
    """``scipy.linalg.solve_continuous_are(a, b, q, r)``: X with a^T X + X a - X b r^-1 b^T X + q = 0."""
    return _remembered("solve_continuous_are", a, b, q, r)


def solve_discrete_are(a: Any, b: Any, q: Any, r: Any) -> np.ndarray:
    """``scipy.linalg.solve_discrete_are(a, b, q, r)``: the stabilising X of the discrete Riccati equation."""
    return _remembered("solve_discrete_are", a, b, q, r)


def solve_sylvester(a: Any, b: Any, q: Any) -> np.ndarray:
    """``scipy.linalg.solve_sylvester(a, b, q)``: X with a X + X b = q."""
    return _remembered("solve_sylvester", a, b, q)
