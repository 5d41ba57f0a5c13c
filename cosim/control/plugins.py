"""Controllers of one's own: a factory in a Python file or module, the context it is given, and the
block its controller runs in (``docs/controllers.md``).

A scenario names the factory (``controller: {type: python, factory: controllers/pid.py:make,
parameters: {...}}``); :func:`load_controller` imports it and calls ``make(context,
**parameters)``, which returns an object with ``step(t, x, F, ref) -> float``. At every
communication point t_k the loop calls ``step`` with the measured state ``x = [w, q, theta, z]``
at t_k, the four wave channels ``F`` at t_k and the reference depth ``ref`` at t_k, and applies
the returned fin angle over [t_k, t_k + h]: row k's ``delta_s``, the timing of the built-in
controllers. Optional: ``reset()``, called before each run; ``signals`` (names) and
``report()`` (their values after each step), recorded as ``controller.<name>`` columns; ``statistics()``, a mapping recorded in the result's metadata
once the run is over (an MPC's solves, failures and fallbacks).

Every problem of the file (it does not import, the name is missing, the factory raises or returns
something without ``step``) is bad input that names the file and the line; a ``step`` that raises
during the run ends it with its rows kept and the controller's own message and time.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import math
import sys
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from cosim.components import Stepping
from cosim.contract import DISTURBANCES, FIN, REFERENCE, STATES
from cosim.errors import InputError, SimulationError

__all__ = ["ControllerContext", "FactoryRef", "PythonControllerBlock", "factory_ref", "load_controller"]


@dataclass(frozen=True, eq=False)
class ControllerContext:
    """What a factory knows of the run it makes a controller for.

    Attributes
    ----------
    h, start, stop : float
        The communication step and the experiment's times [s].
    A, B : numpy.ndarray
        The scenario's design model (``controller.design_model``, default the paper's eq. 31),
        ``x' = A x + B delta_s + F`` with ``x = [w, q, theta, z]``.
    G, H, xi0 : numpy.ndarray or None
        The design disturbance ``xi' = G xi, F = H xi`` (the sea the run meets, or
        ``controller.design_disturbance``); None without one.
    fin_limit : float or None
        ``controller.fin_limit`` [rad]: the loop limits the returned command to it anyway.
    Q, R, alpha
        ``controller.Q``, ``R``, ``alpha`` when the scenario gives them, else None.
    """

    h: float
    start: float
    stop: float
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray | None = None
    H: np.ndarray | None = None
    xi0: np.ndarray | None = None
    fin_limit: float | None = None
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    alpha: float | None = None


@dataclass(frozen=True)
class FactoryRef:
    """Where a factory is: ``path`` (a ``.py`` file) or ``module`` (importable), and its ``name``.

    ``sha256`` is the file's (a module's source file's) content hash: part of a batch run's id, so
    that a run is redone when the file changes, and how the file travels to Dask workers.
    """

    spec: str  # as the scenario writes it
    name: str
    path: Path | None = None
    module: str | None = None
    sha256: str = ""
    parameters: Mapping[str, Any] = field(default_factory=dict)

    @property
    def shown(self) -> str:
        """The factory as messages name it: the file, or the module."""
        return str(self.path) if self.path is not None else str(self.module)


def factory_ref(spec: str, *, parameters: Mapping[str, Any], base_dir: Path, key: str = "controller.factory") -> FactoryRef:
    """The factory a scenario names: ``FILE.py:NAME`` (relative to ``base_dir``) or ``module:NAME``.

    Raises
    ------
    InputError
        A spec without ``:NAME``, a file that does not exist, a module that is not found.
    """
    where, sep, name = spec.rpartition(":")
    if not sep or not where or not name.isidentifier():
        raise InputError(f"{key}: expected FILE.py:NAME or module:NAME (NAME a Python name), found {spec!r}")
    if where.endswith(".py"):
        path = (base_dir / where).resolve()
        if not path.is_file():
            raise InputError(f"{key}: the file {path} does not exist")
        return FactoryRef(spec, name, path=path, sha256=_sha256(path), parameters=dict(parameters))
    try:
        found = importlib.util.find_spec(where)
    except (ImportError, ValueError) as error:
        raise InputError(f"{key}: the module {where!r} cannot be found ({error})") from None
    if found is None:
        raise InputError(f"{key}: no module named {where!r} (expected FILE.py:NAME or an importable module:NAME)")
    origin = Path(found.origin) if found.origin and found.has_location else None
    return FactoryRef(spec, name, module=where, sha256=_sha256(origin) if origin else "", parameters=dict(parameters))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _line_of(error: BaseException, path: Path | None) -> str:
    """Where in the user's file an exception came from: ``, line N`` (empty if not from it)."""
    if isinstance(error, SyntaxError) and error.filename and path is not None and Path(error.filename) == path:
        return f", line {error.lineno}"
    frames = traceback.extract_tb(error.__traceback__)
    own = [f for f in frames if path is not None and Path(f.filename) == path]
    return f", line {own[-1].lineno}" if own else ""


