"""The MPC's solver and its cost per step (docs/results.md, the saturation study).

1. Solve times per solver and horizon. The QPs are the MPC's own: recorded from closed-loop runs
   of the study's hardest cell (AuvNonlinear, Hs 3 m, 0.2374 rad fin, seed 1, 60 s), where the fin
   limit is active 70 % of the time, for each prediction and horizon. Each recorded QP is solved
   by every solver, started from the previous sample's solution shifted (as the controller does)
   where the solver takes a start: DAQP (dense dual active set, cosim/control/qp.py), OSQP
   (ADMM, sparse; eps 1e-7), quadprog (Goldfarb-Idnani), ProxQP (proxsuite, dense), PIQP
   (dense proximal interior point) and Clarabel (interior point). The time is the wall time of the
   whole call, set-up included, as the controller pays it at every sample. A solve fails when the
   solver says so, or its answer is more than 1e-6 outside a constraint, or its cost is above
   DAQP's by more than 1e-6 relative (DAQP's KKT residual is checked too).
2. Cost per step: the study's Hs 2 m cell, 120 s, the built-in clipped LQR (engine auto, which is
   the compiled loop) against the MPC (defaults; linear and nonlinear prediction), wall time of
   preparing and running each, in one run; also the LQR on the Python engine, which the MPC needs.

Usage: python benchmarks/mpc.py [--repeat 3] [--quick]
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from child_process import load_average
from mpc_loops import mpc_context, mpc_master, prepared_cell, run_builtin, run_mpc

import cosim.control.mpc as mpc_module
from cosim.control.mpc import make
from cosim.control.qp import QpProblem, kkt_residual, solve_qp

Solver = Callable[[QpProblem, np.ndarray | None], tuple[np.ndarray | None, str]]


def _stacked(problem: QpProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = problem.H.shape[0]
    C = np.vstack([np.eye(n), problem.A]) if problem.A.shape[0] else np.eye(n)
    return C, np.concatenate([problem.lower, problem.A_lower]), np.concatenate([problem.upper, problem.A_upper])


def daqp_solver(problem: QpProblem, warm: np.ndarray | None) -> tuple[np.ndarray | None, str]:
    solution = solve_qp(problem, warm_start=warm)
    return solution.x, solution.status


def osqp_solver(problem: QpProblem, warm: np.ndarray | None) -> tuple[np.ndarray | None, str]:
    import osqp
    from scipy import sparse

    C, lower, upper = _stacked(problem)
    solver = osqp.OSQP()
    solver.setup(
        sparse.csc_matrix(np.triu(problem.H)), problem.g, sparse.csc_matrix(C), lower, upper,
        verbose=False, eps_abs=1e-7, eps_rel=1e-7, polishing=False, max_iter=20000,
    )  # fmt: skip
    if warm is not None:
        solver.warm_start(x=warm)
    result = solver.solve()
    status = str(result.info.status)
    return (np.asarray(result.x) if status.lower().startswith("solved") else None), status


def quadprog_solver(problem: QpProblem, warm: np.ndarray | None) -> tuple[np.ndarray | None, str]:
    import quadprog

    C, lower, upper = _stacked(problem)
    # quadprog: min 1/2 x^T G x - a^T x  s.t.  C^T x >= b.
    try:
        x = quadprog.solve_qp(problem.H, -problem.g, np.vstack([C, -C]).T, np.concatenate([lower, -upper]), 0)[0]
    except ValueError as error:
        return None, str(error)
    return x, "solved"


def proxqp_solver(problem: QpProblem, warm: np.ndarray | None) -> tuple[np.ndarray | None, str]:
    import proxsuite

    C, lower, upper = _stacked(problem)
    result = proxsuite.proxqp.dense.solve(problem.H, problem.g, None, None, C, lower, upper, x=warm, eps_abs=1e-9)
    status = str(result.info.status)
    return (np.asarray(result.x) if status.endswith("SOLVED") else None), status


def piqp_solver(problem: QpProblem, warm: np.ndarray | None) -> tuple[np.ndarray | None, str]:
    import piqp

    solver = piqp.DenseSolver()
    rows = problem.A.shape[0]
    if rows:
        solver.setup(problem.H, problem.g, None, None, problem.A, problem.A_lower, problem.A_upper, problem.lower, problem.upper)
    else:
        solver.setup(problem.H, problem.g, None, None, None, None, None, problem.lower, problem.upper)
    status = solver.solve()
    return (np.asarray(solver.result.x) if status == piqp.PIQP_SOLVED else None), str(status)


def clarabel_solver(problem: QpProblem, warm: np.ndarray | None) -> tuple[np.ndarray | None, str]:
    import clarabel
    from scipy import sparse

    C, lower, upper = _stacked(problem)
    # A x + s = b, s >= 0:  C x <= upper and -C x <= -lower.
    A = sparse.csc_matrix(np.vstack([C, -C]))
    b = np.concatenate([upper, -lower])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix(np.triu(problem.H)), problem.g, A, b, [clarabel.NonnegativeConeT(A.shape[0])], settings
    )
    result = solver.solve()
    status = str(result.status)
    return (np.asarray(result.x) if status == "Solved" else None), status


SOLVERS: dict[str, Solver] = {
    "DAQP": daqp_solver,
    "OSQP": osqp_solver,
    "quadprog": quadprog_solver,
    "ProxQP": proxqp_solver,
    "PIQP": piqp_solver,
    "Clarabel": clarabel_solver,
}


def record_qps(prediction: str, horizon: int, sample_time: float, *, rate: float | None = None) -> list[QpProblem]:
    """The QPs the MPC solves in the study's Hs 3 m run (seed 1, 60 s)."""
    recorded: list[QpProblem] = []
    original = mpc_module.solve_qp

    def recording(problem: QpProblem, **options: Any) -> Any:
        recorded.append(problem)
        return original(problem, **options)

    mpc_module.solve_qp = recording  # type: ignore[assignment]
    try:
        prepared = prepared_cell(Hs=3.0, seed=1)
        controller = make(mpc_context(prepared), prediction=prediction, horizon=horizon, sample_time=sample_time, fin_rate_limit=rate)
        mpc_master(prepared, controller).run()
    finally:
        mpc_module.solve_qp = original  # type: ignore[assignment]
    return recorded


