"""A long sea through `cosim run`: 30 minutes of a 16-component JONSWAP sea at h = 0.01 s.

The issue's case: scenarios/sea-states/remus-jonswap-odrc.yaml with time.stop = 1800 and
disturbance.spectrum.components = 16 (180 000 steps), its copy written to a temporary folder with
its CSV there too. Four variants, each a fresh `cosim run` process (wall time and peak memory of
that process and the run's child, see child_process.py):

  full           every column recorded (states, fin, wave channels, exosystem and observer states);
  full, 120 min  the same sea four times as long (720 000 steps, a CSV of about 1 GB): memory
                 must not grow with the run (target: peak within 1.1x of the 30-min one);
  contract only  output.signals = the contract's columns (time, w, q, theta, z, delta_s, F_*);
  full, python   every column, with master.engine = python: what the compiled loop saves.

One warm-up run first (FMUs, the native library, bytecode caches), then the variants interleaved,
--repeat times each; the table shows the median wall time of the process and the largest peak,
and from each run's metadata the engine that ran and the run's own wall time (the loop with its
CSV written as it goes; the rest of the process is start-up and the metadata).

Each process is `cosim run` as the console script runs it (cosim.cli.main), with
cosim.waves.spectra.discretise_spectrum wrapped by a timer (TIMED_RUN below): the time the
equal-energy discretisation of the sea took inside that very run, and its share of the run's
wall time, are the last columns.

Usage: python benchmarks/long_sea.py [--repeat R]
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from child_process import ChildRun, load_average, run_child
from paper_case import ROOT

from cosim.contract import DISTURBANCES, FIN, STATES
from cosim.yaml_files import read_yaml

BASE = ROOT / "scenarios" / "sea-states" / "remus-jonswap-odrc.yaml"
# `cosim run ARGS` in this process, with the sea's discretisation timed; the seconds it took are
# written to the file named by the first argument.
TIMED_RUN = """
import sys, time
import cosim.waves.spectra as spectra
original, spent = spectra.discretise_spectrum, [0.0]
def timed(*args, **keywords):
    began = time.perf_counter()
    try:
        return original(*args, **keywords)
    finally:
        spent[0] += time.perf_counter() - began
spectra.discretise_spectrum = timed
import cosim.waves.sea_state as sea_state  # it imports the function by name: wrap it there too
sea_state.discretise_spectrum = timed
from cosim.cli import main
code = main(sys.argv[2:])
with open(sys.argv[1], "w") as out:
    out.write(repr(spent[0]))
sys.exit(code)
"""
STOP, COMPONENTS = 1800.0, 16
LONG = "full, 120 min"
CONTRACT = [*STATES, FIN, *DISTURBANCES]  # a list: yaml.safe_dump writes no tuples
#: Wall time [s] and peak memory [MB] targets; the 120-min run's is a ratio to the 30-min one's.
TARGETS = {"full": (3.0, 450.0), LONG: (None, None), "contract only": (2.0, None), "full, engine python": (None, None)}
LONG_MEMORY_RATIO = 1.1


def write_variants(folder: Path) -> dict[str, Path]:
    """The scenario files of the three variants, each writing its CSV into ``folder``."""
    base = read_yaml(BASE)
    base["time"]["stop"] = STOP
    base["disturbance"]["spectrum"]["components"] = COMPONENTS
    changes: dict[str, dict[str, Any]] = {
        "full": {},
        LONG: {"time": {"stop": 4 * STOP}},
        "contract only": {"output": {"signals": CONTRACT}},
        "full, engine python": {"master": {"engine": "python"}},
    }
    paths = {}
    for i, (name, change) in enumerate(changes.items()):
        document = copy.deepcopy(base)
        for section, values in change.items():
            document.setdefault(section, {}).update(values)
        document["output"]["csv"] = str(folder / f"variant{i}.csv")
        paths[name] = folder / f"variant{i}.yaml"
        paths[name].write_text(yaml.safe_dump(document, sort_keys=False))
    return paths


@dataclass(frozen=True)
class Written:
    """What a run wrote: its CSV's size and columns, and from its metadata the engine and the
    run's own wall time (the loop with the CSV written as it goes, without start-up)."""

    csv_mb: float
    columns: int
    engine: str
    run_seconds: float


