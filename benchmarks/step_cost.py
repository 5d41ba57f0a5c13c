"""Per-step cost of the closed-loop paper case (ODRC with observer, case 1), every loop in one run.

The same FMUs (AuvLinear, WaveExosystem) and the same scenario (scenarios/paper/
paper-case1-odrc.yaml, h = 0.01 s), stepped by:

  C floor       a bare C program making the master's FMI calls through the functions it looked up
                in the same FMU libraries (dlopen), the same law, the same recorded columns
                (c_floor.c, built here by c_floor.py);
  Python floor  a bare Python loop of the master's FMI calls through ctypes, control inline
                (floor_loop.py);
  cosim master  cosim.sim.master.Master, engine python and engine native (cosim/native/engine.c),
                its rows kept in memory; and engine native with its rows handed to a sink that
                keeps none (as a run streamed to a file, without the file), the C floor's match;
  libcosim      the exported SSP archive run inside libcosim, with and without a last-value
                observer, and the two FMUs in libcosim with the controller in Python through the
                override manipulator (libcosim_loops.py);
  container     FMPy's container FMU of plant, waves and the exported controller FMU, run by
                fmpy.simulate_fmu and by a bare doStep loop (container_loops.py).

Each cost is the slope between a short and a long run, so set-up (unzipping, instantiation,
initialisation) cancels. The long run of each loop is sized to last about --seconds (20 000 to
200 000 steps), from a first calibration pair of runs (3000 and 30000 steps), and the short run is
a tenth of it. The loops are
interleaved within each repeat, so they see the same machine load, and the best (least disturbed)
time of each size is kept, as timeit does: cost = (best long - best short) / (long - short). Every loop's pitch at t = 30 s (the calibration's
3000 steps) is compared with the native engine's: all of them run the same closed loop.

Usage: python benchmarks/step_cost.py [--seconds S] [--repeat R]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
from c_floor import CFloor, build_c_floor
from child_process import load_average
from container_loops import bare_loop, build_container, simulate_loop
from floor_loop import floor_loop
from libcosim_loops import manipulator_loop, ssp_loop
from paper_case import H, export_case, prepared_case

from cosim.sim.master import Master, RunResult
from cosim.sim.prepare import Prepared

#: A loop: steps -> (seconds, theta at t_N).
Loop = Callable[[int], tuple[float, float]]
PAPER_STEPS = 3000  # the paper's 30 s run
CALIBRATION_LONG = 30_000
#: The longest run: 200 000 recorded rows of the master are 22 MB. Much longer runs measure the
#: allocation and copying of a large in-memory recording more than the step (the native engine's
#: slope grows by about 0.1 us/step between 200 000 and 1 000 000 steps).
MAX_STEPS = 200_000
C_FLOOR = "C floor (dlopen, same calls, law and rows)"
FLOOR = "Python floor (bare ctypes FMI calls)"
PYTHON = "cosim master, engine python"
NATIVE = "cosim master, engine native"
NATIVE_STREAMED = "cosim master, engine native, to a sink"
SSP = "libcosim: exported SSP, simulate_until"
SSP_OBSERVED = "libcosim: exported SSP + last-value observer"
MANIPULATOR = "libcosim: 2 FMUs, Python control via override"
CONTAINER = "FMPy container FMU, simulate_fmu"
CONTAINER_BARE = "FMPy container FMU, bare doStep+getReal loop"
#: The rows of other projects' engines: a failure there is a finding to report, not a crash.
ELSEWHERE = (SSP, SSP_OBSERVED, MANIPULATOR, CONTAINER, CONTAINER_BARE)


class DroppedRows:
    """A sink that keeps no rows: the loop's own cost, as a run streamed to a file has it."""

    def write(self, rows: np.ndarray) -> None:
        pass


