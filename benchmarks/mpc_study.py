"""The saturation study's MPC tables (docs/results.md): clipped LQR against the constrained MPC
with linear and nonlinear prediction, five seeds per cell, mean / min / max of RMS z.

Cells (the setting of benchmarks/mpc_loops.py): AuvNonlinear with the 0.2374 rad fin at Hs 1, 2,
3 m; with a 0.4 rad fin (plant delta_max 0.4 too) at Hs 2 m; the exact linear plant at Hs 1 m.
``--sweep`` adds the horizon and sample-time sweep the defaults were chosen from (nonlinear
prediction, Hs 2 m). Prints markdown tables.

Usage: python benchmarks/mpc_study.py [--seeds 1 2 3 4 5] [--stop 60] [--sweep] [--quick]
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from child_process import load_average
from mpc_loops import Run, prepared_cell, run_builtin, run_mpc

CELLS: list[dict[str, Any]] = [
    {"plant": "AuvNonlinear", "Hs": 1.0, "limit": 0.2374},
    {"plant": "AuvNonlinear", "Hs": 2.0, "limit": 0.2374},
    {"plant": "AuvNonlinear", "Hs": 3.0, "limit": 0.2374},
    {"plant": "AuvNonlinear", "Hs": 2.0, "limit": 0.4},
    {"plant": "AuvLinear", "Hs": 1.0, "limit": 0.2374},
]

CONTROLLERS: dict[str, dict[str, Any] | None] = {
    "clipped LQR": None,
    "MPC linear": {"prediction": "linear"},
    "MPC nonlinear": {"prediction": "nonlinear"},
}

SWEEP = [(50, 0.1), (25, 0.2), (15, 0.2), (40, 0.2), (30, 0.1), (100, 0.05)]


def _us(seconds: Sequence[float], q: float) -> str:
    return f"{np.percentile(np.asarray(seconds), q) * 1e6:.0f}" if len(seconds) else "-"


def row(label: str, runs: list[Run]) -> str:
    rms = np.array([r.rms_z for r in runs])
    kept = [r for r in runs if not r.diverged]
    lost = len(runs) - len(kept)
    values = np.array([r.rms_z for r in kept]) if kept else np.array([np.nan])
    saturated = np.mean([r.saturated for r in runs])
    solves = [t for r in runs for t in r.solve_times]
    computes = [t for r in runs for t in r.compute_times]
    failures = sum(r.statistics.get("failures", 0) for r in runs)
    fallbacks = sum(r.statistics.get("fallbacks", 0) for r in runs)
    samples = sum(r.statistics.get("samples", 0) for r in runs)
    mean = f"{values.mean():.3f}" if lost == 0 else f"{values.mean():.3f} ({len(kept)} kept)"
    per_seed = " ".join(f"{v:.3f}" if np.isfinite(v) and v < 10 else "lost" for v in rms)
    solver = (
        f"{_us(solves, 50)} / {_us(solves, 99)} | {_us(computes, 50)} / {_us(computes, 99)} | {failures} | {fallbacks} of {samples}"
        if samples
        else "- | - | - | -"
    )
    return f"| {label} | {mean} | {np.nanmin(values):.3f} | {np.nanmax(values):.3f} | {lost} | {saturated:.2f} | {solver} | {per_seed} |"


HEADER = (
    "| cell, controller | RMS z mean [m] | min | max | seeds lost | fraction saturated | QP solve median / p99 [us] "
    "| whole sample median / p99 [us] | failed solves | fallbacks | RMS z per seed |\n"
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
)


def cell_runs(cell: dict[str, Any], seeds: Sequence[int], stop: float, parameters: dict[str, Any] | None) -> list[Run]:
    runs = []
    for seed in seeds:
        prepared = prepared_cell(**cell, seed=seed, stop=stop)
        runs.append(run_builtin(prepared) if parameters is None else run_mpc(prepared, **parameters))
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--stop", type=float, default=60.0)
    parser.add_argument("--sweep", action="store_true", help="also the horizon / sample-time sweep")
    parser.add_argument("--quick", action="store_true", help="only the Hs 2 m cell (a smoke run)")
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    print(f"load average before: {load_average()}")
    print(f"seeds {args.seeds}, {args.stop:g} s per run\n")
    print(HEADER)
    for cell in CELLS[1:2] if args.quick else CELLS:
        for name, parameters in CONTROLLERS.items():
            if cell["plant"] == "AuvLinear" and name == "MPC nonlinear":
                continue  # the nonlinear REMUS model is not this plant
            label = f"{cell['plant']} Hs {cell['Hs']:g}, limit {cell['limit']:g}: {name}"
            print(row(label, cell_runs(cell, args.seeds, args.stop, parameters)), flush=True)
    if args.sweep:
        print("\nhorizon and sample time (MPC nonlinear, AuvNonlinear Hs 2, limit 0.2374)\n")
        print(HEADER)
        cell = CELLS[1]
        for horizon, sample_time in SWEEP:
            parameters = {"prediction": "nonlinear", "horizon": horizon, "sample_time": sample_time}
            label = f"N = {horizon}, Ts = {sample_time:g} s ({horizon * sample_time:g} s ahead)"
            print(row(label, cell_runs(cell, args.seeds, args.stop, parameters)), flush=True)
    print(f"\nload average after: {load_average()}")


if __name__ == "__main__":
    main()