def _module(ref: FactoryRef, key: str) -> ModuleType:
    """The factory's module: the file imported under a name of its own (its hash), or the module."""
    if ref.module is not None:
        try:
            return importlib.import_module(ref.module)
        except Exception as error:
            raise InputError(f"{key}: importing {ref.module} failed: {type(error).__name__}: {error}") from None
    assert ref.path is not None
    name = f"cosim_controller_{ref.sha256[:16]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ref.path)
    if spec is None or spec.loader is None:
        raise InputError(f"{key}: {ref.path} is not a Python file that can be imported")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # so that the module's own classes pickle and find themselves
    try:
        spec.loader.exec_module(module)
    except BaseException as error:
        del sys.modules[name]
        if not isinstance(error, Exception):
            raise
        raise InputError(f"{key}: {ref.path}{_line_of(error, ref.path)}: importing it failed: {type(error).__name__}: {error}") from None
    return module


def load_controller(ref: FactoryRef, context: ControllerContext, *, key: str = "controller.factory") -> Any:
    """Import the factory and make a controller: ``factory(context, **parameters)``, checked.

    Raises
    ------
    InputError
        Naming the file and the line: the file does not import, it has no such name, the
        factory raises, or it returns an object without a ``step`` method (or with ``signals``
        that are not distinct names, or without the ``report`` that goes with them).
    """
    module = _module(ref, key)
    factory = getattr(module, ref.name, None)
    if factory is None:
        names = sorted(n for n, v in vars(module).items() if callable(v) and not n.startswith("_"))
        raise InputError(f"{key}: {ref.shown} has no {ref.name!r}; its callables are {', '.join(names) or 'none'}")
    if not callable(factory):
        raise InputError(f"{key}: {ref.shown}: {ref.name} is {type(factory).__name__}, not a callable")
    try:
        controller = factory(context, **ref.parameters)
    except Exception as error:
        hint = " (check controller.parameters against its arguments)" if isinstance(error, TypeError) else ""
        raise InputError(
            f"{key}: {ref.shown}{_line_of(error, ref.path)}: {ref.name}(context, **parameters) raised {type(error).__name__}: {error}{hint}"
        ) from None
    problems = _interface_problems(controller)
    if problems:
        raise InputError([f"{key}: {ref.shown}: {ref.name}(...) returned {type(controller).__name__}: {p}" for p in problems])
    return controller


def _interface_problems(controller: Any) -> list[str]:
    if not callable(getattr(controller, "step", None)):
        return ["expected an object with a step(t, x, F, ref) method returning the fin angle"]
    problems = []
    if getattr(controller, "reset", None) is not None and not callable(controller.reset):
        problems.append("its reset is not a method")
    signals = signal_names(controller)
    if signals is None:
        problems.append("its signals must be a list of distinct names (text without commas)")
    elif signals and not callable(getattr(controller, "report", None)):
        problems.append("it has signals but no report() method giving their values")
    return problems


