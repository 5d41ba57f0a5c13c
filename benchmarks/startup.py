"""Start-up: the wall time of `cosim --help` and of `cosim run` of the paper case, as a user sees it.

Each command runs as a fresh process (child_process.py: bytecode caching on, as on a user's
machine), once to warm up, then --runs times; the table shows the median and the spread. Then one
more run of the paper case under ``python -X importtime`` shows where the start-up goes: the time
spent importing, the five largest imports the process makes at its top level (each with what it
imports in turn), the five packages whose modules took longest, and from the run's metadata the
time of the run itself. importtime's own bookkeeping makes that run a little slower than the timed
ones.

Usage: python benchmarks/startup.py [--runs N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

from child_process import COSIM, load_average, run_child
from paper_case import SCENARIO

TARGETS = {"cosim --help": 0.25, "cosim run paper-case1-odrc.yaml": 0.7}


def parse_importtime(report: str) -> list[tuple[int, int, int, str]]:
    """(depth, self us, cumulative us, module) of each line ``import time: self | cumulative | module``
    of a ``python -X importtime`` report; the module's indent (two spaces a level) is its depth."""
    found = []
    for line in report.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        own, cumulative, name = line[len("import time:") :].split("|")
        depth = (len(name) - len(name.lstrip(" ")) - 1) // 2
        found.append((depth, int(own), int(cumulative), name.strip()))
    return found


def largest_top_level(imports: list[tuple[int, int, int, str]], count: int) -> list[tuple[float, str]]:
    """The ``count`` largest imports the process made at its top level, cumulative seconds: they do
    not overlap (an import inside a function, made when it is first called, is top level too)."""
    return sorted(((c / 1e6, name) for depth, _, c, name in imports if depth == 0), reverse=True)[:count]


def largest_packages(imports: list[tuple[int, int, int, str]], count: int) -> list[tuple[float, str]]:
    """The ``count`` packages whose modules took longest to import, their self times summed."""
    totals: dict[str, int] = {}
    for _, own, _, name in imports:
        totals[name.split(".")[0]] = totals.get(name.split(".")[0], 0) + own
    return sorted(((t / 1e6, name) for name, t in totals.items()), reverse=True)[:count]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=10, help="timed runs of each command (default 10)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="startup-") as folder:
        csv = Path(folder) / "x.csv"
        commands = {
            "cosim --help": [str(COSIM), "--help"],
            "cosim run paper-case1-odrc.yaml": [str(COSIM), "run", str(SCENARIO), "-o", str(csv)],
        }
        load_before = load_average()
        for command in commands.values():
            run_child(command)  # warm-up
        seconds: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(args.runs):
            for name, command in commands.items():  # interleaved: both see the same load
                seconds[name].append(run_child(command).seconds)
        traced = run_child([sys.executable, "-X", "importtime", *commands["cosim run paper-case1-odrc.yaml"]])
        in_run = json.loads(csv.with_suffix(".json").read_text())["wall_time_s"]
        load_after = load_average()
    print(f"fresh processes, median of {args.runs} after one warm-up; PYTHONDONTWRITEBYTECODE unset")
    print(f"{'command':<34} {'median [s]':>10} {'min [s]':>8} {'max [s]':>8}  target")
    for name, found in seconds.items():
        median, target = statistics.median(found), TARGETS[name]
        verdict = "met" if median <= target else "MISSED"
        print(f"{name:<34} {median:>10.3f} {min(found):>8.3f} {max(found):>8.3f}  <= {target:g} s {verdict}")
    imports = parse_importtime(traced.stderr)
    total = sum(own for _, own, _, _ in imports) / 1e6
    print(
        f"`cosim run` under python -X importtime: {traced.seconds:.3f} s, of it {total:.3f} s importing "
        f"and {in_run:.3f} s running and writing the CSV (the run's metadata)"
    )
    print("  largest top-level imports (cumulative):")
    for seconds_taken, module in largest_top_level(imports, 5):
        print(f"    {seconds_taken:6.3f} s  {module}")
    print("  largest packages (self times of their modules summed):")
    for seconds_taken, package in largest_packages(imports, 5):
        print(f"    {seconds_taken:6.3f} s  {package}")
    print(f"load average (1, 5, 15 min) before: {load_before}; after: {load_after}")


if __name__ == "__main__":
    main()
