"""Batch validation: the time `cosim batch` (and `--dry-run`) takes before the first run starts.

The batch is the paper's case 1 (ODRC with the disturbance observer) against the LQR over N/2
random wave phases each, so N runs that share two designs. The time covers reading the batch
file, expanding it, validating and preparing every run (schema, consistency, controller and
observer design, FMUs located and hashed, plant map, result size) and the run ids: all of
``load_batch``. Start-up (imports) is not in it; the first repetition pays for building the FMUs
if they are not cached yet, so the best of the repetitions is reported.

Usage: python benchmarks/batch_validation.py [--runs N] [--repeat R]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.batch.runs import load_batch

BASE = ROOT / "scenarios" / "paper" / "paper-case1-odrc.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5000, help="runs in the batch (default 5000)")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions, the best is reported (default 3)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        path = Path(work) / "batch.yaml"
        batch = {
            "base": str(BASE),
            "sweep": {"controller.type": ["lqr", "odrc"]},
            "monte_carlo": {"runs": args.runs // 2, "seed": 1, "draw": {"disturbance.xi0": {"phase": {"amplitude": 1.0, "omega": 1.0}}}},
            "output": {"dir": "out"},
        }
        path.write_text(yaml.safe_dump(batch))
        times = []
        for _ in range(args.repeat):
            began = time.perf_counter()
            runs = len(load_batch(path).runs)
            times.append(time.perf_counter() - began)
    best = min(times)
    print(f"runs validated   {runs}")
    print(f"best of {args.repeat} [s]    {best:.2f}   ({1e3 * best / runs:.2f} ms per run; all: {', '.join(f'{t:.2f}' for t in times)})")


if __name__ == "__main__":
    main()
