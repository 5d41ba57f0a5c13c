"""The C API of one FMI version, as the slave needs it: lifecycle, typed values, steps.

:class:`Fmi2Api` and :class:`Fmi3Api` present FMI 2.0 and 3.0 Co-Simulation behind one small
interface. Lifecycle calls go through FMPy's high-level methods; the calls made at every step
are ctypes pointers typed here (``function.argtypes``), bound once, so the per-step cost is the
foreign call itself. Statuses are returned, not judged: :class:`cosim.fmu.slave.FmuSlave` judges
every status in one place.

Port kinds: ``real`` (FMI 2.0 Real, FMI 3.0 Float64), ``integer`` (Integer and Enumeration,
Int32), ``int64`` (FMI 3.0 Enumeration, which the standard sets and gets as Int64) and
``boolean``; the master carries all of them as float64.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Sequence
from typing import Any

from fmpy.model_description import ModelDescription, ScalarVariable

from cosim.fmu import messages

__all__ = [
    "FMI2_LAST_SUCCESSFUL_TIME",
    "FMI2_TERMINATED",
    "KINDS",
    "TERMINATE_REQUESTED",
    "Fmi2Api",
    "Fmi3Api",
    "api_for",
    "port_kind",
    "value_function_names",
]

#: The status a step reports when the FMU ends the simulation itself (above every FMI status): FMI
#: 3.0's terminateSimulation, FMI 2.0's fmi2Discard with fmi2Terminated true. The step is done up
#: to the FMU's last successful time (:attr:`_Api.last_successful_time`).
TERMINATE_REQUESTED = 9
#: fmi2StatusKind values (FMI 2.0 section 4.2.3).
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3

KINDS = ("real", "integer", "int64", "boolean")
_FMI2_KINDS = {"Real": "real", "Integer": "integer", "Enumeration": "integer", "Boolean": "boolean"}
_FMI3_KINDS = {"Float64": "real", "Int32": "integer", "Enumeration": "int64", "Boolean": "boolean"}


def port_kind(variable: ScalarVariable, fmi_version: str) -> str | None:
    """``real``, ``integer`` or ``boolean`` for a variable the master can connect, else None."""
    table = _FMI3_KINDS if fmi_version.startswith("3") else _FMI2_KINDS
    return table.get(variable.type)


# Calls made every step: (getter, setter) per kind, named as in the standard.
_FMI2_VALUES = {
    "real": ("fmi2GetReal", "fmi2SetReal"),
    "integer": ("fmi2GetInteger", "fmi2SetInteger"),
    "boolean": ("fmi2GetBoolean", "fmi2SetBoolean"),
}
_FMI3_VALUES = {
    "real": ("fmi3GetFloat64", "fmi3SetFloat64"),
    "integer": ("fmi3GetInt32", "fmi3SetInt32"),
    "int64": ("fmi3GetInt64", "fmi3SetInt64"),
    "boolean": ("fmi3GetBoolean", "fmi3SetBoolean"),
}


def value_function_names(fmi_version: str, kind: str) -> tuple[str, str]:
    """The standard's names of the getter and setter of ``kind`` values (``fmi3GetFloat64``, ...)."""
    return (_FMI3_VALUES if fmi_version.startswith("3") else _FMI2_VALUES)[kind]


_C_TYPES = {
    "2": {"real": ctypes.c_double, "integer": ctypes.c_int32, "boolean": ctypes.c_int32},
    "3": {"real": ctypes.c_double, "integer": ctypes.c_int32, "int64": ctypes.c_int64, "boolean": ctypes.c_bool},
}


class _Api:
    """What both versions share: the FMPy object, its component, typed foreign functions."""

    version = ""
    prefix = ""

    def __init__(self, description: ModelDescription, unzipdir: str, name: str) -> None:
        self.description = description
        self.unzipdir = unzipdir
        self.name = name
        self.fmu: Any = None
        self.component: Any = None
        #: Where the last step that reported TERMINATE_REQUESTED ended.
        self.last_successful_time = ctypes.c_double()

    def c_type(self, kind: str) -> Any:
        """The C type an array of ``kind`` values holds."""
        return _C_TYPES[self.version[0]][kind]

    def value_function_names(self, kind: str) -> tuple[str, str]:
        """The standard's names of the getter and setter of ``kind`` values (``fmi3GetFloat64``, ...)."""
        return value_function_names(self.version, kind)

    @property
    def step_function_name(self) -> str:
        return f"{self.prefix}DoStep"

    # FMPy spells these the same in both versions.
    def reset(self) -> None:
        self.fmu.reset()

    def terminate(self) -> None:
        self.fmu.terminate()

    def free(self) -> None:
        self.fmu.freeInstance()

    def _typed(self, function: str, argtypes: Sequence[Any]) -> Any:
        # A fresh pointer (dll[name], not FMPy's cached attribute), so FMPy's argtypes stay its own.
        pointer = self.fmu.dll[function]
        pointer.argtypes = list(argtypes)
        pointer.restype = ctypes.c_int
        return pointer

    def address(self, function: str) -> int:
        """The address of an exported function, for the compiled stepping path."""
        return ctypes.cast(self.fmu.dll[function], ctypes.c_void_p).value or 0


