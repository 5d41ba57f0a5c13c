"""What the master needs of a component, and what the compiled loop needs of one it runs.

A component is an FMU slave (:class:`cosim.fmu.slave.FmuSlave`) or a Python block
(:mod:`cosim.control.blocks`, a plug-in controller): named real ports, a set-up, a binding to the
master's buffers that gives the calls to make at every point (:class:`Stepping`), and an end. The
compiled loop (:mod:`cosim.native.engine`) runs the components that also describe themselves to
it (:class:`CompiledComponent`). These are protocols: a component implements them without
deriving from anything here, and the master checks them with ``isinstance``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from cosim.errors import CosimError

if TYPE_CHECKING:
    from cosim.native.engine import NativePart

__all__ = ["CompiledComponent", "Component", "HasStartValues", "HasStatistics", "SteppedComponent", "Stepping"]


@dataclass(frozen=True)
class Stepping:
    """What the master calls for a bound component at every point: ``read(t)`` makes its outputs
    at t available in its output buffer; ``step(t, h)`` advances it over [t, t + h] with the
    inputs in its input buffer.

    All inputs of a step are gathered before any component steps, so a component may update its
    output buffer in ``step``; the master reads it again before using it.
    """

    read: Callable[[float], None]
    step: Callable[[float, float], None]


class Component(Protocol):
    """What the master needs of a component (an FMU slave or a Python block).

    :meth:`bind` receives the buffers the component reads its inputs from and writes its
    outputs to, and returns the :class:`Stepping` to call at every point; a component whose
    ``bind`` returns None is stepped through its own ``read`` and ``step`` methods
    (:class:`SteppedComponent`).
    """

    name: str
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    feedthrough: bool  # outputs at t_k depend on inputs at t_k (a controller), not only on state

    def setup(self, start_time: float, stop_time: float | None) -> None: ...

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> Stepping | None: ...

    def terminate(self) -> None: ...


@runtime_checkable
class SteppedComponent(Protocol):
    """A component stepped through its own methods (its ``bind`` returns None)."""

    def read(self, time: float) -> None: ...

    def step(self, time: float, step_size: float) -> None: ...


@runtime_checkable
class CompiledComponent(Protocol):
    """A component the compiled loop can run (:mod:`cosim.native.engine`).

    ``native_unsupported()`` says why this instance cannot (None: it can), ``native_part()``
    describes the bound instance to the loop, ``native_failure(call, status)`` is the error of a
    failed call the loop reports (``get``, ``set`` or ``step``).
    """

    def native_unsupported(self) -> str | None: ...

    def native_part(self) -> NativePart: ...

    def native_failure(self, call: str, status: int) -> CosimError: ...


@runtime_checkable
class HasStartValues(Protocol):
    """A component whose unconnected inputs keep a value of its own (an FMU's start values)."""

    def default_input(self, port: str) -> float: ...


@runtime_checkable
class HasStatistics(Protocol):
    """A component that has something to say about its run once it is over (a controller's solver
    record: solves, failures, fallbacks, times), recorded in the result's metadata."""

    def statistics(self) -> dict[str, Any]: ...