def master_run(prepared: Prepared, steps: int, engine: str, *, streamed: bool = False) -> RunResult:
    """A run of the master over ``steps`` steps, recording every step in memory (or, ``streamed``,
    handing the rows to a sink that keeps none)."""
    components, connections = prepared.loop.components(), prepared.loop.connections
    spec = prepared.scenario.master
    master = Master(
        components,
        connections,
        start=0.0,
        stop=steps * H,
        step=H,
        algorithm=spec.algorithm,
        divergence_limit=spec.divergence_limit,
        engine=engine,  # type: ignore[arg-type]
    )
    result = master.run(DroppedRows() if streamed else None)
    if result.status != "complete" or result.engine != engine:
        raise RuntimeError(f"engine {engine}: {result.status} on engine {result.engine} ({result.reason or result.engine_reason})")
    return result


def master_loop(prepared: Prepared, steps: int, *, engine: str, streamed: bool = False) -> tuple[float, float]:
    """Seconds for a master run of ``steps`` steps (set-up included; it cancels in the slope)."""
    began = time.perf_counter()
    result = master_run(prepared, steps, engine, streamed=streamed)
    elapsed = time.perf_counter() - began
    # A streamed run keeps no rows: its pitch at t_N is the plant's output in the master's vector.
    return elapsed, math.nan if streamed else float(result.column("plant.theta")[-1])


def same_bits(prepared: Prepared, c_floor: CFloor) -> tuple[bool, bool]:
    """Whether the python engine and the C floor record the same bits as the native engine over
    the paper's 30 s run (the C floor's rows are the master's columns in its order)."""
    python, native = master_run(prepared, PAPER_STEPS, "python"), master_run(prepared, PAPER_STEPS, "native")
    bits = native.data.view(np.uint64)
    floor = c_floor.rows(PAPER_STEPS)
    return (
        python.columns == native.columns and np.array_equal(python.data.view(np.uint64), bits),
        floor.shape == native.data.shape and np.array_equal(floor.view(np.uint64), bits),
    )


@dataclass
class Measured:
    """One loop's runs: the step counts of its pair, the times of each, its pitch at t = 30 s."""

    short: int
    long: int
    theta_30: float
    short_times: list[float] = field(default_factory=list)
    long_times: list[float] = field(default_factory=list)

    @property
    def cost(self) -> float:
        """Seconds per step: the slope between the best short and the best long run.

        The best of each size, not the best of the pairs' slopes: a loop whose speed jumps from
        run to run (libcosim's does) could otherwise pair a slow short run with a fast long one.
        """
        return (min(self.long_times) - min(self.short_times)) / (self.long - self.short)


def _long_run(cost: float, seconds: float) -> int:
    """Steps for a long run of about ``seconds``: 1, 2 or 5 times a power of ten, 20 000 to 200 000."""
    wanted = seconds / max(cost, 1e-9)
    nice = min((m * 10**e for e in range(4, 7) for m in (1, 2, 5)), key=lambda n: abs(math.log(n / wanted)))
    return max(20_000, min(MAX_STEPS, nice))