class Fmi2Api(_Api):
    """FMI 2.0 Co-Simulation through :class:`fmpy.fmi2.FMU2Slave`."""

    version = "2.0"
    prefix = "fmi2"

    def instantiate(self, log_id: int) -> None:
        from fmpy.fmi2 import FMU2Slave

        cs = self.description.coSimulation
        self.fmu = FMU2Slave(
            guid=self.description.guid, unzipDirectory=self.unzipdir, modelIdentifier=cs.modelIdentifier, instanceName=self.name
        )
        self._callbacks = messages.fmi2_callbacks(log_id)  # the FMU keeps a pointer: keep the struct alive
        # Logging on, so that an FMU can say why it refuses (PythonFMU logs nothing otherwise).
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.component = self.fmu.component

    def setup(self, start: float, stop: float | None, tolerance: float | None) -> None:
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start, stopTime=stop)

    def enter_initialization(self) -> None:
        self.fmu.enterInitializationMode()

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()

    def set_values(self, kind: str, vrs: Sequence[int], values: Sequence[Any]) -> None:
        setter = {"real": self.fmu.setReal, "integer": self.fmu.setInteger, "boolean": self.fmu.setBoolean, "string": self.fmu.setString}
        setter[kind](list(vrs), list(values))

    def get_values(self, kind: str, vrs: Sequence[int]) -> list[Any]:
        getter = {"real": self.fmu.getReal, "integer": self.fmu.getInteger, "boolean": self.fmu.getBoolean}
        return list(getter[kind](list(vrs)))

    def value_functions(self, kind: str) -> tuple[Any, Any]:
        """(getter, setter): f(component, vrs, n, values) -> status."""
        args = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.POINTER(self.c_type(kind))]
        get, put = _FMI2_VALUES[kind]
        return self._typed(get, args), self._typed(put, args)

    def status_functions(self) -> tuple[Any, Any]:
        """fmi2GetBooleanStatus and fmi2GetRealStatus: f(component, kind, value) -> status."""
        get_boolean = self._typed("fmi2GetBooleanStatus", [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_int32)])
        get_real = self._typed("fmi2GetRealStatus", [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_double)])
        return get_boolean, get_real

    def step_function(self) -> Callable[[float, float], int]:
        """do_step(t, h) -> status, with noSetFMUStatePriorToCurrentPoint = true; fmi2Discard with
        fmi2Terminated true (the FMU ends the simulation) is reported as TERMINATE_REQUESTED."""
        do_step = self._typed("fmi2DoStep", [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int])
        get_boolean, get_real = self.status_functions()
        component, last = self.component, self.last_successful_time
        terminated = ctypes.c_int32()

        def step(time: float, step_size: float) -> int:
            status = int(do_step(component, time, step_size, 1))
            if status == 2 and get_boolean(component, FMI2_TERMINATED, ctypes.byref(terminated)) <= 1 and terminated.value:
                if get_real(component, FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(last)) > 1:
                    last.value = time  # the FMU does not say how far it got: only the step's start is certain
                return TERMINATE_REQUESTED
            return status

        return step

    def do_step(self, time: float, step_size: float, *, state_restored_later: bool) -> None:
        self.fmu.doStep(time, step_size, not state_restored_later)

    def get_state(self) -> Any:
        return self.fmu.getFMUstate()

    def set_state(self, state: Any) -> None:
        self.fmu.setFMUstate(state)

    def free_state(self, state: Any) -> None:
        self.fmu.freeFMUstate(state)


