"""Per-step cost of the closed-loop paper case (ODRC with observer, case 1), measured in one run.

Three loops step the same two FMUs (AuvLinear, WaveExosystem) with the same controller and
observer arithmetic:

  floor     a bare loop of the same FMI calls through FMPy's ctypes function pointers, with the
            control law and observer written inline on Python floats: no master logic at all;
  master    cosim.master.Master with FmuSlave, StateFeedbackController and DiscreteObserverBlock;
  libcosim  libcosimpy (libcosim, Open Simulation Platform) stepping the same FMUs, the Python
            controller in the loop reading a last-value observer and writing through the
            override manipulator.

Each cost is the slope between a short and a long run, so set-up (instantiation, unzipping)
cancels; the loops are interleaved and the best of several repeats is kept. Usage: python benchmarks/step_cost.py [--steps N] [--repeat R]
"""

from __future__ import annotations

import argparse
import ctypes
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.scenario import load_scenario
from cosim.sim.closed_loop import build_components, prepare
from cosim.sim.master import Master

SCENARIO = ROOT / "scenarios" / "paper" / "paper-case1-odrc.yaml"
H = 0.01


def prepared_case():
    scenario = load_scenario(SCENARIO)
    return prepare(scenario)


def floor_loop(prepared, steps: int) -> float:
    """Seconds for `steps` steps of the bare loop (set-up excluded)."""
    components, _, _ = build_components(prepared)
    waves, plant = components[0], components[1]
    for slave in (waves, plant):
        slave.setup(0.0, None)
    design, observer = prepared.design, prepared.observer
    k = [-float(v) for v in design.K.ravel()]
    kx = [-float(v) for v in design.K_xi.ravel()]
    Phi_e = observer.Phi_e.tolist()
    L = observer.L.tolist()
    c_double_4 = ctypes.c_double * 4
    y_plant, y_waves, u_plant = c_double_4(), (ctypes.c_double * 6)(), (ctypes.c_double * 5)()
    get_p, set_p, step_p, cp = plant._get_real, plant._set_real, plant._do_step, plant._component
    get_w, step_w, cw = waves._get_real, waves._do_step, waves._component
    vr_out_p, vr_in_p, vr_out_w = plant._output_vrs, plant._input_vrs, waves._output_vrs
    xi1 = xi2 = 0.0
    began = time.perf_counter()
    for i in range(steps):
        t = i * H
        if get_p(cp, vr_out_p, 4, y_plant) > 1 or get_w(cw, vr_out_w, 6, y_waves) > 1:
            raise RuntimeError("fmi2GetReal failed")
        w, q, th, z = y_plant
        f0, f1, f2, f3 = y_waves[0], y_waves[1], y_waves[2], y_waves[3]
        delta = k[0] * w + k[1] * q + k[2] * th + k[3] * z + kx[0] * xi1 + kx[1] * xi2
        n1 = Phi_e[0][0] * xi1 + Phi_e[0][1] * xi2 + L[0][0] * f0 + L[0][1] * f1 + L[0][2] * f2 + L[0][3] * f3
        n2 = Phi_e[1][0] * xi1 + Phi_e[1][1] * xi2 + L[1][0] * f0 + L[1][1] * f1 + L[1][2] * f2 + L[1][3] * f3
        xi1, xi2 = n1, n2
        u_plant[0], u_plant[1], u_plant[2], u_plant[3], u_plant[4] = delta, f0, f1, f2, f3
        if set_p(cp, vr_in_p, 5, u_plant) > 1 or step_w(cw, t, H, 1) > 1 or step_p(cp, t, H, 1) > 1:
            raise RuntimeError("fmi2 step failed")
    elapsed = time.perf_counter() - began
    for slave in (waves, plant):
        slave.terminate()
    return elapsed


def master_loop(prepared, steps: int) -> float:
    """Seconds for a Master run of `steps` steps (set-up included; it cancels in the slope)."""
    components, connections, _ = build_components(prepared)
    master = Master(components, connections, start=0.0, stop=steps * H, step=H)
    began = time.perf_counter()
    result = master.run()
    elapsed = time.perf_counter() - began
    assert result.status == "complete", result.reason
    return elapsed