def calibrate(loop: Loop, seconds: float) -> Measured:
    """A first pair of runs: the loop's pitch at t = 30 s and the sizes of its measured pair."""
    t_short, theta_30 = loop(PAPER_STEPS)
    t_long, _ = loop(CALIBRATION_LONG)
    cost = (t_long - t_short) / (CALIBRATION_LONG - PAPER_STEPS)
    long = _long_run(cost if cost > 0 else t_long / CALIBRATION_LONG, seconds)
    return Measured(long // 10, long, theta_30)


def _pair(loop: Loop, m: Measured) -> None:
    m.short_times.append(loop(m.short)[0])
    m.long_times.append(loop(m.long)[0])


def measure(loops: dict[str, Loop | str], *, seconds: float, repeat: int) -> dict[str, Measured | str]:
    """``repeat`` pairs of runs of each loop, interleaved, after its calibration.

    A loop given as a string could not be set up: the string says why. An engine of another
    project that fails while it runs is reported the same way, in its row, and the others go on;
    a failure of the project's own loops ends the benchmark.
    """
    measured: dict[str, Measured | str] = {}
    for attempt in range(repeat + 1):  # attempt 0 calibrates
        for name, loop in loops.items():
            if isinstance(loop, str):
                measured[name] = loop
                continue
            m = measured.get(name)
            if isinstance(m, str):
                continue
            try:
                if m is None:
                    measured[name] = calibrate(loop, seconds)
                else:
                    _pair(loop, m)
            except Exception as error:
                if name not in ELSEWHERE:
                    raise
                measured[name] = f"failed in attempt {attempt}: {type(error).__name__}: {error}"
    return measured


def print_table(measured: dict[str, Measured | str], *, repeat: int, bits: tuple[bool, bool]) -> None:
    floor, c_floor, native, python = measured[FLOOR], measured[C_FLOOR], measured[NATIVE], measured[PYTHON]
    streamed = measured[NATIVE_STREAMED]
    assert isinstance(floor, Measured) and isinstance(c_floor, Measured) and isinstance(native, Measured)
    assert isinstance(python, Measured) and isinstance(streamed, Measured)
    print(
        f"closed-loop paper case 1 (ODRC + observer), h = {H} s; slope between the best of {repeat} short and of {repeat} long runs, interleaved"
    )
    print(f"{'loop':<46} {'steps':>15} {'us/step':>9} {'x C floor':>9} {'x Py floor':>10} {'x native':>9} {'|theta(30 s) - native|':>23}")
    for name, m in measured.items():
        if isinstance(m, str):
            print(f"{name:<46} {'not measured: ' + m}")
            continue
        difference = "" if math.isnan(m.theta_30) else f"{abs(m.theta_30 - native.theta_30):.1e}"
        print(
            f"{name:<46} {f'{m.short}/{m.long}':>15} {m.cost * 1e6:>9.3f} {m.cost / c_floor.cost:>9.3f} "
            f"{m.cost / floor.cost:>10.3f} {m.cost / native.cost:>9.2f} {difference:>23}"
        )
    ratio = streamed.cost / c_floor.cost
    print(f"native, to a sink / C floor: {ratio:.2f}x (target <= 1.3x: {'met' if ratio <= 1.3 else 'MISSED'})")
    print(f"native / Python floor: {native.cost / floor.cost:.3f} (target <= 0.15)")
    print(f"python master / native: {python.cost / native.cost:.1f}x (target >= 10x)")
    for name in ELSEWHERE:
        m = measured[name]
        print(f"{name} / native: {m.cost / native.cost:.1f}x" if isinstance(m, Measured) else f"{name}: not measured")
    print(f"engines python and native, paper case 30 s: same bits: {'yes' if bits[0] else 'NO'}")
    print(f"C floor and engine native, paper case 30 s: same bits: {'yes' if bits[1] else 'NO'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=0.4, help="about how long each long run lasts (default 0.4)")
    parser.add_argument("--repeat", type=int, default=5, help="measured pairs per loop; the best is kept (default 5)")
    args = parser.parse_args()
    prepared = prepared_case()
    with tempfile.TemporaryDirectory(prefix="step-cost-") as folder:
        exports = export_case(Path(folder))
        c_floor = CFloor(prepared, build_c_floor(Path(folder)))
        loops: dict[str, Loop | str] = {
            C_FLOOR: c_floor,
            FLOOR: partial(floor_loop, prepared),
            PYTHON: partial(master_loop, prepared, engine="python"),
            NATIVE: partial(master_loop, prepared, engine="native"),
            NATIVE_STREAMED: partial(master_loop, prepared, engine="native", streamed=True),
            SSP: partial(ssp_loop, exports.ssp, observed=False),
            SSP_OBSERVED: partial(ssp_loop, exports.ssp, observed=True),
            MANIPULATOR: partial(manipulator_loop, prepared),
        }
        try:
            container = build_container(prepared, exports.controller, Path(folder))
            loops[CONTAINER], loops[CONTAINER_BARE] = partial(simulate_loop, container), partial(bare_loop, container)
        except Exception as error:  # FMPy's container is experimental: report why, measure the rest
            loops[CONTAINER] = loops[CONTAINER_BARE] = f"the container could not be built: {type(error).__name__}: {error}"
        load_before = load_average()
        bits = same_bits(prepared, c_floor)
        try:
            measured = measure(loops, seconds=args.seconds, repeat=args.repeat)
        finally:
            c_floor.close()
        load_after = load_average()
    print_table(measured, repeat=args.repeat, bits=bits)
    print(f"load average (1, 5, 15 min) before: {load_before}; after: {load_after}")


if __name__ == "__main__":
    main()
