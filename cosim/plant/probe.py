"""A plant FMU started at chosen states and inputs and stepped, read in contract units.

What :mod:`cosim.plant.linearize` and :mod:`cosim.plant.trim` do to a plant: re-initialise it
at an initial state (through its initial-state parameters, by ``fmi2Reset`` or a new instance),
or go back to a saved FMU state; set its inputs; take probe steps of a few microseconds to
estimate the state derivative; run it over a horizon. Every value in and out is scaled by the
plant map (FMU value = scale * contract value).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cosim.errors import InputError
from cosim.fmu.ref import FmuRef
from cosim.fmu.slave import FmuSlave
from cosim.plant.mapping import MappedSignal

__all__ = ["PlantProbe"]


class PlantProbe:
    """One instance of a plant FMU, driven from initial states and inputs in contract units.

    Parameters
    ----------
    fmu
        The plant FMU.
    states
        The outputs that are its states, in the order of the state vector ``x``.
    initial
        State (``MappedSignal.contract`` of ``states``) -> the parameter that sets its initial
        value; states without one start where the FMU starts them.
    inputs
        The inputs, in the order of the input vector ``u``.
    parameters
        Further start values, by the FMU's names.
    start_time
        Time of every start.
    source
        Prefix of error messages.
    """

    def __init__(
        self,
        fmu: FmuRef,
        *,
        states: Sequence[MappedSignal],
        initial: Mapping[str, MappedSignal],
        inputs: Sequence[MappedSignal],
        parameters: Mapping[str, Any],
        start_time: float,
        source: str,
    ) -> None:
        self.states = list(states)
        self.initial = dict(initial)
        self.inputs = list(inputs)
        self.parameters = dict(parameters)
        self.start_time = float(start_time)
        self.source = source
        self._index = {s.contract: k for k, s in enumerate(self.states)}
        self._output_names = [s.name for s in self.states]
        self._output_scale = np.array([s.scale for s in self.states])
        self._input_names = [s.name for s in self.inputs]
        self._input_scale = np.array([s.scale for s in self.inputs])
        self.slave = FmuSlave(fmu, name="probe", inputs=self._input_names, outputs=self._output_names, description=fmu.description)
        self.evaluations = 0  # state-derivative estimates (two probe steps each)
        self.steps = 0  # doSteps over horizons

    @property
    def reinitialisation(self) -> str:
        return self.slave.reinitialisation

    def start_values(self, x: np.ndarray, u: np.ndarray) -> dict[str, Any]:
        """The start values that put the plant at state ``x`` with inputs ``u``."""
        values = dict(self.parameters)
        for state, signal in self.initial.items():
            values[signal.name] = signal.scale * x[self._index[state]]
        for signal, value in zip(self.inputs, u):
            values[signal.name] = signal.scale * value
        return values

    def read(self) -> np.ndarray:
        """The states now, in contract units."""
        return np.array(self.slave.get_real(self._output_names)) / self._output_scale

    def set_inputs(self, u: np.ndarray) -> None:
        self.slave.set_reals(self._input_names, list(self._input_scale * np.asarray(u, dtype=float)))

    def start(self, x: np.ndarray, u: np.ndarray, *, check: float | None = None) -> np.ndarray:
        """Re-initialise at state ``x`` with inputs ``u``; the states read at the start.

        With ``check``, each state that has an initial-state parameter must read back as set,
        to ``check`` (the perturbation it is meant to resolve) / 1000, or the map is wrong.
        """
        self.slave.restart(self.start_values(x, u), self.start_time)
        y0 = self.read()
        if check is not None:
            self._check_start(y0, x, check)
        return y0

    def start_then_set(self, x: np.ndarray, u_start: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Re-initialise at ``x`` with the inputs ``u_start``, then set ``u``: a step of the inputs
        at the start time, which the plant's input dynamics (if any) then follow."""
        self.start(x, u_start)
        self.set_inputs(u)
        return self.read()

    def derivative(self, y0: np.ndarray, tau: float) -> np.ndarray:
        """``x' ~ 2 D(tau) - D(2 tau)``, ``D(s) = (y(s) - y(0)) / s``: two probe steps from now."""
        self.evaluations += 1
        self.slave.do_step(self.start_time, tau, state_restored_later=True)
        y1 = self.read()
        self.slave.do_step(self.start_time + tau, tau, state_restored_later=True)
        y2 = self.read()
        return (4.0 * (y1 - y0) - (y2 - y0)) / (2.0 * tau)

    def run(self, y0: np.ndarray, *, h: float, steps: int) -> np.ndarray:
        """The states at ``t0 + k h``, k = 0..steps, from now (row 0 is ``y0``), inputs held."""
        out = np.empty((steps + 1, len(y0)))
        out[0] = y0
        for k in range(steps):
            self.slave.do_step(self.start_time + k * h, h, state_restored_later=True)
            out[k + 1] = self.read()
        self.steps += steps
        return out

    def save(self) -> Any:
        return self.slave.save_state()

    def restore(self, state: Any, u: np.ndarray | None = None) -> np.ndarray:
        """Back to a saved state, then (optionally) set the inputs ``u``; the states read."""
        self.slave.restore_state(state)
        if u is not None:
            self.set_inputs(u)
        return self.read()

    def free(self, state: Any) -> None:
        self.slave.free_state(state)

    def close(self) -> None:
        self.slave.terminate()

    def _check_start(self, y0: np.ndarray, x: np.ndarray, epsilon: float) -> None:
        """The outputs at the start must be the initial state just set, or the map is wrong."""
        for k, signal in enumerate(self.states):
            parameter = self.initial.get(signal.contract)
            if parameter is None:
                continue
            if abs(y0[k] - x[k]) > 1e-3 * epsilon + 1e-9 * abs(x[k]):
                raise InputError(
                    f"{self.source}: after setting {parameter.name} = {float(parameter.scale * x[k])!r} the output {signal.name} "
                    f"reads {float(signal.scale * y0[k])!r} at the start: {parameter.name} does not set the initial value of "
                    f"{signal.name} (or their scales differ); map the right parameter as {signal.contract}0"
                )
