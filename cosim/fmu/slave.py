"""One FMU instance as a co-simulation component, over FMPy (FMI 2.0 and 3.0 Co-Simulation).

:class:`FmuSlave` resolves variable names to value references once and checks them (existence,
causality, type), drives the standard lifecycle (instantiate, setup experiment with the FMU's
tolerance, start values, enter/exit initialisation, doStep..., terminate, freeInstance), keeps
the FMU's own log messages (:mod:`cosim.fmu.messages`) and checks every status in one place
(:meth:`FmuSlave._check`), putting the FMU's own words into every failure. The per-step calls go
straight to the FMU's exported functions (:mod:`cosim.fmu.api`) with preallocated arrays bound to
the master's signal buffers: a step of a plant with only real ports costs three foreign calls
and no allocation. Integer and Boolean ports are carried as numbers.
"""

from __future__ import annotations

import ctypes
import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.model_description import ModelDescription, ScalarVariable

from cosim.components import Stepping
from cosim.errors import FMUError
from cosim.fmu.api import KINDS, TERMINATE_REQUESTED, Fmi2Api, Fmi3Api, api_for, port_kind
from cosim.fmu.messages import STATUS_NAMES, MessageLog, register
from cosim.fmu.ref import FmuRef, load_model_description
from cosim.sim.master import SimulationEnded

__all__ = ["STATUS_NAMES", "FmuSlave"]

#: Causalities the master may read as outputs.
READABLE = ("output", "local", "parameter", "calculatedParameter")


def _article(word: str) -> str:
    return "an" if word[:1].lower() in "aeiou" else "a"


#: Extracted copies shared by every instance of one FMU file, by (path, size, mtime); None: off.
_shared_extractions: dict[tuple[str, int, int], str] | None = None


def share_extractions() -> None:
    """From now on, instances of one FMU file in this process share one extracted copy.

    For a process that runs one run after another with the same FMUs (a batch worker): each run
    then skips unzipping its FMUs. The copies are kept until the process ends, in the temporary
    folder, which the worker's parent removes (:mod:`cosim.fmu.archive`).
    """
    global _shared_extractions
    if _shared_extractions is None:
        _shared_extractions = {}


def _extracted(path: Path, name: str) -> tuple[str, bool]:
    """An extracted copy of the FMU at ``path`` and whether the caller owns (and removes) it."""
    from cosim.fmu.archive import extract_fmu

    key = None
    if _shared_extractions is not None:
        info = path.stat()
        key = (str(path.resolve()), info.st_size, info.st_mtime_ns)
        if key in _shared_extractions and Path(_shared_extractions[key]).is_dir():
            return _shared_extractions[key], False
    try:
        folder = str(extract_fmu(path))
    except ValueError as error:
        raise FMUError(f"{name} ({path.name}): {error}") from None
    if key is None:
        return folder, True
    assert _shared_extractions is not None
    _shared_extractions[key] = folder
    return folder, False


