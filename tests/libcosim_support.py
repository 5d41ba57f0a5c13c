"""Drive FMUs through libcosim (the Open Simulation Platform's co-simulation library) from Python.

A second, independent FMI importer for the tests, and the libcosim side of the benchmarks. The
roles are libcosim's: an execution owns the slaves (FMU instances) and their connections, a
last-value observer reports the values after each step, and an override manipulator writes values
that the execution applies before the next step starts. libcosim's fixed-step algorithm is Jacobi:
every slave steps over [t_k, t_k + h] with the inputs transferred at t_k.

Two things libcosim (libcosimpy 0.0.6) does not let a Python master do, and how this module deals
with them:

- Initialisation happens inside the first ``step()``; libcosimc has no separate "initialise" entry.
  Outputs at t_0 therefore cannot be observed before the first step (the observer reports 0.0),
  and a controller's first command must come from values known beforehand: ``run_controlled``
  takes them as ``initial_measurement`` (for the AUV plants, the outputs at t_0 are the start
  values w0, q0, theta0, z0).
- Time is integer nanoseconds: a step size must be a whole number of nanoseconds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
from libcosimpy._internal import get_last_error_message
from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

NANOSECONDS_PER_SECOND = 1_000_000_000


class LibcosimError(RuntimeError):
    """A libcosim call failed; the message carries libcosim's own last error message."""


def to_nanoseconds(seconds: float) -> int:
    """Whole nanoseconds of a duration, refusing durations that are not a whole number of them."""
    nanoseconds = round(seconds * NANOSECONDS_PER_SECOND)
    if nanoseconds <= 0 or abs(nanoseconds - seconds * NANOSECONDS_PER_SECOND) > 1e-6 * max(1, nanoseconds):
        raise ValueError(f"step size must be a positive whole number of nanoseconds, but was {seconds!r} s")
    return nanoseconds


def _check(ok: bool, what: str) -> None:
    if not ok:
        raise LibcosimError(f"{what} failed: {get_last_error_message()}")