class Fmi3Api(_Api):
    """FMI 3.0 Co-Simulation through :class:`fmpy.fmi3.FMU3Slave`.

    Instantiated here rather than by FMPy's ``instantiate``, which has no way to pass an
    ``instanceEnvironment``: the message log's id travels in it. Event mode and early return are
    not used, so after initialisation the instance is in Step Mode.
    """

    version = "3.0"
    prefix = "fmi3"

    def instantiate(self, log_id: int) -> None:
        from fmpy.fmi3 import FMU3Slave, fmi3InstanceEnvironment, fmi3IntermediateUpdateCallback, fmi3ValueReference

        cs = self.description.coSimulation
        self.fmu = FMU3Slave(
            guid=self.description.guid, unzipDirectory=self.unzipdir, modelIdentifier=cs.modelIdentifier, instanceName=self.name
        )
        self.fmu.logMessage = messages.fmi3_log_callback()
        self.fmu.intermediateUpdate = fmi3IntermediateUpdateCallback()
        resources = (self.unzipdir.rstrip("/\\") + "/resources/").encode("utf-8")
        component = self.fmu.fmi3InstantiateCoSimulation(
            self.name.encode("utf-8"),
            self.description.guid.encode("utf-8"),
            resources,
            False,  # visible
            True,  # loggingOn: an FMU can say why it refuses
            False,  # eventModeUsed
            False,  # earlyReturnAllowed
            (fmi3ValueReference * 0)(),
            0,
            fmi3InstanceEnvironment(log_id),
            self.fmu.logMessage,
            self.fmu.intermediateUpdate,
        )
        if not component:
            raise RuntimeError("fmi3InstantiateCoSimulation returned NULL")
        self.fmu.component = self.component = component

    def setup(self, start: float, stop: float | None, tolerance: float | None) -> None:
        # FMI 3.0 has no setupExperiment: the experiment goes to fmi3EnterInitializationMode.
        self._experiment = (tolerance, start, stop)

    def enter_initialization(self) -> None:
        tolerance, start, stop = self._experiment
        self.fmu.enterInitializationMode(tolerance=tolerance, startTime=start, stopTime=stop)

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()

    def set_values(self, kind: str, vrs: Sequence[int], values: Sequence[Any]) -> None:
        setter = {
            "real": self.fmu.setFloat64,
            "integer": self.fmu.setInt32,
            "int64": self.fmu.setInt64,
            "boolean": self.fmu.setBoolean,
            "string": self.fmu.setString,
        }
        setter[kind](list(vrs), list(values))

    def get_values(self, kind: str, vrs: Sequence[int]) -> list[Any]:
        getter = {"real": self.fmu.getFloat64, "integer": self.fmu.getInt32, "int64": self.fmu.getInt64, "boolean": self.fmu.getBoolean}
        return list(getter[kind](list(vrs)))

    def value_functions(self, kind: str) -> tuple[Any, Any]:
        """(getter, setter): f(instance, vrs, nvrs, values, nvalues) -> status."""
        args = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.POINTER(self.c_type(kind)), ctypes.c_size_t]
        get, put = _FMI3_VALUES[kind]
        return self._typed(get, args), self._typed(put, args)

    def step_function(self) -> Callable[[float, float], int]:
        """do_step(t, h) -> status; terminateSimulation (the FMU ends the simulation) is reported
        as TERMINATE_REQUESTED."""
        flag = ctypes.POINTER(ctypes.c_bool)
        do_step = self._typed(
            "fmi3DoStep",
            [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool, flag, flag, flag, ctypes.POINTER(ctypes.c_double)],
        )
        component = self.component
        event, terminate, early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
        last = self.last_successful_time
        refs = (ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early), ctypes.byref(last))

        def step(time: float, step_size: float) -> int:
            status = int(do_step(component, time, step_size, True, *refs))
            if status <= 1 and terminate.value:
                return TERMINATE_REQUESTED  # the FMU ends the simulation at last.value
            return status

        return step

    def do_step(self, time: float, step_size: float, *, state_restored_later: bool) -> None:
        self.fmu.doStep(time, step_size, noSetFMUStatePriorToCurrentPoint=not state_restored_later)

    def get_state(self) -> Any:
        return self.fmu.getFMUState()

    def set_state(self, state: Any) -> None:
        self.fmu.setFMUState(state)

    def free_state(self, state: Any) -> None:
        self.fmu.freeFMUState(state)


def api_for(description: ModelDescription, unzipdir: str, name: str) -> Fmi2Api | Fmi3Api:
    """The API object of an FMU's FMI version (2.0 or 3.0)."""
    if description.fmiVersion.startswith("3"):
        return Fmi3Api(description, unzipdir, name)
    return Fmi2Api(description, unzipdir, name)
