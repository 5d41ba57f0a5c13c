"""The paper case in libcosim (Open Simulation Platform), through libcosimpy, two ways.

- The exported closed loop (``cosim export``: plant, waves and the controller FMU in an SSP
  archive) run entirely inside libcosim by ``simulate_until``: libcosim's own fixed-step loop.
- The two FMUs in libcosim with the control law and observer in Python between steps, written
  through libcosim's override manipulator and read back from its last-value observer: how a
  Python controller joins a libcosim run.

libcosim's time is integer nanoseconds, and it initialises inside its first step, so its
last-value observer has nothing to report before it (see tests/libcosim_support.py).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
from paper_case import H, components_by_name

from cosim.contract import DISTURBANCES
from cosim.contract import STATES as CONTRACT_STATES
from cosim.sim.prepare import Prepared

STEP_NANOSECONDS = round(H * 1e9)
STATES, FORCES = list(CONTRACT_STATES), list(DISTURBANCES)


def _references(execution: CosimExecution, index: int) -> dict[str, tuple[int, CosimVariableType]]:
    return {v.name.decode(): (v.reference, CosimVariableType(v.type)) for v in execution.slave_variables(index)}


def ssp_loop(archive: Path, steps: int, *, observed: bool) -> tuple[float, float]:
    """Seconds for ``simulate_until`` t_N of the exported loop, and theta at t_N (nan unobserved).

    ``observed`` adds a last-value observer, which libcosim updates after every step: the nearest
    it has to the master's recording of every step.
    """
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(archive))  # libcosimpy takes a str, not a Path
    observer = CosimObserver.create_last_value()
    if observed:
        execution.add_observer(observer)
    began = time.perf_counter()
    if not execution.simulate_until(steps * STEP_NANOSECONDS):
        raise RuntimeError(f"libcosim stopped before t = {steps * H} s")
    elapsed = time.perf_counter() - began
    theta = math.nan
    if observed:
        plant = execution.slave_index_from_instance_name("plant")
        theta = observer.last_real_values(plant, [_references(execution, plant)["theta"][0]])[0]
    del execution
    return elapsed, theta


def manipulator_loop(prepared: Prepared, steps: int) -> tuple[float, float]:
    """Seconds for ``steps`` steps of the FMUs in libcosim with the controller in Python (set-up
    excluded), and theta at t_N."""
    log_output_level(CosimLogLevel.ERROR)
    parts = components_by_name(prepared)
    execution = CosimExecution.from_step_size(STEP_NANOSECONDS)
    observer, manipulator = CosimObserver.create_last_value(), CosimManipulator.create_override()
    execution.add_observer(observer)
    execution.add_manipulator(manipulator)
    slaves, index, variables = [], {}, {}
    for name in ("waves", "plant"):
        slave = CosimLocalSlave(fmu_path=str(Path(parts[name].path).resolve()), instance_name=name)
        slaves.append(slave)  # libcosim refers to it: keep it alive
        index[name] = execution.add_local_slave(slave)
        variables[name] = _references(execution, index[name])
        for variable, value in parts[name].start_values.items():
            reference, kind = variables[name][variable]
            if kind is CosimVariableType.INTEGER:
                execution.integer_initial_value(index[name], reference, int(value))
            else:
                execution.real_initial_value(index[name], reference, float(value))
    for force in FORCES:
        execution.connect_real_variables(index["waves"], variables["waves"][force][0], index["plant"], variables["plant"][force][0])
    plant, waves = index["plant"], index["waves"]
    plant_refs = [variables["plant"][n][0] for n in STATES]
    wave_refs = [variables["waves"][n][0] for n in FORCES]
    fin = [variables["plant"]["delta_s"][0]]
    (c0, c1, c2, c3, c4, c5) = parts["controller"].matrix.ravel().tolist()
    (a0, a1, a2, a3, a4, a5), (b0, b1, b2, b3, b4, b5) = parts["observer"].matrix.tolist()
    xh1, xh2 = parts["observer"].initial.tolist()
    # The outputs at t_0, which libcosim cannot report before its first step: the plant's start
    # state and the waves' F_0 = H xi_0.
    w, q, th, z = (float(parts["plant"].start_values.get(f"{n}0", 0.0)) for n in STATES)
    exosystem = prepared.exosystem
    f0, f1, f2, f3 = (exosystem.H @ exosystem.xi0).tolist()
    set_fin, step, read = manipulator.slave_real_values, execution.step, observer.last_real_values
    began = time.perf_counter()
    for k in range(steps):
        set_fin(plant, fin, [c0 * w + c1 * q + c2 * th + c3 * z + c4 * xh1 + c5 * xh2])
        xh1, xh2 = (
            a0 * xh1 + a1 * xh2 + a2 * f0 + a3 * f1 + a4 * f2 + a5 * f3,
            b0 * xh1 + b1 * xh2 + b2 * f0 + b3 * f1 + b4 * f2 + b5 * f3,
        )
        if not step(1):
            raise RuntimeError(f"libcosim step {k + 1} failed")
        w, q, th, z = read(plant, plant_refs)
        f0, f1, f2, f3 = read(waves, wave_refs)
    elapsed = time.perf_counter() - began
    del execution
    slaves.clear()
    return elapsed, th