def timed_run(scenario: Path, timing: Path) -> tuple[ChildRun, float]:
    """One `cosim run` in a fresh process, and the seconds its discretisation of the sea took."""
    run = run_child([sys.executable, "-c", TIMED_RUN, str(timing), "run", str(scenario)])
    return run, float(timing.read_text())


def written(csv: Path) -> Written:
    with csv.open() as opened:
        header = opened.readline()
    metadata = json.loads(csv.with_suffix(".json").read_text())
    columns = len(header.rstrip("\n").split(","))
    return Written(csv.stat().st_size / 1e6, columns, metadata["master"]["engine"], metadata["wall_time_s"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3, help="runs of each variant (default 3)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="long-sea-") as folder:
        variants = write_variants(Path(folder))
        load_before = load_average()
        timing = Path(folder) / "discretisation.txt"
        timed_run(variants["full"], timing)  # warm-up
        runs: dict[str, list[ChildRun]] = {name: [] for name in variants}
        outputs: dict[str, list[Written]] = {name: [] for name in variants}
        discretisation: dict[str, list[float]] = {name: [] for name in variants}
        for _ in range(args.repeat):
            for name, scenario in variants.items():
                run, seconds = timed_run(scenario, timing)
                runs[name].append(run)
                discretisation[name].append(seconds)
                outputs[name].append(written(Path(read_yaml(scenario)["output"]["csv"])))
        load_after = load_average()
    print(f"cosim run, JONSWAP sea of {COMPONENTS} components, {STOP:g} s at h = 0.01 s ({round(STOP / 0.01)} steps)")
    print(f"median of {args.repeat} fresh processes each, after one warm-up; PYTHONDONTWRITEBYTECODE unset")
    print(
        f"{'variant':<20} {'engine':>7} {'wall [s]':>9} {'each [s]':>16} {'in run [s]':>11} {'peak [MB]':>10} {'CSV [MB]':>9} {'columns':>8}"
        f" {'discretisation [ms]':>20} {'share':>6}  target"
    )
    for name, found in runs.items():
        wall = statistics.median(r.seconds for r in found)
        peak = max(r.peak_mb for r in found)
        last = outputs[name][-1]
        in_run = statistics.median(w.run_seconds for w in outputs[name])
        every = " ".join(f"{r.seconds:.2f}" for r in found)
        seconds_target, memory_target = TARGETS[name]
        # The share in each run (its own discretisation over its own wall time), the largest.
        share = max(d / r.seconds for d, r in zip(discretisation[name], found))
        spent = statistics.median(discretisation[name])
        verdicts = [f"discretisation <= 5 % {'met' if share <= 0.05 else 'MISSED'}"]
        if seconds_target is not None:
            verdicts.append(f"<= {seconds_target:g} s {'met' if wall <= seconds_target else 'MISSED'}")
        if memory_target is not None:
            verdicts.append(f"<= {memory_target:g} MB {'met' if peak <= memory_target else 'MISSED'}")
        if name == LONG:
            ratio = peak / max(r.peak_mb for r in runs["full"])
            verdicts.append(f"{ratio:.3f}x the 30-min peak, <= {LONG_MEMORY_RATIO:g}x {'met' if ratio <= LONG_MEMORY_RATIO else 'MISSED'}")
        print(
            f"{name:<20} {last.engine:>7} {wall:>9.2f} {every:>16} {in_run:>11.2f} {peak:>10.0f} {last.csv_mb:>9.1f} {last.columns:>8}"
            f" {spent * 1e3:>20.1f} {share:>6.1%}  " + ", ".join(verdicts)
        )
    print(f"load average (1, 5, 15 min) before: {load_before}; after: {load_after}")


if __name__ == "__main__":
    main()
