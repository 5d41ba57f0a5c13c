"""A thin co-simulation slave over FMPy's FMI 2.0 bindings.

:class:`FmuSlave` resolves variable names to value references once, drives the standard
lifecycle (instantiate, setupExperiment, start values, enter/exit initialisation, doStep...,
terminate, freeInstance), captures the FMU's log messages, and checks every fmi2 status in
one place (:meth:`FmuSlave._check`). The per-step calls go straight to FMPy's ctypes function
pointers with preallocated arrays bound to the master's signal buffers, so a step costs three
foreign calls and no allocation.
"""

from __future__ import annotations

import ctypes
import logging
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Component,
    fmi2Real,
    fmi2Status,
    fmi2ValueReference,
)
from fmpy.model_description import ModelDescription, ScalarVariable

from cosim.errors import FMUError
from cosim.fmu.ref import load_model_description

logger = logging.getLogger(__name__)

STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
_LOG_LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR, 4: logging.CRITICAL}
_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


@dataclass(frozen=True)
class LogMessage:
    """One message an FMU passed to the logger callback."""

    instance: str
    status: str
    category: str
    message: str

    def __str__(self) -> str:
        return f"[{self.status}] {self.instance}: {self.message}"


def _foreign_function(dll: ctypes.CDLL, name: str, *argtypes: Any) -> Any:
    """A fresh ctypes pointer to an exported FMI function, typed here (not FMPy's cached one)."""
    function = dll[name]
    function.argtypes = list(argtypes)
    function.restype = fmi2Status
    return function


