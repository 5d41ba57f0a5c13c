"""Start-up: `cosim run` and `cosim validate` of the paper case against the import floor, as a user sees them.

The floor is ``python -c "import numpy, fmpy, yaml"``: the interpreter and the three packages no
run can do without. Each command runs as a fresh process (child_process.py: bytecode caching on,
as on a user's machine), once to warm up, then --runs times, all interleaved so that every
command sees the same load; the table shows the median, the spread, and the ratio of each median
to the floor's median (the targets: run <= 1.5x, validate <= 1.3x, --help <= 0.25 s). Then one
more run of each cosim command under ``python -X importtime`` shows where the start-up goes: the
time spent importing, the modules imported beyond the floor's (grouped by package), and for the
run, from its metadata, the time of the run itself. importtime's own bookkeeping makes those
runs a little slower than the timed ones.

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

FLOOR = 'python -c "import numpy, fmpy, yaml"'
RUN = "cosim run paper-case1-odrc.yaml"
VALIDATE = "cosim validate paper-case1-odrc.yaml"
HELP = "cosim --help"
#: The target of each command: a ratio to the floor's median, or seconds.
TARGETS: dict[str, tuple[str, float]] = {RUN: ("x", 1.5), VALIDATE: ("x", 1.3), HELP: ("s", 0.25)}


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


def beyond(imports: list[tuple[int, int, int, str]], floor: set[str], count: int) -> list[tuple[float, str, int]]:
    """The ``count`` packages whose modules, imported beyond the floor's, took longest: (seconds
    of their self times summed, package, modules)."""
    totals: dict[str, tuple[int, int]] = {}
    for _, own, _, name in imports:
        if name in floor:
            continue
        package = name.split(".")[0]
        spent, modules = totals.get(package, (0, 0))
        totals[package] = (spent + own, modules + 1)
    return sorted(((t / 1e6, name, n) for name, (t, n) in totals.items()), reverse=True)[:count]


def _importing(imports: list[tuple[int, int, int, str]]) -> float:
    return sum(own for _, own, _, _ in imports) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=10, help="timed runs of each command (default 10)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="startup-") as folder:
        csv = Path(folder) / "x.csv"
        commands = {
            FLOOR: [sys.executable, "-c", "import numpy, fmpy, yaml"],
            RUN: [str(COSIM), "run", str(SCENARIO), "-o", str(csv)],
            VALIDATE: [str(COSIM), "validate", str(SCENARIO)],
            HELP: [str(COSIM), "--help"],
        }
        load_before = load_average()
        for command in commands.values():
            run_child(command)  # warm-up
        seconds: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(args.runs):
            for name, command in commands.items():  # interleaved: all see the same load
                seconds[name].append(run_child(command).seconds)
        # The cosim commands as `python -X importtime -m cosim.cli ...`; a run's child inherits the
        # option, so its imports (the CSV writer's) are counted too.
        traced_commands = {
            FLOOR: [sys.executable, "-X", "importtime", *commands[FLOOR][1:]],
            RUN: [sys.executable, "-X", "importtime", "-m", "cosim.cli", *commands[RUN][1:]],
            VALIDATE: [sys.executable, "-X", "importtime", "-m", "cosim.cli", *commands[VALIDATE][1:]],
        }
        traced = {name: parse_importtime(run_child(command).stderr) for name, command in traced_commands.items()}
        in_run = json.loads(csv.with_suffix(".json").read_text())["wall_time_s"]
        load_after = load_average()
    floor = statistics.median(seconds[FLOOR])
    print(f"fresh processes, median of {args.runs} after one warm-up, interleaved; PYTHONDONTWRITEBYTECODE unset")
    print(f"{'command':<40} {'median [s]':>10} {'min [s]':>8} {'max [s]':>8} {'x floor':>8}  target")
    for name, found in seconds.items():
        median = statistics.median(found)
        kind, target = TARGETS.get(name, ("", 0.0))
        if kind == "x":
            verdict = f"<= {target:g}x {'met' if median / floor <= target else 'MISSED'}"
        elif kind == "s":
            verdict = f"<= {target:g} s {'met' if median <= target else 'MISSED'}"
        else:
            verdict = "the floor"
        print(f"{name:<40} {median:>10.3f} {min(found):>8.3f} {max(found):>8.3f} {median / floor:>8.2f}  {verdict}")
    floor_modules = {name for _, _, _, name in traced[FLOOR]}
    print(f"importing, under python -X importtime (self times summed): floor {_importing(traced[FLOOR]):.3f} s")
    for name in (RUN, VALIDATE):
        extra = sum(own for _, own, _, module in traced[name] if module not in floor_modules) / 1e6
        print(f"  {name}: {_importing(traced[name]):.3f} s, of it {extra:.3f} s in modules the floor does not import, most in:")
        for spent, package, modules in beyond(traced[name], floor_modules, 6):
            print(f"    {spent:6.3f} s  {package} ({modules} modules)")
    print(f"  the run itself (its metadata's wall_time_s: the loop, the CSV, the metrics): {in_run:.3f} s")
    print(f"load average (1, 5, 15 min) before: {load_before}; after: {load_after}")


if __name__ == "__main__":
    main()
