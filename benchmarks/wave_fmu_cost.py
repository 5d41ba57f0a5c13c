"""Cost per step of the wave FMUs against the size of the sea: 8, 16, 64, 256 and 512 components.

Each row is one sea (JONSWAP, Hs 2 m, Tp 9 s, equal-energy bins over [0.3, 2.5] rad/s, the paper's
gains, 5 m deep), its start values written as the workbench writes them
(:func:`cosim.sim.loop.wave_start_values`), run in one FMU instance through the FMU's own exported
``fmi2DoStep`` and ``fmi2GetReal`` as ctypes foreign functions (no FMPy wrapper per call), at h =
0.01 s:

  step       fmi2DoStep alone: the exact propagation, e^{G_k h} per 2x2 block (WaveBlocks), or the
             dense e^{G h} of the leading n x n block (WaveExosystem, 16 components at most);
  step+read  fmi2DoStep and fmi2GetReal of F_w .. F_z and xi[1] .. xi[n], what the master reads.

Each cost is the slope between a short and a long run (2000 and 20 000 steps), the best of
--repeat runs of each, interleaved over the rows, so set-up and the constant cost of a foreign
call cancel. The last columns check the run: the FMU's F at the end of the long run against the
direct sum of cosines (:func:`cosim.waves.exosystem.force_time_series`, no G involved), and the
growth of the cost per component from the smallest sea. A reference row gives what one dense
product of a (2 l x 2 l) propagator with the state costs in numpy at 512 components, the least a
dense propagation of that sea would cost per step.

Usage: python benchmarks/wave_fmu_cost.py [--repeat R]
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from child_process import load_average
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.contract import DISTURBANCES, exosystem_states
from cosim.fmu.build import ensure_fmu
from cosim.sim.loop import wave_start_values
from cosim.waves.exosystem import Exosystem, force_time_series
from cosim.waves.sea_state import exosystem_from_spectrum
from cosim.waves.wave_fmu import BLOCK_FMU, DENSE_FMU, DENSE_STATES

H_STEP = 0.01
SHORT, LONG = 2000, 20000
COMPONENTS = (8, 16, 64, 256, 512)


def sea(components: int) -> Exosystem:
    spectrum = {"type": "jonswap", "Hs": 2.0, "Tp": 9.0, "components": components, "omega": [0.3, 2.5], "seed": 7}
    return exosystem_from_spectrum({**spectrum, "gains": [0.11, 0.08, 0.13, 0.15]}, depth=5.0)


@dataclass
class Instance:
    """One instance of a wave FMU with its start values, and its hot calls as foreign functions."""

    name: str
    exo: Exosystem
    fmu: Any = None
    unzipdir: str = ""

    def open(self) -> None:
        path = ensure_fmu(self.name)
        description = read_model_description(str(path))
        variables = {v.name: v for v in description.modelVariables}
        self.unzipdir = extract(str(path))
        self.fmu = FMU2Slave(
            guid=description.guid, unzipDirectory=self.unzipdir, modelIdentifier=self.name, instanceName=f"{self.name}-{self.exo.n}"
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        values = wave_start_values(self.exo.G, self.exo.H, self.exo.xi0, blocks=self.name == BLOCK_FMU)
        self.fmu.setInteger([variables["n"].valueReference], [int(values.pop("n"))])
        self.fmu.setReal([variables[name].valueReference for name in values], [float(v) for v in values.values()])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        names = [*DISTURBANCES, *exosystem_states(self.exo.n)]
        self.vrs = (ctypes.c_uint * len(names))(*[variables[name].valueReference for name in names])
        self.values = (ctypes.c_double * len(names))()
        self.count = len(names)
        self.step = self._function("fmi2DoStep", [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int])
        real = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)]
        self.get = self._function("fmi2GetReal", real)
        self.k = 0

    def _function(self, name: str, argtypes: list[Any]) -> Any:
        pointer = self.fmu.dll[name]
        pointer.argtypes = argtypes
        pointer.restype = ctypes.c_int
        return pointer

    def run(self, steps: int, *, read: bool) -> float:
        """Seconds for ``steps`` steps from where the instance is."""
        component, step, get, vrs, values, count, k = self.fmu.component, self.step, self.get, self.vrs, self.values, self.count, self.k
        began = time.perf_counter()
        if read:
            for i in range(k, k + steps):
                step(component, i * H_STEP, H_STEP, 1)
                get(component, vrs, count, values)
        else:
            for i in range(k, k + steps):
                step(component, i * H_STEP, H_STEP, 1)
        seconds = time.perf_counter() - began
        self.k = k + steps
        return seconds

    def force_error(self) -> float:
        """Largest relative difference of the FMU's F at its current time from the sum of cosines."""
        self.get(self.fmu.component, self.vrs, self.count, self.values)
        found = np.array(self.values[:4])
        expected = force_time_series(self.exo, self.k * H_STEP)[0]
        return float(np.max(np.abs(found - expected)) / np.max(np.abs(expected)))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def dense_reference(n: int, repeat: int) -> float:
    """Seconds per product of a dense (n x n) propagator with the state, in numpy (the best of runs)."""
    rng = np.random.default_rng(0)
    phi, x, out = rng.standard_normal((n, n)), rng.standard_normal(n), np.empty(n)
    best = np.inf
    for _ in range(repeat):
        began = time.perf_counter()
        for _ in range(2000):
            np.matmul(phi, x, out=out)
        best = min(best, (time.perf_counter() - began) / 2000)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5, help="runs of each length (default 5)")
    args = parser.parse_args()
    rows = [(BLOCK_FMU, l) for l in COMPONENTS] + [(DENSE_FMU, l) for l in COMPONENTS if 2 * l <= DENSE_STATES]
    seas = {l: sea(l) for l in COMPONENTS}
    load_before = load_average()
    best: dict[tuple[str, int, bool], dict[int, float]] = {}
    errors: dict[tuple[str, int], float] = {}
    for _ in range(args.repeat):
        for name, l in rows:
            for read in (False, True):
                times = best.setdefault((name, l, read), {SHORT: np.inf, LONG: np.inf})
                for steps in (SHORT, LONG):
                    instance = Instance(name, seas[l])
                    instance.open()
                    try:
                        times[steps] = min(times[steps], instance.run(steps, read=read))
                        if steps == LONG:
                            errors[(name, l)] = max(errors.get((name, l), 0.0), instance.force_error())
                    finally:
                        instance.close()
    load_after = load_average()

    def cost(name: str, l: int, read: bool) -> float:
        times = best[(name, l, read)]
        return (times[LONG] - times[SHORT]) / (LONG - SHORT)

    print(f"wave FMU cost per step, h = {H_STEP} s, slope between {SHORT} and {LONG} steps, best of {args.repeat}, ctypes calls")
    print(
        f"{'FMU':<14} {'components':>10} {'states':>6} {'step [us]':>10} {'step+read [us]':>15} {'read per state [ns]':>20} {'|F - cosines|':>14}"
    )
    smallest = {}
    for name, l in rows:
        step, both = cost(name, l, False), cost(name, l, True)
        smallest.setdefault(name, (l, step, both))
        per_state = (both - step) / (2 * l + 4) * 1e9
        print(f"{name:<14} {l:>10} {2 * l:>6} {step * 1e6:>10.3f} {both * 1e6:>15.3f} {per_state:>20.2f} {errors[(name, l)]:>14.1e}")
    l0, step0, _ = smallest[BLOCK_FMU]
    top = COMPONENTS[-1]
    growth = (cost(BLOCK_FMU, top, False) - step0) / (top - l0)
    print(f"{BLOCK_FMU} step: +{growth * 1e9:.2f} ns per component from {l0} to {top} components")
    print(
        f"reference: one dense ({2 * top} x {2 * top}) matrix-vector product in numpy: {dense_reference(2 * top, args.repeat) * 1e6:.1f} us"
    )
    print(f"load average (1, 5, 15 min) before: {load_before}; after: {load_after}")


if __name__ == "__main__":
    main()