def _cost(problem: QpProblem, x: np.ndarray) -> float:
    return float(0.5 * x @ problem.H @ x + problem.g @ x)


def solve_table(problems: list[QpProblem], repeat: int) -> list[tuple[str, list[float], int, int, str]]:
    """Per solver: the best-of-``repeat`` time of each QP, failures, active constraints seen."""
    reference = [solve_qp(p) for p in problems]
    for p, r in zip(problems, reference):
        assert r.solved and r.x is not None and r.lam is not None and kkt_residual(p, r.x, r.lam) < 1e-8, "DAQP's reference"
    rows = []
    for name, solver in SOLVERS.items():
        times: list[float] = []
        failures = 0
        example = ""
        previous: np.ndarray | None = None
        for problem, ref in zip(problems, reference):
            warm = None if previous is None else np.append(previous[1:], previous[-1])
            best = np.inf
            x: np.ndarray | None = None
            for _ in range(repeat):
                began = time.perf_counter()
                x, status = solver(problem, warm)
                best = min(best, time.perf_counter() - began)
            times.append(best)
            C, lower, upper = _stacked(problem)
            assert ref.x is not None
            bad = x is None or not np.all(np.isfinite(x))
            if not bad:
                assert x is not None
                violation = max(float(np.max(C @ x - upper)), float(np.max(lower - C @ x)), 0.0)
                bad = violation > 1e-6 or _cost(problem, x) > _cost(problem, ref.x) + 1e-6 * max(abs(_cost(problem, ref.x)), 1.0)
            if bad:
                failures += 1
                example = example or (status if x is None else "inaccurate")
            previous = x if x is not None else ref.x
        active = int(
            np.median([np.sum(np.isclose(np.abs(r.x), problem.upper)) for r, problem in zip(reference, problems) if r.x is not None])
        )
        rows.append((name, times, failures, active, example))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="solves of each QP by each solver; the best counts")
    parser.add_argument("--quick", action="store_true", help="N = 50 linear only, and a 30 s cost run")
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    print(f"load average before: {load_average()}\n")
    cases = [("linear", 50, 0.1, None)]
    if not args.quick:
        cases = [
            ("linear", 25, 0.2, None),
            ("linear", 50, 0.1, None),
            ("linear", 100, 0.05, None),
            ("nonlinear", 25, 0.2, None),
            ("nonlinear", 50, 0.1, None),
            ("linear", 50, 0.1, 0.5),
        ]
    print("| QPs of | solver | median [us] | p99 [us] | max [us] | failed | of | bounds active (median) | first failure |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for prediction, horizon, sample_time, rate in cases:
        problems = record_qps(prediction, horizon, sample_time, rate=rate)
        label = f"{prediction}, N = {horizon}, Ts = {sample_time:g}" + (f", rate {rate:g} rad/s" if rate else "")
        for name, times, failures, active, example in solve_table(problems, args.repeat):
            us = np.asarray(times) * 1e6
            print(
                f"| {label} | {name} | {np.median(us):.0f} | {np.percentile(us, 99):.0f} | {us.max():.0f} | {failures} | {len(times)} | {active} | {example} |",
                flush=True,
            )
    stop = 30.0 if args.quick else 120.0
    print(f"\ncost of a {stop:g} s run (AuvNonlinear, Hs 2 m, seed 1), prepare + run, best of {args.repeat}\n")
    print("| controller | wall [s] | x LQR | per step [us] | RMS z [m] |")
    print("| --- | --- | --- | --- | --- |")
    steps = round(stop / 0.01)
    results: dict[str, tuple[float, float]] = {}
    variants: dict[str, Callable[[], Any]] = {
        "clipped LQR (engine auto: native)": lambda: run_builtin(prepared_cell(Hs=2.0, seed=1, stop=stop)),
        "clipped LQR (engine python)": lambda: run_builtin(_python_engine(prepared_cell(Hs=2.0, seed=1, stop=stop))),
        "MPC linear (defaults)": lambda: run_mpc(prepared_cell(Hs=2.0, seed=1, stop=stop), prediction="linear"),
        "MPC nonlinear (defaults)": lambda: run_mpc(prepared_cell(Hs=2.0, seed=1, stop=stop), prediction="nonlinear"),
    }
    for name, variant in variants.items():
        best, rms = np.inf, np.nan
        for _ in range(args.repeat):
            began = time.perf_counter()
            run = variant()
            best = min(best, time.perf_counter() - began)
            rms = run.rms_z
        results[name] = (best, rms)
    lqr = results["clipped LQR (engine auto: native)"][0]
    for name, (wall, rms) in results.items():
        print(f"| {name} | {wall:.3f} | {wall / lqr:.1f} | {wall / steps * 1e6:.1f} | {rms:.3f} |")
    print(f"\nload average after: {load_average()}")


def _python_engine(prepared: Any) -> Any:
    import dataclasses

    scenario = prepared.scenario
    master = dataclasses.replace(scenario.master, engine="python")
    prepared.scenario = dataclasses.replace(scenario, master=master)
    return prepared


if __name__ == "__main__":
    main()