def libcosim_loop(prepared, steps: int) -> float:
    """Seconds for `steps` steps in libcosim with the same control law in Python (set-up included)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from libcosim_support import LibcosimSystem  # the tests' libcosim driver

    from cosim.sim.closed_loop import _wave_parameters

    system = LibcosimSystem(H)
    system.add("waves", prepared.waves.path)
    system.add("plant", prepared.plant.path)
    system.initial_values("waves", _wave_parameters(prepared.exosystem.G, prepared.exosystem.H, prepared.exosystem.xi0))
    system.initial_values("plant", {"theta0": 5.0})
    system.connect_same_names("waves", "plant", ["F_w", "F_q", "F_theta", "F_z"])
    # The lowest-overhead path libcosimpy offers: resolved indices and references, one observer
    # read per slave and one override per step.
    execution, observer, manipulator = system._execution, system._observer, system._manipulator
    plant, waves = system.index("plant"), system.index("waves")
    plant_refs = system.references("plant", ["w", "q", "theta", "z"])
    wave_refs = system.references("waves", ["F_w", "F_q", "F_theta", "F_z"])
    fin_ref = system.references("plant", ["delta_s"])
    gain = -np.hstack([prepared.design.K, prepared.design.K_xi]).ravel()
    Phi_e, L = prepared.observer.Phi_e, prepared.observer.L
    x = np.array([0.0, 0.0, 5.0, 0.0])  # libcosim initialises inside the first step (tests/libcosim_support.py)
    F = prepared.exosystem.H @ prepared.exosystem.xi0
    xi_hat = np.zeros(2)
    began = time.perf_counter()
    for _ in range(steps):
        delta = float(gain[:4] @ x + gain[4:] @ xi_hat)
        xi_hat = Phi_e @ xi_hat + L @ F
        manipulator.slave_real_values(plant, fin_ref, [delta])
        execution.step(1)
        x = np.array(observer.last_real_values(plant, plant_refs))
        F = np.array(observer.last_real_values(waves, wave_refs))
    elapsed = time.perf_counter() - began
    system.close()
    return elapsed


def per_step_costs(loops: dict, prepared, short: int, long: int, repeat: int) -> dict[str, float]:
    """Best over `repeat` of (T(long) - T(short)) / (long - short) for each loop, in seconds.

    The loops are interleaved within each repeat, so that all of them see the same machine
    load, and the best (least disturbed) slope is kept, as timeit does.
    """
    samples: dict[str, list[float]] = {name: [] for name in loops}
    for _ in range(repeat):
        for name, loop in loops.items():
            a = loop(prepared, short)
            b = loop(prepared, long)
            samples[name].append((b - a) / (long - short))
    return {name: min(values) for name, values in samples.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=30000, help="steps of the long run (default 30000)")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    prepared = prepared_case()
    short, long = args.steps // 10, args.steps
    costs = per_step_costs(
        {
            "floor (bare ctypes FMI calls, inline control)": floor_loop,
            "cosim master": master_loop,
            "libcosimpy + override manipulator": libcosim_loop,
        },
        prepared,
        short,
        long,
        args.repeat,
    )
    floor = costs["floor (bare ctypes FMI calls, inline control)"]
    print(
        f"closed-loop paper case 1 (ODRC + observer), h = {H} s, slope between {short} and {long} steps, best of {args.repeat}, interleaved"
    )
    print(f"{'loop':<48} {'us/step':>10} {'x floor':>9}")
    for name, cost in costs.items():
        print(f"{name:<48} {cost * 1e6:>10.2f} {cost / floor:>9.2f}")
    master, libcosim = costs["cosim master"], costs["libcosimpy + override manipulator"]
    print(f"master / floor: {master / floor:.2f}x (target <= 1.5x); libcosimpy / master: {libcosim / master:.2f}x (target >= 5x)")


if __name__ == "__main__":
    main()