def signal_names(controller: Any) -> tuple[str, ...] | None:
    """The names of the signals a controller reports (empty: none); None if they are not names."""
    signals = getattr(controller, "signals", ())
    if isinstance(signals, str) or not isinstance(signals, Sequence):
        return None
    names = tuple(signals)
    if not all(isinstance(n, str) and n and "," not in n and "\n" not in n for n in names) or len(set(names)) != len(names):
        return None
    return names


class PythonControllerBlock:
    """A controller object in the loop: direct feedthrough, ``delta_s = sat(step(t, x, F, ref))``.

    Parameters
    ----------
    make
        Makes the controller object for a run (called once per block, at construction).
    signals
        The names of the signals the controller reports (its ``report()`` values), recorded
        as the block's outputs after ``delta_s``.
    with_waves
        Whether ``F`` comes from the inputs (else it is zero).
    with_reference
        Whether ``ref`` comes from the last input, ``z_ref`` (else it is 0.0).
    limit
        ``|delta_s| <= limit`` (None: no limit).
    where
        The factory as messages name it (the file).
    """

    feedthrough = True

    def __init__(
        self,
        make: Callable[[], Any],
        *,
        signals: Sequence[str] = (),
        with_waves: bool,
        with_reference: bool = False,
        limit: float | None = None,
        where: str = "controller",
        name: str = "controller",
    ) -> None:
        self.name = name
        self.controller = make()
        self.input_names = (*STATES, *(DISTURBANCES if with_waves else ()), *((REFERENCE,) if with_reference else ()))
        self._with_waves, self._with_reference = with_waves, with_reference
        self.output_names = (FIN, *signals)
        self.limit = math.inf if limit is None else float(limit)
        self._where = where

    def setup(self, start_time: float, stop_time: float | None) -> None:
        reset = getattr(self.controller, "reset", None)
        if reset is not None:
            self._call(reset, start_time, "reset")

    def _call(self, function: Callable[..., Any], t: float, what: str, *args: Any) -> Any:
        try:
            return function(*args)
        except SimulationError:
            raise  # the run's time limit, raised inside the controller's code
        except Exception as error:
            raise SimulationError(f"controller ({self._where}): {what} raised {type(error).__name__}: {error} at t = {t!r}") from None

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> Stepping:
        # x and F are views of the master's buffer, read-only for the controller (copy what you keep).
        n = len(STATES)
        x = inputs[:n]
        F = inputs[n : n + len(DISTURBANCES)] if self._with_waves else np.zeros(len(DISTURBANCES))
        for view in (x, F):
            view.flags.writeable = False
        step, limit, call = self.controller.step, self.limit, self._call
        report = getattr(self.controller, "report", None) if len(outputs) > 1 else None
        n_signals = len(outputs) - 1
        with_reference, last = self._with_reference, len(inputs) - 1

        def read(t: float) -> None:
            u = call(step, t, "step", t, x, F, float(inputs[last]) if with_reference else 0.0)
            try:
                u = float(u)
            except (TypeError, ValueError):
                raise SimulationError(
                    f"controller ({self._where}): step returned {u!r} at t = {t!r}, expected a number (the fin angle)"
                ) from None
            outputs[0] = -limit if u < -limit else limit if u > limit else u
            if report is not None:
                values = call(report, t, "report")
                try:
                    outputs[1:] = values
                except (TypeError, ValueError):
                    raise SimulationError(
                        f"controller ({self._where}): report() returned {values!r} at t = {t!r}, expected {n_signals} numbers"
                    ) from None

        return Stepping(read, _no_step)

    def statistics(self) -> dict[str, Any]:
        """The controller's own record of the run (its optional ``statistics()``), else nothing."""
        own = getattr(self.controller, "statistics", None)
        return dict(own()) if callable(own) else {}

    def terminate(self) -> None:
        pass


def _no_step(time: float, step_size: float) -> None:
    """A controller's state advances in its own step(t, x, F, ref), at each point."""
