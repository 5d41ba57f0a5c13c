"""The result CSV's two formatters: polars' writer and Python's (cosim.sim.result_files).

Both write the same bytes (tests/test_csv_format.py); polars does it in compiled code, and is what
a run uses; Python's runs only where polars cannot (a process forked after polars was loaded, the
rows a crashed run's parent appends). The block is the long sea's (long_sea.py): 74 columns of
float64 from a normal distribution scaled by powers of ten from 1e-8 to 1e3 (shortest digits of
12 to 17), time first, as many rows as --rows. Each formatter writes it to memory (polars through
``csv_text``, the writer's path, header included) --repeat times;
the table shows the best time, the throughput, and the 263 MB of the long sea's full CSV at that
rate.

Usage: python benchmarks/csv_format.py [--rows N] [--repeat R]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from child_process import load_average

from cosim.sim import result_files

LONG_SEA_MB = 263.1


def _block(rows: int) -> tuple[list[str], np.ndarray]:
    rng = np.random.default_rng(7)
    values = rng.normal(size=(rows, 74)) * 10.0 ** rng.integers(-8, 4, size=(rows, 74))
    values[:, 0] = np.arange(rows) * 0.01
    return ["time", *(f"c{i}" for i in range(1, 74))], values


def _best(write: Callable[[], bytes], repeat: int) -> tuple[float, bytes]:
    times, text = [], b""
    for _ in range(repeat):
        began = time.perf_counter()
        text = write()
        times.append(time.perf_counter() - began)
    return min(times), text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=20_000, help="rows of the block (default 20000, 29 MB)")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions, the best is reported (default 3)")
    args = parser.parse_args()
    columns, values = _block(args.rows)
    print(f"load average (1, 5, 15 min) before: {load_average()}")
    assert not result_files._polars_forked
    polars, text = _best(lambda: result_files.csv_text(columns, values).encode(), args.repeat)
    python, same = _best(lambda: result_files.format_rows(values), args.repeat)
    assert text.split(b"\n", 1)[1] == same, "the two formatters differ"
    size = len(text)
    print(f"{args.rows} rows x {len(columns)} columns, {size / 1e6:.1f} MB of CSV, best of {args.repeat}")
    print("formatter              best [s]   MB/s   long sea's 263 MB [s]")
    for name, seconds in (("polars (a run)", polars), ("Python (after a fork)", python)):
        rate = size / 1e6 / seconds
        print(f"{name:<22} {seconds:8.3f} {rate:6.0f}   {LONG_SEA_MB / rate:8.1f}")
    print(f"load average (1, 5, 15 min) after: {load_average()}")


if __name__ == "__main__":
    main()