class FmuSlave:
    """One FMU instance as a co-simulation component with named real inputs and outputs.

    Parameters
    ----------
    path
        The ``.fmu`` file.
    name
        Instance name, also used in messages.
    inputs, outputs
        The FMU's own variable names of the real inputs that the master sets and the real
        outputs it reads, in the order of the master's buffers.
    start_values
        Values set before initialisation, by the FMU's variable name.
    scales
        Unit conversions by FMU variable name: FMU value = scale * master value (e.g. 180/pi
        for a pitch the FMU gives in degrees). Inputs are scaled before they are set, outputs
        divided after they are read.
    """

    feedthrough = False  # outputs at t_k depend on the state only (no direct feedthrough)

    def __init__(
        self,
        path: Path | str,
        *,
        name: str,
        inputs: Sequence[str] = (),
        outputs: Sequence[str] = (),
        start_values: Mapping[str, Any] | None = None,
        scales: Mapping[str, float] | None = None,
        description: ModelDescription | None = None,
    ) -> None:
        self.path = Path(path)
        self.name = name
        self.description = description or load_model_description(self.path)
        self.variables: dict[str, ScalarVariable] = {v.name: v for v in self.description.modelVariables}
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        self.start_values = dict(start_values or {})
        scales = dict(scales or {})
        unknown = set(scales) - set(self.input_names) - set(self.output_names)
        if unknown:
            raise FMUError(f"{self.path.name}: scales given for {sorted(unknown)}, which are not inputs or outputs here")
        self._input_scale = np.array([scales.get(n, 1.0) for n in self.input_names])
        self._output_scale = np.array([1.0 / scales.get(n, 1.0) for n in self.output_names])
        self.messages: deque[LogMessage] = deque(maxlen=1000)
        for label, names in (("input", self.input_names), ("output", self.output_names)):
            for variable_name in names:
                self._real_variable(variable_name, label)
        self._fmu: FMU2Slave | None = None
        self._instantiated = False
        self._unzipdir: str | None = None
        self._callbacks = self._make_callbacks()

    # ------------------------------------------------------------------ variables

    def _real_variable(self, name: str, role: str) -> ScalarVariable:
        variable = self.variables.get(name)
        if variable is None:
            raise FMUError(f"{self.path.name}: no variable named {name!r}")
        if variable.type != "Real":
            raise FMUError(f"{self.path.name}: {role} {name!r} must be Real but is {variable.type}")
        return variable

    def value_reference(self, name: str) -> int:
        """The value reference of a variable, by name."""
        if name not in self.variables:
            raise FMUError(f"{self.path.name}: no variable named {name!r}")
        return self.variables[name].valueReference

    # ------------------------------------------------------------------ logging and statuses

    def _make_callbacks(self) -> fmi2CallbackFunctions:
        from fmpy.logging import addLoggerProxy

        def on_message(environment, instance_name, status, category, message) -> None:
            entry = LogMessage(
                instance=(instance_name or b"").decode("utf-8", "replace"),
                status=STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status),
                category=(category or b"").decode("utf-8", "replace"),
                message=(message or b"").decode("utf-8", "replace"),
            )
            self.messages.append(entry)
            logger.log(_LOG_LEVELS.get(status, logging.ERROR), "%s", entry)

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(on_message)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        # FMPy's C proxy formats the variadic message before it reaches Python.
        addLoggerProxy(ctypes.byref(callbacks))
        return callbacks

    def _failure(self, function: str, status: int | str) -> FMUError:
        label = STATUS_NAMES[status] if isinstance(status, int) and 0 <= status < len(STATUS_NAMES) else str(status)
        recent = [m.message for m in self.messages if m.status in ("fmi2Error", "fmi2Fatal", "fmi2Discard", "fmi2Warning")]
        detail = f": {recent[-1]}" if recent else ""
        error = FMUError(f"{self.name} ({self.path.name}): {function} returned {label}{detail}")
        error.status = label  # type: ignore[attr-defined]
        return error

    def _check(self, function: str, status: int) -> None:
        """The one place where a status is judged: Error, Fatal and Discard stop the run."""
        if status > 1:
            raise self._failure(function, status)

    def _lifecycle(self, function: str, call: Any, *args: Any) -> Any:
        # FMPy's high-level calls raise on a failing status; convert in one place.
        try:
            return call(*args)
        except FMICallException as error:
            raise self._failure(function, error.status) from None

    # ------------------------------------------------------------------ lifecycle

    def setup(self, start_time: float, stop_time: float | None = None) -> None:
        """Instantiate, set up the experiment, set start values and initialise."""
        self._unzipdir = extract(str(self.path))
        self._fmu = FMU2Slave(
            guid=self.description.guid,
            unzipDirectory=self._unzipdir,
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        try:
            self._fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        except Exception as error:
            raise FMUError(f"{self.name} ({self.path.name}): fmi2Instantiate failed{self._last_message()}") from error
        self._instantiated = True
        fmu = self._fmu
        self._lifecycle("fmi2SetupExperiment", fmu.setupExperiment, None, start_time, stop_time)
        for name, value in self.start_values.items():
            self.set_start_value(name, value)
        self._lifecycle("fmi2EnterInitializationMode", fmu.enterInitializationMode)
        self._lifecycle("fmi2ExitInitializationMode", fmu.exitInitializationMode)
        values = (fmi2Component, ctypes.POINTER(fmi2ValueReference), ctypes.c_size_t, ctypes.POINTER(fmi2Real))
        self._get_real = _foreign_function(fmu.dll, "fmi2GetReal", *values)
        self._set_real = _foreign_function(fmu.dll, "fmi2SetReal", *values)
        self._do_step = _foreign_function(fmu.dll, "fmi2DoStep", fmi2Component, fmi2Real, fmi2Real, fmi2Boolean)
        self._component = fmu.component
        self._input_vrs = (fmi2ValueReference * max(1, len(self.input_names)))(*[self.value_reference(n) for n in self.input_names])
        self._output_vrs = (fmi2ValueReference * max(1, len(self.output_names)))(*[self.value_reference(n) for n in self.output_names])

    def _last_message(self) -> str:
        return f": {self.messages[-1].message}" if self.messages else ""

    def set_start_value(self, name: str, value: Any) -> None:
        """Set one start value by name, converting it to the variable's type."""
        assert self._fmu is not None
        variable = self.variables.get(name)
        if variable is None:
            raise FMUError(f"{self.path.name}: no variable named {name!r}")
        vr = [variable.valueReference]
        setters = {
            "Real": (self._fmu.setReal, float),
            "Integer": (self._fmu.setInteger, int),
            "Enumeration": (self._fmu.setInteger, int),
            "Boolean": (self._fmu.setBoolean, bool),
            "String": (self._fmu.setString, str),
        }
        setter, convert = setters[variable.type]
        self._lifecycle(f"fmi2Set{variable.type} of {name!r}", setter, vr, [convert(value)])

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> None:
        """Bind the master's buffers: inputs are read from, outputs written to, at every step."""
        if inputs.dtype != np.float64 or outputs.dtype != np.float64:
            raise TypeError("the buffers must be float64 arrays")
        if not (inputs.flags.c_contiguous and outputs.flags.c_contiguous):
            raise TypeError("the buffers must be contiguous")
        self._inputs = inputs
        self._outputs = outputs
        self._inputs_pointer = inputs.ctypes.data_as(ctypes.POINTER(fmi2Real))
        self._outputs_pointer = outputs.ctypes.data_as(ctypes.POINTER(fmi2Real))
        self._make_hot_path()

    def read(self, time: float) -> None:
        """Read the outputs at the current communication point into the bound buffer."""
        self._read(time)

    def step(self, time: float, step_size: float) -> None:
        """Set the bound inputs and advance over [time, time + step_size]."""
        self._step(time, step_size)

    def _make_hot_path(self) -> None:
        # The per-step calls as closures over local names: attribute look-ups cost as much as
        # the foreign calls themselves at this scale.
        component, check = self._component, self._check
        get_real, set_real, do_step = self._get_real, self._set_real, self._do_step
        output_vrs, n_out, outputs = self._output_vrs, len(self.output_names), self._outputs_pointer
        input_vrs, n_in, inputs = self._input_vrs, len(self.input_names), self._inputs_pointer
        output_buffer, output_scale = self._outputs, self._output_scale
        scale_outputs = bool((output_scale != 1.0).any())
        input_buffer, input_scale = self._inputs, self._input_scale
        scale_inputs = bool((input_scale != 1.0).any())
        if scale_inputs:  # the FMU reads a scaled copy; the master's buffer keeps master units
            scaled_inputs = np.zeros_like(input_buffer)
            inputs = scaled_inputs.ctypes.data_as(ctypes.POINTER(fmi2Real))
            self._scaled_inputs = scaled_inputs  # keep the memory alive
        multiply = np.multiply

        # Specialised closures, so that the common case (no scaling) tests no flag per step.
        def read_outputs(time: float) -> None:
            status = get_real(component, output_vrs, n_out, outputs)
            if status > 1:
                check("fmi2GetReal", status)

        def read_scaled(time: float) -> None:
            read_outputs(time)
            multiply(output_buffer, output_scale, out=output_buffer)

        def read_nothing(time: float) -> None:
            pass

        def step_with_inputs(time: float, step_size: float) -> None:
            status = set_real(component, input_vrs, n_in, inputs)
            if status > 1:
                check("fmi2SetReal", status)
            status = do_step(component, time, step_size, 1)
            if status > 1:
                check("fmi2DoStep", status)

        def step_scaled(time: float, step_size: float) -> None:
            multiply(input_buffer, input_scale, out=scaled_inputs)
            step_with_inputs(time, step_size)

        def step_without_inputs(time: float, step_size: float) -> None:
            status = do_step(component, time, step_size, 1)
            if status > 1:
                check("fmi2DoStep", status)

        read = read_nothing if not n_out else read_scaled if scale_outputs else read_outputs
        step = step_without_inputs if not n_in else step_scaled if scale_inputs else step_with_inputs
        self._read, self._step = read, step
        self.read, self.step = read, step  # type: ignore[method-assign]

    # ------------------------------------------------------------------ outside the hot path

    reinitialisation = "fmi2Reset"  # how restart() re-initialises; "new instance" once reset failed

    def restart(self, start_values: Mapping[str, Any], start_time: float = 0.0) -> None:
        """Re-initialise with other start values: fmi2Reset, or a new instance if it fails."""
        self.start_values = dict(start_values)
        if self._fmu is None:
            self.setup(start_time)
            return
        fmu = self._fmu
        if self.reinitialisation == "fmi2Reset":
            try:
                self._lifecycle("fmi2Reset", fmu.reset)
            except FMUError:
                self.reinitialisation = "new instance"
        if self.reinitialisation != "fmi2Reset":
            self.terminate()
            self.setup(start_time)
            return
        self._lifecycle("fmi2SetupExperiment", fmu.setupExperiment, None, start_time, None)
        for name, value in self.start_values.items():
            self.set_start_value(name, value)
        self._lifecycle("fmi2EnterInitializationMode", fmu.enterInitializationMode)
        self._lifecycle("fmi2ExitInitializationMode", fmu.exitInitializationMode)

    def set_reals(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Set real variables by name (outside the hot path)."""
        assert self._fmu is not None
        if names:
            vrs = [self.value_reference(n) for n in names]
            self._lifecycle("fmi2SetReal", self._fmu.setReal, vrs, [float(v) for v in values])

    def do_step(self, time: float, step_size: float, *, state_restored_later: bool = False) -> None:
        """One doStep outside the hot path; ``state_restored_later`` passes
        noSetFMUStatePriorToCurrentPoint = false, for probing steps that are undone."""
        assert self._fmu is not None
        self._lifecycle("fmi2DoStep", self._fmu.doStep, time, step_size, not state_restored_later)

    def save_state(self) -> Any:
        """fmi2GetFMUstate: a handle to free with :meth:`free_state`."""
        assert self._fmu is not None
        return self._lifecycle("fmi2GetFMUstate", self._fmu.getFMUstate)

    def restore_state(self, state: Any) -> None:
        assert self._fmu is not None
        self._lifecycle("fmi2SetFMUstate", self._fmu.setFMUstate, state)

    def free_state(self, state: Any) -> None:
        if self._fmu is not None:
            self._lifecycle("fmi2FreeFMUstate", self._fmu.freeFMUstate, state)

    def get_real(self, names: Sequence[str]) -> list[float]:
        """Values of real variables by name (outside the hot path)."""
        assert self._fmu is not None
        return list(self._lifecycle("fmi2GetReal", self._fmu.getReal, [self.value_reference(n) for n in names]))

    def terminate(self) -> None:
        """Terminate and free the instance; safe to call after a failure."""
        fmu, self._fmu = self._fmu, None
        if fmu is None:
            return
        try:
            if self._instantiated:
                try:
                    fmu.terminate()
                except FMICallException:
                    pass  # an instance in the error state may refuse; it is freed all the same
                fmu.freeInstance()
        finally:
            self._instantiated = False
            if self._unzipdir:
                import shutil

                shutil.rmtree(self._unzipdir, ignore_errors=True)
                self._unzipdir = None
