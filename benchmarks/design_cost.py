"""Design time and accuracy of the ODRC and its Kalman observer on seas of 16 to 512 components.

The sea of long_sea.py (JONSWAP Hs 2 m, Tp 8 s, equal-energy bins over [0.3, 2.5] rad/s, the
long-wave force model, 10 m deep) and its design (REMUS at 1.54 m/s, Q = I, R = 1, alpha = 0.1,
Kalman observer with process noise 1e-6 and measurement noise 1e-10 at h = 0.01 s), for each size:

  odrc [s]      cosim.control.synthesis.design_odrc: Riccati, observability, Sylvester (per 2x2
                block beyond 32 states);
  kalman [s]    cosim.control.observer.discrete_kalman_observer: e^{G h}, checks, the Riccati
                equation (Newton on the block structure beyond 32 states, scipy's solver up to),
                the gain and the error dynamics' eigenvalues;
  residuals     the Sylvester equation's (from the design) and the Kalman Riccati equation's,
                recomputed here from its solution;
  vs dense      independent computations: scipy.linalg.solve_sylvester of the assembled
                matrices (P_xi, every size) and solve_discrete_are (the gain L, up to 64
                components: it takes minutes beyond), relative differences; numpy's eigenvalues
                of the dense Phi - L H against the observer's (largest distance after pairing,
                up to 256 components).

Each time is the best of --repeat calls in this process, after a warm-up that imports scipy.linalg,
with the disk memory of scipy results switched off (cosim.cache.computed_not_remembered), so every
call computes.

Usage: python benchmarks/design_cost.py [--repeat R]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.linalg
from child_process import load_average
from scipy.optimize import linear_sum_assignment

from cosim.cache import computed_not_remembered
from cosim.control.block_diagonal import block_exponentials, diagonal_blocks
from cosim.control.block_riccati import solve_filter_riccati
from cosim.control.observer import discrete_kalman_observer
from cosim.control.synthesis import design_odrc
from cosim.plant.design_models import remus_model
from cosim.waves.sea_state import exosystem_from_spectrum

COMPONENTS = (16, 64, 256, 512)
H_STEP, W_NOISE, V_NOISE, ALPHA = 0.01, 1e-6, 1e-10, 0.1


def sea(components: int) -> Any:
    spectrum = {"type": "jonswap", "Hs": 2.0, "Tp": 8.0, "components": components, "omega": [0.3, 2.5], "seed": 7}
    return exosystem_from_spectrum({**spectrum, "force_model": "long_wave"}, depth=10.0)


def best(call: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    seconds, result = np.inf, None
    for _ in range(repeat):
        began = time.perf_counter()
        result = call()
        seconds = min(seconds, time.perf_counter() - began)
    return seconds, result


def kalman_residual(Phi: np.ndarray, H: np.ndarray, Sigma: np.ndarray) -> float:
    n, p = Phi.shape[0], H.shape[0]
    W, V = W_NOISE * np.eye(n), V_NOISE * np.eye(p)
    innovation = H @ Sigma @ H.T + V
    L = np.linalg.solve(innovation, H @ Sigma @ Phi.T).T
    terms = (Phi @ Sigma @ Phi.T, L @ innovation @ L.T, W, Sigma)
    return float(np.linalg.norm(terms[0] - terms[1] + W - Sigma) / sum(np.linalg.norm(t) for t in terms))


def matched(found: np.ndarray, expected: np.ndarray) -> float:
    distance = np.abs(found[:, None] - expected[None, :])
    rows, cols = linear_sum_assignment(distance)
    return float(distance[rows, cols].max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3, help="calls of each design (default 3)")
    args = parser.parse_args()
    A, B = remus_model(u=1.54)
    Q, R = np.eye(4), np.eye(1)
    load_before = load_average()
    rows = []
    with computed_not_remembered():
        small = sea(4)
        design_odrc(A, B, Q, R, alpha=ALPHA, G=small.G, H=small.H)  # warm-up: imports scipy.linalg
        discrete_kalman_observer(small.G, small.H, h=H_STEP, process_noise=W_NOISE, measurement_noise=V_NOISE)
        for l in COMPONENTS:
            exo = sea(l)
            odrc_s, design = best(lambda exo=exo: design_odrc(A, B, Q, R, alpha=ALPHA, G=exo.G, H=exo.H), args.repeat)
            kalman_s, observer = best(
                lambda exo=exo: discrete_kalman_observer(exo.G, exo.H, h=H_STEP, process_noise=W_NOISE, measurement_noise=V_NOISE),
                args.repeat,
            )
            n = exo.n
            if n > 32:
                Sigma = solve_filter_riccati(
                    block_exponentials(diagonal_blocks(exo.G), H_STEP), exo.H, W_NOISE * np.eye(n), V_NOISE * np.eye(4)
                )
            else:
                Sigma = scipy.linalg.solve_discrete_are(observer.Phi.T, exo.H.T, W_NOISE * np.eye(n), V_NOISE * np.eye(4))
            row = {
                "l": l,
                "n": n,
                "odrc": odrc_s,
                "kalman": kalman_s,
                "sylvester": design.residuals["sylvester"],
                "riccati": kalman_residual(observer.Phi, exo.H, Sigma),
                "radius": float(np.max(np.abs(observer.eigenvalues))),
            }
            S = B @ np.linalg.solve(R, B.T)
            left = (A + ALPHA * np.eye(4)).T - design.P @ S
            P_xi = scipy.linalg.solve_sylvester(left, ALPHA * np.eye(n) + exo.G, -design.P @ exo.H)
            row["P_xi"] = float(np.abs(design.P_xi - P_xi).max() / np.abs(P_xi).max())
            if n <= 128:  # the dense Riccati solver takes minutes beyond
                dense = scipy.linalg.solve_discrete_are(observer.Phi.T, exo.H.T, W_NOISE * np.eye(n), V_NOISE * np.eye(4))
                L = np.linalg.solve(exo.H @ dense @ exo.H.T + V_NOISE * np.eye(4), exo.H @ dense @ observer.Phi.T).T
                row["L"] = float(np.linalg.norm(observer.L - L) / np.linalg.norm(L))
            if n <= 512:
                row["eig"] = matched(observer.eigenvalues, np.linalg.eigvals(observer.Phi_e))
            rows.append(row)
    load_after = load_average()
    print(f"ODRC and Kalman observer designs, REMUS at 1.54 m/s, long-wave JONSWAP sea 10 m deep, h = {H_STEP} s, best of {args.repeat}")
    print(
        f"{'components':>10} {'states':>6} {'odrc [s]':>9} {'kalman [s]':>11} {'total [s]':>10} {'Sylvester res':>14} "
        f"{'Riccati res':>12} {'max |eig|':>11}   vs dense: {'P_xi':>8} {'L':>8} {'eig':>8}"
    )
    for r in rows:
        dense = " ".join(f"{r[k]:>8.1e}" if k in r else f"{'-':>8}" for k in ("P_xi", "L", "eig"))
        print(
            f"{r['l']:>10} {r['n']:>6} {r['odrc']:>9.3f} {r['kalman']:>11.3f} {r['odrc'] + r['kalman']:>10.3f} "
            f"{r['sylvester']:>14.1e} {r['riccati']:>12.1e} {r['radius']:>11.8f}             {dense}"
        )
    print(f"load average (1, 5, 15 min) before: {load_before}; after: {load_after}")


if __name__ == "__main__":
    main()
