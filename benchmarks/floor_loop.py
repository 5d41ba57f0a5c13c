"""The floor of the step-cost table: the paper case's FMI calls in a bare Python loop.

Per step it makes exactly the calls the master makes (getReal of the waves' 6 outputs and of the
plant's 4, setReal of the plant's 5 inputs, doStep of each FMU) through the FMUs' own exported
functions as ctypes foreign functions on preallocated arrays, and computes the control law and
the observer inline on Python floats. No master logic, no recording, no divergence check: what a
loop written in Python cannot go below.

The FMUs are opened here with FMPy alone; only their configuration (file, start values,
tolerance, ports) is taken from the components the master would run.
"""

from __future__ import annotations

import ctypes
import shutil
import time
from typing import Any

from fmpy import extract
from fmpy.fmi2 import FMU2Slave
from paper_case import H, components_by_name

from cosim.fmu.slave import FmuSlave
from cosim.sim.prepare import Prepared

_SETTERS = {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger", "Boolean": "setBoolean"}
_CASTS = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool}


class BareInstance:
    """One FMI 2.0 CS instance opened with FMPy, initialised like the master's, and its hot calls.

    ``get``, ``set`` and ``step`` are the FMU's ``fmi2GetReal``, ``fmi2SetReal`` and ``fmi2DoStep``
    as ctypes foreign functions, fresh pointers from its library (``fmu.dll``): in FMPy 0.3.32
    ``fmu.fmi2GetReal`` and the like are Python methods that check and log each call.
    """

    def __init__(self, slave: FmuSlave, *, stop_time: float) -> None:
        description = slave.description
        self.unzipdir = extract(str(slave.path))
        self.fmu = FMU2Slave(
            guid=description.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=description.coSimulation.modelIdentifier,
            instanceName=slave.name,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(tolerance=slave.tolerance, startTime=0.0, stopTime=stop_time)
        for name, value in slave.start_values.items():
            variable = slave.variables[name]
            setter = getattr(self.fmu, _SETTERS[variable.type])
            setter([variable.valueReference], [_CASTS[variable.type](value)])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.component = self.fmu.component
        values = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)]
        self.get = self._function("fmi2GetReal", values)
        self.set = self._function("fmi2SetReal", values)
        self.step = self._function("fmi2DoStep", [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int])
        self.out_vrs = (ctypes.c_uint * len(slave.output_names))(*[slave.value_reference(n) for n in slave.output_names])
        self.in_vrs = (ctypes.c_uint * max(1, len(slave.input_names)))(*[slave.value_reference(n) for n in slave.input_names])

    def _function(self, name: str, argtypes: list[Any]) -> Any:
        pointer = self.fmu.dll[name]
        pointer.argtypes = argtypes
        pointer.restype = ctypes.c_int
        return pointer

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def _check_layout(prepared: Prepared, parts: dict[str, Any]) -> None:
    """The loop below is written out for the paper case's ports; refuse anything else."""
    layout = (parts["waves"].output_names[:4], parts["plant"].input_names, parts["plant"].output_names)
    expected = (("F_w", "F_q", "F_theta", "F_z"), ("delta_s", "F_w", "F_q", "F_theta", "F_z"), ("w", "q", "theta", "z"))
    if layout != expected or parts["controller"].limit is not None or prepared.plant_map.scales():
        raise RuntimeError(f"the floor loop is written for the paper case's ports, no fin limit, no unit scales; found {layout}")


def floor_loop(prepared: Prepared, steps: int) -> tuple[float, float]:
    """Seconds for ``steps`` steps of the bare loop (set-up excluded), and theta at t_N."""
    parts = components_by_name(prepared)
    controller, observer = parts["controller"], parts["observer"]
    # The blocks' own matrices, so the arithmetic is theirs: u = M_c [x; xi_hat] (the sign folded
    # in), xi_hat+ = M_o [xi_hat; F] with M_o = [Phi - L H, L].
    (c0, c1, c2, c3, c4, c5) = controller.matrix.ravel().tolist()
    (a0, a1, a2, a3, a4, a5), (b0, b1, b2, b3, b4, b5) = observer.matrix.tolist()
    _check_layout(prepared, parts)
    xh1, xh2 = observer.initial.tolist()
    waves, plant = BareInstance(parts["waves"], stop_time=steps * H), BareInstance(parts["plant"], stop_time=steps * H)
    get_w, step_w, cw, vr_w = waves.get, waves.step, waves.component, waves.out_vrs
    get_p, set_p, step_p, cp, vr_p, vr_u = plant.get, plant.set, plant.step, plant.component, plant.out_vrs, plant.in_vrs
    y_w, y_p, u_p = (ctypes.c_double * 6)(), (ctypes.c_double * 4)(), (ctypes.c_double * 5)()
    began = time.perf_counter()
    for k in range(steps):
        t = k * H
        h = (k + 1) * H - t  # as the master: the step to the next grid point, from k
        if get_w(cw, vr_w, 6, y_w) > 1 or get_p(cp, vr_p, 4, y_p) > 1:
            raise RuntimeError(f"fmi2GetReal failed at step {k}")
        w, q, th, z = y_p
        f0, f1, f2, f3 = y_w[0], y_w[1], y_w[2], y_w[3]
        u_p[0] = c0 * w + c1 * q + c2 * th + c3 * z + c4 * xh1 + c5 * xh2
        u_p[1], u_p[2], u_p[3], u_p[4] = f0, f1, f2, f3
        xh1, xh2 = (
            a0 * xh1 + a1 * xh2 + a2 * f0 + a3 * f1 + a4 * f2 + a5 * f3,
            b0 * xh1 + b1 * xh2 + b2 * f0 + b3 * f1 + b4 * f2 + b5 * f3,
        )
        if set_p(cp, vr_u, 5, u_p) > 1 or step_w(cw, t, h, 1) > 1 or step_p(cp, t, h, 1) > 1:
            raise RuntimeError(f"fmi2SetReal or fmi2DoStep failed at step {k}")
    elapsed = time.perf_counter() - began
    get_p(cp, vr_p, 4, y_p)
    theta = y_p[2]
    waves.close()
    plant.close()
    return elapsed, theta