class FmuSlave:
    """One FMU instance as a co-simulation component with named inputs and outputs.

    Parameters
    ----------
    fmu
        The FMU: its :class:`~cosim.fmu.ref.FmuRef`, or the path of the ``.fmu`` file.
    name
        Instance name, also used in messages.
    inputs, outputs
        The FMU's own variable names of the inputs the master sets (causality input) and the
        outputs it reads (causality output or local), in the order of the master's buffers.
        Real, Integer, Enumeration and Boolean variables (FMI 3.0: Float64, Int32, Enumeration, Boolean).
    start_values
        Values set before initialisation, by the FMU's variable name.
    scales
        Unit conversions by FMU variable name: FMU value = scale * master value (e.g. 180/pi
        for a pitch the FMU gives in degrees). Inputs are scaled before they are set, outputs
        divided after they are read.
    offsets
        Operating points by FMU variable name: FMU value = scale * master value + offset (a
        plant that reports absolute depth, held at 10 m).
    tolerance
        The tolerance passed to the FMU's solver, if it has one; default the FMU's own
        DefaultExperiment tolerance (none if it declares none).
    description
        The model description, when the caller has read it already.
    """

    feedthrough = False  # outputs at t_k depend on the state only (no direct feedthrough)

    def __init__(
        self,
        fmu: FmuRef | Path | str,
        *,
        name: str,
        inputs: Sequence[str] = (),
        outputs: Sequence[str] = (),
        start_values: Mapping[str, Any] | None = None,
        scales: Mapping[str, float] | None = None,
        offsets: Mapping[str, float] | None = None,
        tolerance: float | None = None,
        description: ModelDescription | None = None,
    ) -> None:
        if isinstance(fmu, FmuRef):
            self.path, description = fmu.path, description or fmu.description
        else:
            self.path = Path(fmu)
        self.name = name
        self.description = description or load_model_description(self.path)
        self.fmi_version = self.description.fmiVersion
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
        offsets = dict(offsets or {})
        unknown = set(offsets) - set(self.input_names) - set(self.output_names)
        if unknown:
            raise FMUError(f"{self.path.name}: offsets given for {sorted(unknown)}, which are not inputs or outputs here")
        # FMU value = scale * master value + offset: an input is scaled, then offset; an output is
        # taken back by its offset, then scaled.
        self._input_offset = np.array([offsets.get(n, 0.0) for n in self.input_names])
        self._output_offset = np.array([offsets.get(n, 0.0) for n in self.output_names])
        found = [self._port_problem(n, "input") for n in self.input_names] + [self._port_problem(n, "output") for n in self.output_names]
        problems = [p for p in found if p]
        if problems:
            raise FMUError("\n".join(problems))
        self._input_kinds = [port_kind(self.variables[n], self.fmi_version) for n in self.input_names]
        self._output_kinds = [port_kind(self.variables[n], self.fmi_version) for n in self.output_names]
        experiment = self.description.defaultExperiment
        declared = experiment.tolerance if experiment is not None else None
        self.tolerance = float(tolerance) if tolerance is not None else (float(declared) if declared is not None else None)
        self.log = MessageLog(name)
        self._log_id = register(self.log)
        self._api: Fmi2Api | Fmi3Api | None = None
        self._instantiated = False
        self._unzipdir: str | None = None
        self._own_unzipdir = True  # False: a copy shared by the process (share_extractions)
        #: How :meth:`restart` re-initialises: ``fmi2Reset``/``fmi3Reset``, or ``new instance`` once that failed.
        self.reinitialisation = ("fmi3" if self.fmi_version.startswith("3") else "fmi2") + "Reset"

    # ------------------------------------------------------------------ variables

    def _port_problem(self, name: str, role: str) -> str | None:
        """Why ``name`` cannot be an input (or output) of the master, or None."""
        where = f"{self.name} ({self.path.name})"
        variable = self.variables.get(name)
        if variable is None:
            return f"{where}: no variable named {name!r}"
        wanted = ("input",) if role == "input" else READABLE
        if variable.causality not in wanted:
            expected = ", ".join(wanted[:-1]) + " or " + wanted[-1] if len(wanted) > 1 else wanted[0]
            return f"{where}: {role} {name!r} must have causality {expected}, but it is {_article(variable.causality)} {variable.causality}"
        if role == "input" and variable.variability in ("constant", "fixed"):
            return f"{where}: input {name!r} is {variable.variability} and cannot be set during the run"
        if port_kind(variable, self.fmi_version) is None:
            kinds = (
                "Float64, Int32, Enumeration or Boolean" if self.fmi_version.startswith("3") else "Real, Integer, Enumeration or Boolean"
            )
            return f"{where}: {role} {name!r} is {_article(variable.type)} {variable.type}; the master connects {kinds} variables"
        return None

    def value_reference(self, name: str) -> int:
        """The value reference of a variable, by name."""
        if name not in self.variables:
            raise FMUError(f"{self.path.name}: no variable named {name!r}")
        return int(self.variables[name].valueReference)

    def default_input(self, port: str) -> float:
        """The value an unconnected input keeps: its start value, in the master's units (0 if none)."""
        variable = self.variables[port]
        index = self.input_names.index(port)
        start = self.start_values.get(port, variable.start)
        if start is None:
            return 0.0
        if isinstance(start, str):
            start = start.strip().lower() in ("true", "1") if variable.type == "Boolean" else float(start)
        return (float(start) - float(self._input_offset[index])) / float(self._input_scale[index])

    # ------------------------------------------------------------------ statuses

    def _status_name(self, status: int | str) -> str:
        prefix = self._api.prefix if self._api is not None else ("fmi3" if self.fmi_version.startswith("3") else "fmi2")
        if isinstance(status, int) and 0 <= status < len(STATUS_NAMES):
            return prefix + STATUS_NAMES[status]
        return str(status)

    def _failure(self, function: str, status: int | str) -> FMUError:
        label = self._status_name(status)
        text = f"{self.name} ({self.path.name}): {function} returned {label}"
        reason = self.log.reason()
        error = FMUError(f"{text}: {reason}" if reason else text)
        error.status = label  # type: ignore[attr-defined]
        return error

    def _ended(self, time: float) -> SimulationEnded:
        """The FMU ended the simulation itself in its last step, having got to ``time``.

        An FMU that logged an error (a message of status Error or Fatal) during the run ended it
        for that error: a failure, as the status alone would have said (PythonFMU's FMUs, whose
        ``do_step`` returns False on failure, answer fmi2Discard with fmi2Terminated true).
        """
        fmi3 = self.fmi_version.startswith("3")
        reason = self.log.reason()
        if self.log.reported_error():
            function = "fmi3DoStep set terminateSimulation" if fmi3 else "fmi2DoStep returned fmi2Discard"
            text = f"{self.name} ({self.path.name}): {function}"
            return SimulationEnded(f"{text}: {reason}" if reason else text, time=time, failed=True)
        how = "fmi3DoStep set terminateSimulation" if fmi3 else "fmi2DoStep returned fmi2Discard with fmi2Terminated"
        text = f"{self.name} ({self.path.name}) ended the simulation at t = {time!r} ({how})"
        return SimulationEnded(f"{text}: {reason}" if reason else text, time=time)

    def _check(self, function: str, status: int) -> None:
        """The one place where a status is judged: Discard, Error and Fatal end the run as a failure;
        a step in which the FMU ends the simulation ends it as complete (:class:`SimulationEnded`)."""
        if status == TERMINATE_REQUESTED:
            assert self._api is not None
            raise self._ended(self._api.last_successful_time.value)
        if status > 1:
            raise self._failure(function, status)

    def _lifecycle(self, function: str, call: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        # FMPy's high-level calls raise on a failing status; turn that into the one failure type.
        from fmpy.fmi1 import FMICallException

        self.log.mark()
        try:
            return call(*args, **kwargs)
        except FMICallException as error:
            raise self._failure(f"{self._api.prefix if self._api else 'fmi'}{function}", error.status) from None

    # ------------------------------------------------------------------ lifecycle

    def setup(self, start_time: float, stop_time: float | None = None) -> None:
        """Instantiate, set up the experiment, set start values and initialise.

        On failure the instance is freed and its extracted files removed before the error is
        raised: nothing is left behind.
        """
        try:
            self._open(start_time, stop_time)
        except BaseException:
            self.terminate()
            raise

    def _open(self, start_time: float, stop_time: float | None) -> None:
        self._unzipdir, self._own_unzipdir = _extracted(self.path, self.name)
        api = api_for(self.description, self._unzipdir, self.name)
        self._api = api
        self.log.mark()
        try:
            api.instantiate(self._log_id)
        except Exception as error:
            reason = self.log.reason() or str(error)
            raise FMUError(f"{self.name} ({self.path.name}): {api.prefix}Instantiate failed: {reason}") from None
        self._instantiated = True
        self._initialise(start_time, stop_time)

    def _initialise(self, start_time: float, stop_time: float | None) -> None:
        """The experiment, the start values and initialisation mode, of a new or a reset instance."""
        api = self._api
        assert api is not None
        self._lifecycle("SetupExperiment", api.setup, start_time, stop_time, self.tolerance)
        for name, value in self.start_values.items():
            self.set_start_value(name, value)
        self._lifecycle("EnterInitializationMode", api.enter_initialization)
        self._lifecycle("ExitInitializationMode", api.exit_initialization)

    def set_start_value(self, name: str, value: Any) -> None:
        """Set one start value by name, converting it to the variable's type."""
        assert self._api is not None
        variable = self.variables.get(name)
        if variable is None:
            raise FMUError(f"{self.path.name}: no variable named {name!r}")
        kind = port_kind(variable, self.fmi_version) or ("string" if variable.type == "String" else None)
        if kind is None:
            raise FMUError(f"{self.name} ({self.path.name}): cannot set {name!r}, {_article(variable.type)} {variable.type}")
        convert = {"real": float, "integer": int, "int64": int, "boolean": bool, "string": str}[kind]
        self._lifecycle(f"Set{variable.type} of {name!r}", self._api.set_values, kind, [variable.valueReference], [convert(value)])

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> Stepping:
        """Bind the master's buffers: inputs are read from, outputs written to, at every step.

        Returns the per-step calls: ``read(t)`` gets the outputs at the communication point t
        into the bound buffer, ``step(t, h)`` sets the bound inputs and advances over [t, t + h].
        """
        if inputs.dtype != np.float64 or outputs.dtype != np.float64:
            raise TypeError("the buffers must be float64 arrays")
        if not (inputs.flags.c_contiguous and outputs.flags.c_contiguous):
            raise TypeError("the buffers must be contiguous")
        self._inputs, self._outputs = inputs, outputs
        read, step = self._hot_path(inputs, outputs)
        return Stepping(read, step)

    # ------------------------------------------------------------------ the hot path

    def _typed_array(self, kind: str, n: int) -> Any:
        assert self._api is not None
        return (self._api.c_type(kind) * max(1, n))()

    def _value_call(self, function: Any, vrs: Any, n: int, values: Any) -> Callable[[], int]:
        """f() -> status of one get or set of ``n`` values, with FMI 3.0's extra count."""
        component = self._api.component if self._api else None
        if self.fmi_version.startswith("3"):
            return lambda: function(component, vrs, n, values, n)
        return lambda: function(component, vrs, n, values)

    def _hot_path(self, inputs: np.ndarray, outputs: np.ndarray) -> tuple[Callable[[float], None], Callable[[float, float], None]]:
        # The per-step calls as closures over local names: attribute look-ups cost as much as
        # the foreign calls themselves at this scale.
        api = self._api
        assert api is not None
        check = self._check
        do_step = api.step_function()
        vr = ctypes.c_uint
        all_real = all(k == "real" for k in self._input_kinds + self._output_kinds)
        step_name = api.step_function_name
        get_name, set_name = api.value_function_names("real")

        if all_real:
            get_real, set_real = api.value_functions("real")
            n_out, n_in = len(self.output_names), len(self.input_names)
            out_vrs = (vr * max(1, n_out))(*[self.value_reference(n) for n in self.output_names])
            in_vrs = (vr * max(1, n_in))(*[self.value_reference(n) for n in self.input_names])
            output_scale, input_scale = self._output_scale, self._input_scale
            output_offset, input_offset = self._output_offset, self._input_offset
            offset_outputs, offset_inputs = bool(output_offset.any()), bool(input_offset.any())
            scale_outputs = bool((output_scale != 1.0).any()) or offset_outputs
            scale_inputs = bool((input_scale != 1.0).any()) or offset_inputs
            source = np.zeros_like(inputs) if scale_inputs else inputs  # the FMU reads a scaled copy
            self._scaled_inputs = source  # keep the memory alive
            get_outputs = self._value_call(get_real, out_vrs, n_out, outputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
            set_inputs = self._value_call(set_real, in_vrs, n_in, source.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
            multiply, add, subtract = np.multiply, np.add, np.subtract

            def read_outputs(time: float) -> None:
                status = get_outputs()
                if status > 1:
                    check(get_name, status)

            def read_scaled(time: float) -> None:
                read_outputs(time)
                if offset_outputs:
                    subtract(outputs, output_offset, out=outputs)
                multiply(outputs, output_scale, out=outputs)

            def read_nothing(time: float) -> None:
                pass

            def step_with_inputs(time: float, step_size: float) -> None:
                status = set_inputs()
                if status > 1:
                    check(set_name, status)
                status = do_step(time, step_size)
                if status > 1:
                    check(step_name, status)

            def step_scaled(time: float, step_size: float) -> None:
                multiply(inputs, input_scale, out=source)
                if offset_inputs:
                    add(source, input_offset, out=source)
                step_with_inputs(time, step_size)

            def step_without_inputs(time: float, step_size: float) -> None:
                status = do_step(time, step_size)
                if status > 1:
                    check(step_name, status)

            read = read_nothing if not n_out else read_scaled if scale_outputs else read_outputs
            step = step_without_inputs if not n_in else step_scaled if scale_inputs else step_with_inputs
            return read, step
        return self._mixed_hot_path(inputs, outputs, do_step)

    def _mixed_hot_path(self, inputs: np.ndarray, outputs: np.ndarray, do_step: Callable[[float, float], int]) -> tuple[Any, Any]:
        """The general case: ports of several kinds, each kind gathered into its own C array."""
        api = self._api
        assert api is not None
        check = self._check
        readers: list[Callable[[], None]] = []
        writers: list[Callable[[], None]] = []
        for kind in (k for k in KINDS if k in self._input_kinds + self._output_kinds):
            get, put = api.value_functions(kind)
            out_index = [i for i, k in enumerate(self._output_kinds) if k == kind]
            in_index = [i for i, k in enumerate(self._input_kinds) if k == kind]
            if out_index:
                readers.append(self._kind_reader(kind, get, out_index, outputs, check))
            if in_index:
                writers.append(self._kind_writer(kind, put, in_index, inputs, check))

        def read(time: float) -> None:
            for reader in readers:
                reader()

        def step(time: float, step_size: float) -> None:
            for writer in writers:
                writer()
            status = do_step(time, step_size)
            if status > 1:
                check(api.step_function_name, status)

        return read, step

    def _kind_reader(self, kind: str, get: Any, index: list[int], outputs: np.ndarray, check: Any) -> Callable[[], None]:
        assert self._api is not None
        vrs = (ctypes.c_uint * len(index))(*[self.value_reference(self.output_names[i]) for i in index])
        values = self._typed_array(kind, len(index))
        call = self._value_call(get, vrs, len(index), values)
        view = np.ctypeslib.as_array(values)[: len(index)]
        positions = np.array(index, dtype=np.intp)
        scale, offset = self._output_scale[positions], self._output_offset[positions]
        function = self._api.value_function_names(kind)[0]

        def reader() -> None:
            status = call()
            if status > 1:
                check(function, status)
            outputs[positions] = (view - offset) * scale

        return reader

    def _kind_writer(self, kind: str, put: Any, index: list[int], inputs: np.ndarray, check: Any) -> Callable[[], None]:
        assert self._api is not None
        vrs = (ctypes.c_uint * len(index))(*[self.value_reference(self.input_names[i]) for i in index])
        values = self._typed_array(kind, len(index))
        view = np.ctypeslib.as_array(values)
        call = self._value_call(put, vrs, len(index), values)
        positions = np.array(index, dtype=np.intp)
        scale, offset = self._input_scale[positions], self._input_offset[positions]
        function = self._api.value_function_names(kind)[1]

        def writer() -> None:
            signal = inputs[positions] * scale + offset
            if kind in ("integer", "int64"):
                view[: len(positions)] = np.rint(signal)
            elif kind == "boolean":
                view[: len(positions)] = signal != 0.0
            else:
                view[: len(positions)] = signal
            status = call()
            if status > 1:
                check(function, status)

        return writer

    # ------------------------------------------------------------------ the compiled loop

    def native_unsupported(self) -> str | None:
        """Why the compiled loop cannot run this FMU (it carries real ports only), or None."""
        kinds = sorted({str(k) for k in self._input_kinds + self._output_kinds if k != "real"})
        if kinds:
            return f"{self.name} ({self.path.name}) has {' and '.join(kinds)} ports, which only the Python loop converts"
        return None

    def native_part(self) -> Any:
        """This bound instance as the compiled loop sees it (:class:`cosim.native.engine.NativePart`)."""
        from cosim.native.codes import Kind
        from cosim.native.engine import NativePart

        api = self._api
        assert api is not None and self.native_unsupported() is None
        get_name, set_name = api.value_function_names("real")
        inputs, outputs = self._input_scale, self._output_scale
        in_offset, out_offset = self._input_offset, self._output_offset
        # An operating point comes with its scales (ones where none is given), as in the Python loop.
        scale_inputs, scale_outputs = bool((inputs != 1.0).any() or in_offset.any()), bool((outputs != 1.0).any() or out_offset.any())
        fmi3 = self.fmi_version.startswith("3")
        return NativePart(
            kind=Kind.FMI3 if fmi3 else Kind.FMI2,
            n_in=len(self.input_names),
            n_out=len(self.output_names),
            instance=int(api.component),  # FMPy returns the instance as the integer of a c_void_p
            get_values=api.address(get_name),
            set_values=api.address(set_name),
            do_step=api.address(api.step_function_name),
            get_boolean_status=0 if fmi3 else api.address("fmi2GetBooleanStatus"),
            get_real_status=0 if fmi3 else api.address("fmi2GetRealStatus"),
            in_vrs=np.array([self.value_reference(n) for n in self.input_names] or [0], dtype=np.uint32),
            out_vrs=np.array([self.value_reference(n) for n in self.output_names] or [0], dtype=np.uint32),
            in_scale=np.ascontiguousarray(inputs) if scale_inputs else None,
            out_scale=np.ascontiguousarray(outputs) if scale_outputs else None,
            in_operating_point=np.ascontiguousarray(in_offset) if in_offset.any() else None,
            out_operating_point=np.ascontiguousarray(out_offset) if out_offset.any() else None,
            keep=[api],
        )

    def native_failure(self, call: str, status: int) -> FMUError:
        """The failure of a call the compiled loop made: ``get``, ``set`` or ``step``."""
        assert self._api is not None
        get_name, set_name = self._api.value_function_names("real")
        function = {"get": get_name, "set": set_name, "step": self._api.step_function_name}[call]
        return self._failure(function, status)

    def native_ended(self, time: float) -> SimulationEnded:
        """The compiled loop's report that this FMU ended the simulation, having got to ``time``."""
        return self._ended(time)

    # ------------------------------------------------------------------ outside the hot path

    def restart(self, start_values: Mapping[str, Any], start_time: float = 0.0) -> None:
        """Re-initialise with other start values: fmi2Reset / fmi3Reset, or a new instance if it fails."""
        self.start_values = dict(start_values)
        if self._api is None:
            self.setup(start_time)
            return
        api = self._api
        if self.reinitialisation.endswith("Reset"):
            try:
                self._lifecycle("Reset", api.reset)
            except FMUError:
                self.reinitialisation = "new instance"
        if self.reinitialisation == "new instance":
            self.terminate()
            self.setup(start_time)
            return
        self._initialise(start_time, None)

    def set_reals(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Set real variables by name (outside the hot path)."""
        assert self._api is not None
        if names:
            vrs = [self.value_reference(n) for n in names]
            self._lifecycle("SetReal", self._api.set_values, "real", vrs, [float(v) for v in values])

    def get_real(self, names: Sequence[str]) -> list[float]:
        """Values of real variables by name (outside the hot path)."""
        assert self._api is not None
        return [float(v) for v in self._lifecycle("GetReal", self._api.get_values, "real", [self.value_reference(n) for n in names])]

    def do_step(self, time: float, step_size: float, *, state_restored_later: bool = False) -> None:
        """One doStep outside the hot path; ``state_restored_later`` passes
        noSetFMUStatePriorToCurrentPoint = false, for probing steps that are undone."""
        assert self._api is not None
        self._lifecycle("DoStep", self._api.do_step, time, step_size, state_restored_later=state_restored_later)

    def save_state(self) -> Any:
        """Get the FMU state: a handle to free with :meth:`free_state`."""
        assert self._api is not None
        return self._lifecycle("GetFMUstate", self._api.get_state)

    def restore_state(self, state: Any) -> None:
        assert self._api is not None
        self._lifecycle("SetFMUstate", self._api.set_state, state)

    def free_state(self, state: Any) -> None:
        if self._api is not None:
            self._lifecycle("FreeFMUstate", self._api.free_state, state)

    @property
    def api(self) -> Fmi2Api | Fmi3Api | None:
        """The version API of the running instance (None before :meth:`setup`)."""
        return self._api

    def terminate(self) -> None:
        """Terminate and free the instance and remove its extracted files; safe after any failure."""
        api, self._api = self._api, None
        try:
            if api is not None and self._instantiated:
                try:
                    api.terminate()
                except Exception:
                    pass
                api.free()
        finally:
            self._instantiated = False
            if self._unzipdir and self._own_unzipdir:
                shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None
