"""Driving the built FMUs through FMPy's low-level FMU2Slave API in the tests.

``LogCapture`` is a set of FMI 2.0 callbacks whose logger records what the FMU logs; ``Slave`` is an
instantiated FMU2Slave addressed by variable names, optionally with a wrong GUID or a captured log.
The fixtures ``unpacked`` and ``open_slave`` (tests/conftest.py) make them per test.
"""

from __future__ import annotations

import re
import zipfile
from collections.abc import Callable
from ctypes import byref
from pathlib import Path

import numpy as np
import pytest
from fmpy import calloc, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
)
from fmpy.logging import addLoggerProxy


class LogCapture:
    """FMI 2.0 callbacks whose logger records (status, category, message)."""

    def __init__(self) -> None:
        self.records: list[tuple[int, str, str]] = []
        self._logger = fmi2CallbackLoggerTYPE(self._log)  # kept alive as long as the callbacks
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))  # formats the variadic message in C, then calls _log

    def _log(self, environment, instance_name, status, category, message) -> None:
        self.records.append((status, category.decode(), message.decode()))

    def text(self) -> str:
        """All messages, one a line."""
        return "\n".join(message for _, _, message in self.records)


class Slave:
    """An instantiated FMU2Slave addressed by variable names.

    guid replaces the modelDescription's GUID passed to fmi2Instantiate; log is False (FMPy's
    default callbacks), True (a new LogCapture) or a LogCapture to record into. ``self.log`` is the
    LogCapture or None.
    """

    def __init__(self, unzipdir: Path, instance: str = "instance", *, guid: str | None = None, log: LogCapture | bool = False) -> None:
        md = read_model_description(str(unzipdir))
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.start = {v.name: v.start for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.log = LogCapture() if log is True else (log or None)
        self.fmu = FMU2Slave(
            guid=guid or md.guid, unzipDirectory=str(unzipdir), modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance
        )
        self.fmu.instantiate(callbacks=self.log.callbacks if self.log else None)

    def initialize(self, parameters: dict[str, float | int] | None = None, *, start_time: float = 0.0) -> Slave:
        """setupExperiment, the parameters (Integer variables by setInteger first, then the rest by
        setReal), enter and exit initialization mode."""
        self.fmu.setupExperiment(startTime=start_time)
        parameters = parameters or {}
        integers = {n: int(v) for n, v in parameters.items() if self.types[n] == "Integer"}
        reals = {n: float(v) for n, v in parameters.items() if self.types[n] != "Integer"}
        if integers:
            self.fmu.setInteger([self.vr[n] for n in integers], list(integers.values()))
        if reals:
            self.set(reals)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def set(self, values: dict[str, float]) -> None:
        self.fmu.setReal([self.vr[n] for n in values], list(values.values()))

    def get(self, names: list[str]) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def refused(self, function: str, call, *args, match: str) -> None:
        """Assert that call(*args) fails with fmi2Error in `function` and logs a message matching `match`."""
        assert self.log is not None, "refused() needs a slave opened with log=True"
        before = len(self.log.records)
        with pytest.raises(FMICallException) as info:
            call(*args)
        assert info.value.status == fmi2Error
        assert info.value.function == function
        new = self.log.records[before:]
        assert new, f"{function} logged nothing"
        status, category, message = new[-1]
        assert status == fmi2Error and category == "logStatusError"
        assert re.search(match, message), message


def fmu_copy(source: Path, target: Path, *, description: Callable[[str], str] | None = None, extra: dict[str, bytes] | None = None) -> Path:
    """``source`` copied to ``target``, its model description edited by ``description`` and the
    ``extra`` entries added (their names exactly as given, hostile ones too)."""
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as copy:
        for info in original.infolist():
            data = original.read(info)
            if info.filename == "modelDescription.xml" and description is not None:
                data = description(data.decode()).encode()
            copy.writestr(info, data)
        for entry, data in (extra or {}).items():
            copy.writestr(zipfile.ZipInfo(entry), data)
    return target


def build_python_fmu(source: Path, out_dir: Path, *, name: str, stem: str, state_handling: bool = True) -> Path:
    """Build the PythonFMU model in the file ``source`` into ``out_dir/<name>.fmu``.

    The script is copied under the module name ``stem`` first, so that the copy inside the FMU
    never clashes with the module as the test suite imported it; the builder's leftovers in
    ``sys.modules`` and ``sys.path`` are removed. ``state_handling`` declares
    canGetAndSetFMUstate and canSerializeFMUstate.
    """
    import sys
    import tempfile

    from pythonfmu.builder import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{stem}-") as temp:
        script = Path(temp) / f"{stem}.py"
        script.write_text(Path(source).read_text(encoding="utf-8"), encoding="utf-8")
        try:
            built = Path(FmuBuilder.build_FMU(script, dest=temp, canGetAndSetFMUstate=state_handling, canSerializeFMUstate=state_handling))
        finally:
            sys.modules.pop(script.stem, None)
            while temp in sys.path:
                sys.path.remove(temp)
        target = out_dir / f"{name}.fmu"
        built.replace(target)
    return target