class LibcosimSystem:
    """FMUs connected in one libcosim execution with a fixed step size h.

    Parameters
    ----------
    step_size
        The communication step h in seconds (a whole number of nanoseconds).
    log_level
        libcosim's console log level; its default, debug, prints every step.
    """

    def __init__(self, step_size: float, *, log_level: CosimLogLevel = CosimLogLevel.ERROR) -> None:
        log_output_level(log_level)
        self.step_size = step_size
        self._execution = CosimExecution.from_step_size(to_nanoseconds(step_size))
        self._observer = CosimObserver.create_last_value()
        self._manipulator = CosimManipulator.create_override()
        _check(self._execution.add_observer(self._observer), "adding the last-value observer")
        _check(self._execution.add_manipulator(self._manipulator), "adding the override manipulator")
        self._slaves: dict[str, int] = {}
        self._variables: dict[str, dict[str, tuple[int, CosimVariableType, CosimVariableCausality]]] = {}
        self._keep: list[CosimLocalSlave] = []
        self.steps_taken = 0

    # ------------------------------------------------------------------ building the system

    def add(self, instance: str, fmu: Path | str) -> int:
        """Load an FMU as a slave named ``instance``; return its slave index."""
        if instance in self._slaves:
            raise ValueError(f"instance name {instance!r} is already used")
        slave = CosimLocalSlave(fmu_path=str(Path(fmu).resolve()), instance_name=instance)
        index = self._execution.add_local_slave(slave)
        if index < 0:
            raise LibcosimError(f"loading {fmu} as {instance!r} failed: {get_last_error_message()}")
        self._keep.append(slave)
        self._slaves[instance] = index
        self._variables[instance] = {
            v.name.decode(): (v.reference, CosimVariableType(v.type), CosimVariableCausality(v.causality))
            for v in self._execution.slave_variables(index)
        }
        return index

    def index(self, instance: str) -> int:
        if instance not in self._slaves:
            raise KeyError(f"unknown instance {instance!r}; known: {sorted(self._slaves)}")
        return self._slaves[instance]

    def reference(self, instance: str, name: str) -> int:
        """The value reference of a variable, found by name."""
        self.index(instance)
        variables = self._variables[instance]
        if name not in variables:
            raise KeyError(f"{instance} has no variable {name!r}")
        return variables[name][0]

    def references(self, instance: str, names: Sequence[str]) -> list[int]:
        return [self.reference(instance, name) for name in names]

    def connect(self, source: str, target: str) -> None:
        """Connect the real output ``"instance.variable"`` to the real input ``"instance.variable"``."""
        (out_instance, out_name), (in_instance, in_name) = source.split(".", 1), target.split(".", 1)
        status = self._execution.connect_real_variables(
            self.index(out_instance), self.reference(out_instance, out_name), self.index(in_instance), self.reference(in_instance, in_name)
        )
        _check(status == 0, f"connecting {source} -> {target}")

    def connect_same_names(self, source: str, target: str, names: Sequence[str]) -> None:
        """Connect ``source.name`` to ``target.name`` for each name."""
        for name in names:
            self.connect(f"{source}.{name}", f"{target}.{name}")

    def initial_values(self, instance: str, values: Mapping[str, float | int]) -> None:
        """Start values (parameters, initial inputs), applied by libcosim before initialisation."""
        index = self.index(instance)
        for name, value in values.items():
            reference = self.reference(instance, name)
            kind = self._variables[instance][name][1]
            if kind is CosimVariableType.INTEGER:
                ok = self._execution.integer_initial_value(index, reference, int(value))
            else:
                ok = self._execution.real_initial_value(index, reference, float(value))
            _check(ok, f"setting the initial value {instance}.{name} = {value!r}")

    # ------------------------------------------------------------------ running

    def step(self, count: int = 1) -> None:
        """Advance ``count`` communication steps (the first call also initialises)."""
        _check(self._execution.step(count), f"step {self.steps_taken + 1}")
        self.steps_taken += count

    @property
    def time(self) -> float:
        """The current time in seconds, from libcosim's integer nanoseconds."""
        return self._execution.status().current_time / NANOSECONDS_PER_SECOND

    def read(self, instance: str, names: Sequence[str]) -> np.ndarray:
        """Real values after the last step, from the last-value observer."""
        return np.array(self._observer.last_real_values(self.index(instance), self.references(instance, names)))

    def override(self, instance: str, values: Mapping[str, float]) -> None:
        """Real values that replace the variables' own from the next step on (until overridden again)."""
        ok = self._manipulator.slave_real_values(
            self.index(instance), self.references(instance, list(values)), [float(v) for v in values.values()]
        )
        _check(ok, f"overriding {instance}.{list(values)}")

    def run(self, steps: int, record: Mapping[str, Sequence[str]]) -> dict[str, np.ndarray]:
        """Step ``steps`` times and record the named reals of each instance after each step.

        Row k - 1 of each array holds the values at t_k = k h, k = 1 ... steps (see the module's note
        on t_0).
        """
        out = {instance: np.empty((steps, len(names))) for instance, names in record.items()}
        references = {instance: self.references(instance, names) for instance, names in record.items()}
        for k in range(steps):
            self.step()
            for instance, refs in references.items():
                out[instance][k] = self._observer.last_real_values(self.index(instance), refs)
        return out

    def close(self) -> None:
        """Destroy the execution before the slaves, observer and manipulator it refers to."""
        del self._execution
        self._keep.clear()


def run_controlled(
    system: LibcosimSystem,
    steps: int,
    controller: Callable[[int, np.ndarray], Sequence[float]],
    *,
    plant: str,
    measured: Sequence[str],
    actuated: Sequence[str],
    initial_measurement: Sequence[float],
) -> tuple[np.ndarray, np.ndarray]:
    """A Python controller in the loop: sampled data, through the override manipulator.

    At each t_k the controller maps the plant's measured outputs y_k to the commands u_k =
    controller(k, y_k), which are written to the plant's inputs ``actuated`` and held over
    [t_k, t_k + h]. y_0 is ``initial_measurement``, since libcosim only initialises in the first
    step.

    Returns
    -------
    measurements, commands
        Arrays of shape (steps + 1, len(measured)) for t_0 ... t_N and (steps, len(actuated)).
    """
    measurements = np.empty((steps + 1, len(measured)))
    commands = np.empty((steps, len(actuated)))
    measurements[0] = initial_measurement
    for k in range(steps):
        commands[k] = controller(k, measurements[k])
        system.override(plant, dict(zip(actuated, commands[k])))
        system.step()
        measurements[k + 1] = system.read(plant, measured)
    return measurements, commands
