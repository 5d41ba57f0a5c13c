"""The MPC's quadratic programme and the solver that solves it (DAQP, a dual active-set solver).

The condensed MPC problem is a small dense QP with box and (with a fin-rate limit) band
constraints,

.. math::

    \\min_U \\tfrac12 U^T H U + g^T U \\quad\\text{s.t.}\\quad
    l \\le U \\le u,\\qquad l_A \\le A U \\le u_A,

which is what DAQP is made for: dense, few variables, warm-started from the previous active set.
The choice against OSQP, quadprog, ProxQP, PIQP and Clarabel is measured in ``benchmarks/mpc.py``
(``docs/results.md``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

__all__ = ["QpProblem", "QpSolution", "kkt_residual", "solve_qp"]

#: DAQP's exit flags that mean a solution (1: optimal; 2: optimal with soft constraints relaxed).
_SOLVED = (1, 2)
_FLAGS = {
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "not convex",
    -6: "initial working set overdetermined",
}


@dataclass(frozen=True)
class QpProblem:
    """``min 1/2 U^T H U + g^T U`` s.t. ``lower <= U <= upper`` and ``A_lower <= A U <= A_upper``
    (``A`` of zero rows: bounds only)."""

    H: np.ndarray
    g: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    A: np.ndarray
    A_lower: np.ndarray
    A_upper: np.ndarray


@dataclass(frozen=True)
class QpSolution:
    """A solve: ``x`` (None unless ``solved``), the multipliers ``lam`` of the bounds then of the
    rows of A (positive: upper active, negative: lower), the iterations, the wall time [s] and
    the solver's word on failure."""

    x: np.ndarray | None
    lam: np.ndarray | None
    solved: bool
    iterations: int
    seconds: float
    status: str


def solve_qp(problem: QpProblem, *, warm_start: np.ndarray | None = None, iteration_limit: int | None = None) -> QpSolution:
    """Solve the QP with DAQP, started from the active set of ``warm_start`` (a primal guess).

    ``iteration_limit`` caps the active-set iterations (DAQP's ``iter_limit``; default its own,
    1000): a solve that reaches it fails.
    """
    import daqp

    n = problem.H.shape[0]
    upper = np.concatenate([problem.upper, problem.A_upper])
    lower = np.concatenate([problem.lower, problem.A_lower])
    A = problem.A if problem.A.shape[0] else np.zeros((0, n))
    settings = {} if iteration_limit is None else {"iter_limit": int(iteration_limit)}
    began = time.perf_counter()
    if warm_start is not None:
        x, _, flag, info = daqp.solve(problem.H, problem.g, A, upper, lower, primal_start=warm_start, **settings)
    else:
        x, _, flag, info = daqp.solve(problem.H, problem.g, A, upper, lower, **settings)
    seconds = time.perf_counter() - began
    solved = flag in _SOLVED and np.all(np.isfinite(x))
    status = "solved" if solved else _FLAGS.get(int(flag), f"exit flag {flag}")
    return QpSolution(
        np.asarray(x, dtype=float) if solved else None,
        np.asarray(info["lam"], dtype=float) if solved else None,
        bool(solved),
        int(info["iterations"]),
        seconds,
        status,
    )


def kkt_residual(problem: QpProblem, x: np.ndarray, lam: np.ndarray) -> float:
    """The largest violation of the QP's optimality conditions at (x, lam), relative to the
    scale of ``H x`` and ``g``: stationarity ``H x + g + [I; A]^T lam = 0``, primal feasibility,
    the sign of each multiplier against its active side, and complementarity."""
    n = problem.H.shape[0]
    C = np.vstack([np.eye(n), problem.A]) if problem.A.shape[0] else np.eye(n)
    upper = np.concatenate([problem.upper, problem.A_upper])
    lower = np.concatenate([problem.lower, problem.A_lower])
    Cx = C @ x
    scale = max(float(np.max(np.abs(problem.H @ x))), float(np.max(np.abs(problem.g))), 1.0)
    stationarity = np.max(np.abs(problem.H @ x + problem.g + C.T @ lam)) / scale
    feasibility = max(float(np.max(Cx - upper)), float(np.max(lower - Cx)), 0.0)
    # lam > 0 only on an active upper side, lam < 0 only on an active lower side.
    slack = np.where(lam > 0, upper - Cx, np.where(lam < 0, Cx - lower, 0.0))
    complementarity = float(np.max(np.abs(lam) * np.abs(slack))) / scale if lam.size else 0.0
    return float(max(stationarity, feasibility, complementarity))
