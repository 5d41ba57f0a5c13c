"""Batch throughput: runs per second on the local process pool (1 and 2 workers) and on Dask.

The batch is the paper's case 1 (ODRC with the disturbance observer, 30 s at h = 0.01, 3000
steps) over N random wave phases (default 40 runs). Each executor is started and warmed up on a
batch of its own (one run per worker, so every worker has imported the package and loaded the
FMUs once); then the timed batch runs from scratch (``force``), through the same code as
``cosim batch``: expansion is done once beforehand, and the time covers running, writing each
run's CSV and JSON, and the summary. Start-up (pool or cluster, and the warm-up) is reported
beside it, not in it: a batch of thousands of runs pays it once.

Usage: python benchmarks/batch_throughput.py [--runs N] [--repeat R] [--stop SECONDS]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.batch.executors import default_workers
from cosim.batch.executors.dask import DaskExecutor
from cosim.batch.executors.local import LocalPool
from cosim.batch.loop import run_batch
from cosim.batch.runs import Batch, load_batch

BASE = ROOT / "scenarios" / "paper" / "paper-case1-odrc.yaml"


def make_batch(directory: Path, *, runs: int, stop: float, seed: int) -> Batch:
    """N paper runs with random wave phases, writing into ``directory / 'out'``."""
    path = directory / "batch.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "base": str(BASE),
                "set": {"time.stop": stop},
                "monte_carlo": {"runs": runs, "seed": seed, "draw": {"disturbance.xi0": {"phase": {"amplitude": 1.0, "omega": 1.0}}}},
                "output": {"dir": "out"},
            }
        )
    )
    return load_batch(path)


def into(batch: Batch, directory: Path) -> Batch:
    """The same runs writing into another directory (a fresh one per repetition)."""
    runs = [dataclasses.replace(r, csv=directory / r.csv.name) for r in batch.runs]
    return dataclasses.replace(batch, output_dir=directory, runs=runs)


def measure(label: str, make_executor, workers: int, batch: Batch, warmup: Batch, work: Path, repeat: int) -> dict:
    began = time.perf_counter()
    warmup = dataclasses.replace(warmup, runs=warmup.runs[: 2 * workers])  # two runs per worker
    with make_executor() as executor:
        run_batch(into(warmup, work / f"{label}-{workers}-warmup"), executor, force=True)
        startup = time.perf_counter() - began
        walls, per_run = [], []
        for i in range(repeat):
            t0 = time.perf_counter()
            outcome = run_batch(into(batch, work / f"{label}-{workers}-{i}"), executor, force=True)
            walls.append(time.perf_counter() - t0)
            if not outcome.ok:
                raise SystemExit(f"{label}: runs failed: {outcome.counts}")
            per_run += [r.wall_time_s for r in outcome.records.values()]
    wall = statistics.median(walls)
    return {
        "executor": label,
        "workers": workers,
        "startup_s": startup,
        "wall_s": wall,
        "runs_per_s": len(batch.runs) / wall,
        "run_s": statistics.median(per_run),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40, help="runs in the timed batch")
    parser.add_argument("--repeat", type=int, default=3, help="timed batches per executor (median)")
    parser.add_argument("--stop", type=float, default=30.0, help="simulated time of each run [s]")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="cosim-batch-bench-") as temp:
        work = Path(temp)
        (work / "timed").mkdir()
        (work / "warm").mkdir()
        batch = make_batch(work / "timed", runs=args.runs, stop=args.stop, seed=1)
        warmup = make_batch(work / "warm", runs=4, stop=args.stop, seed=2)
        rows = [
            measure("local pool", lambda: LocalPool(workers=1), 1, batch, warmup, work, args.repeat),
            measure("local pool", lambda: LocalPool(workers=2), 2, batch, warmup, work, args.repeat),
            measure("dask LocalCluster", lambda: DaskExecutor(local_workers=2), 2, batch, warmup, work, args.repeat),
        ]
    one = rows[0]["runs_per_s"]
    print(
        f"{args.runs} runs of paper case 1 (ODRC + observer), {args.stop:g} s at h = 0.01; "
        f"{default_workers()} cores; median of {args.repeat}\n"
    )
    print("| executor | workers | start-up + warm-up [s] | batch wall [s] | runs/s | vs 1 worker | one run in its worker [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        print(
            f"| {row['executor']} | {row['workers']} | {row['startup_s']:.2f} | {row['wall_s']:.2f} "
            f"| {row['runs_per_s']:.2f} | {row['runs_per_s'] / one:.2f}x | {row['run_s']:.3f} |"
        )
    local2, dask2 = rows[1]["runs_per_s"], rows[2]["runs_per_s"]
    # Two runs at once each take longer than one alone (shared caches, memory bandwidth, the
    # host): 2 t1 / t2 is what this machine allows; the rest is the pool's own cost.
    ceiling = 2 * rows[0]["run_s"] / rows[1]["run_s"]
    print(
        f"\nscaling 1 -> 2 workers: {local2 / one:.2f}x (target >= 1.8x); "
        f"this machine's ceiling 2 t1/t2 = {ceiling:.2f}x, so the pool reaches {100 * local2 / one / ceiling:.0f} % of it"
    )
    print(f"Dask vs local pool at 2 workers: {100 * (dask2 / local2 - 1):+.1f} % (target within 15 %)")


if __name__ == "__main__":
    main()
