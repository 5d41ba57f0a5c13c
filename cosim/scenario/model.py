"""A scenario in typed form: frozen objects built once from a checked, resolved YAML mapping.

:func:`cosim.scenario.loading.validate` checks a mapping (schema, then semantics) and builds a
:class:`Scenario` from it; code past that boundary reads these fields and never a raw mapping.
The resolved mapping itself is kept as :attr:`Scenario.document`: it is what a result's metadata
records and what a batch's run id hashes, not something to read values from.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from cosim.control.plugins import FactoryRef
from cosim.control.reference import ReferenceSchedule
from cosim.time_grid import step_count
from cosim.waves.sea_state import SeaState

__all__ = [
    "CONTROLLER_TYPES",
    "DESIGNED_TYPES",
    "FEEDFORWARD_TYPES",
    "OBJECT_TYPES",
    "PLUGIN_TYPES",
    "BiasSpec",
    "ControllerSpec",
    "DesignModelSpec",
    "DisturbanceSpec",
    "IntegralSpec",
    "MasterSpec",
    "ObserverSpec",
    "OutputSpec",
    "PlantSpec",
    "Scenario",
    "TimeGrid",
    "field_defaults",
]

ControllerType = Literal["odrc", "lqr", "regulator", "none", "python", "fmu", "mpc"]
#: Every controller type, in the order messages list them.
CONTROLLER_TYPES: tuple[str, ...] = get_args(ControllerType)
#: The types whose gains the workbench designs (Riccati with a prescribed stability degree).
DESIGNED_TYPES = ("odrc", "lqr", "regulator")
#: The types whose law is a Python object made from the scenario's design context: a factory
#: of one's own (python) or the workbench's constrained MPC (mpc, :mod:`cosim.control.mpc`).
OBJECT_TYPES = ("python", "mpc")
#: The designed types whose feedforward acts on the exosystem state xi (they need an observer).
FEEDFORWARD_TYPES = ("odrc", "regulator")
#: Controllers of one's own: a Python object (``factory``) or a controller FMU (``fmu``).
PLUGIN_TYPES = ("python", "fmu")


def field_defaults(kind: type) -> dict[str, Any]:
    """The defaults of a dataclass's fields, by name (the fields that have one): what
    :func:`cosim.scenario.loading.resolve` fills a scenario's mapping with, so that each default
    is written once, here."""
    return {f.name: f.default for f in fields(kind) if f.default is not MISSING}


def _frozen_array(value: Any) -> np.ndarray:
    array = np.array(value, dtype=float)
    array.setflags(write=False)
    return array


def _freeze_arrays(instance: Any, *names: str) -> None:
    """Replace the named fields of a frozen dataclass by read-only float arrays (None stays None)."""
    for name in names:
        value = getattr(instance, name)
        if value is not None:
            object.__setattr__(instance, name, _frozen_array(value))


def _own_mapping(value: Mapping[str, Any] | None) -> dict[str, Any]:
    # A private copy: the dataclass is frozen, its mappings are not shared with the caller. (Not a
    # MappingProxyType, which does not pickle: prepared runs travel to worker processes.)
    return dict(value or {})


@dataclass(frozen=True)
class TimeGrid:
    """The communication grid t_k = start + k step, k = 0 .. steps."""

    stop: float
    step: float
    start: float = 0.0

    @property
    def steps(self) -> int:
        return step_count(self.start, self.stop, self.step)


@dataclass(frozen=True)
class PlantSpec:
    """The plant FMU and how it meets the contract (``docs/contract.md``).

    Attributes
    ----------
    fmu
        A built-in model name or an absolute path to an ``.fmu``.
    tolerance
        The tolerance passed to the FMU's own solver; None: its DefaultExperiment tolerance.
    parameters
        Start values by the FMU's variable names.
    name_map
        ``plant.map``: contract name -> the FMU's name, ``{name, unit | scale}`` or None.
    disturbance_inputs
        FMU input -> its 4 coefficients on [F_w, F_q, F_theta, F_z], or ``{load: heave_force |
        pitch_moment}`` for an input that takes a wave load in newtons.
    vehicle
        ``plant.vehicle``: the hull's ``volume``, ``added_mass_heave``, ``added_mass_pitch``, each a
        number or the name of an FMU parameter holding it (absent: the REMUS coefficients').
    """

    fmu: str
    tolerance: float | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)
    name_map: Mapping[str, Any] = field(default_factory=dict)
    disturbance_inputs: Mapping[str, tuple[float, ...] | Mapping[str, str]] = field(default_factory=dict)
    vehicle: Mapping[str, float | str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", _own_mapping(self.parameters))
        object.__setattr__(self, "name_map", _own_mapping(self.name_map))
        rows = {
            str(k): (dict(v) if isinstance(v, Mapping) else tuple(float(c) for c in v)) for k, v in dict(self.disturbance_inputs).items()
        }
        object.__setattr__(self, "disturbance_inputs", rows)
        object.__setattr__(self, "vehicle", _own_mapping(self.vehicle))


@dataclass(frozen=True)
class DisturbanceSpec:
    """The wave exosystem: explicit G, H, xi0, or a sea state to build them from.

    Exactly one of (``G``, ``H``, ``xi0``) and ``sea_state`` is given. ``depth``, ``speed`` and
    ``heading`` only go with a sea state.
    """

    fmu: str = "WaveExosystem"
    tolerance: float | None = None
    G: np.ndarray | None = None
    H: np.ndarray | None = None
    xi0: np.ndarray | None = None
    sea_state: SeaState | None = None
    depth: float | None = None
    speed: float | None = None
    heading: float | None = None

    def __post_init__(self) -> None:
        _freeze_arrays(self, "G", "H", "xi0")


@dataclass(frozen=True)
class ObserverSpec:
    """How the feedforward gets the exosystem state.

    ``kind`` is ``ideal`` (the true state), ``poles`` (pole placement at ``poles``) or
    ``kalman`` (steady-state Kalman gain from the noise covariances, scalars meaning multiples
    of the identity). ``method`` is ``predictor`` (the exact sampled exosystem) or ``zoh``;
    ``xi0`` the initial estimate (default zero).
    """

    kind: Literal["ideal", "poles", "kalman"]
    poles: tuple[complex, ...] = ()
    process_noise: Any = None
    measurement_noise: Any = None
    method: Literal["predictor", "zoh"] = "predictor"
    xi0: tuple[float, ...] | None = None


@dataclass(frozen=True)
class DesignModelSpec:
    """Where the design model's A, B come from.

    ``model`` is ``matrices`` (``A``, ``B`` given), ``paper`` (eq. 31), ``remus`` (the
    coefficients of ``coefficients``, default the packaged REMUS file, at speed ``u``) or
    ``linearize`` (finite differences of the plant FMU about ``at``, with ``tau``, ``epsilon``).
    """

    model: Literal["matrices", "paper", "remus", "linearize"]
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    coefficients: Path | None = None
    u: float | None = None
    at: Mapping[str, float] = field(default_factory=dict)
    tau: float | None = None
    epsilon: float | None = None

    def __post_init__(self) -> None:
        _freeze_arrays(self, "A", "B")
        object.__setattr__(self, "at", _own_mapping(self.at))


@dataclass(frozen=True)
class IntegralSpec:
    """``controller.integral``: the weight of the depth error's integral in the design, and how
    the integral stops winding up while the fin saturates."""

    weight: float
    anti_windup: Literal["conditional", "back_calculation", "none"] = "conditional"
    tracking_time: float = 1.0


@dataclass(frozen=True)
class BiasSpec:
    """``controller.bias_estimate``: the per-step variances of the Kalman filter on [x; d]."""

    process_noise: float = 1e-10
    bias_noise: float = 1e-11
    measurement_noise: float = 1e-10


@dataclass(frozen=True)
class ControllerSpec:
    """The controller to design and run (``docs/scenarios.md``, controller types).

    ``design_model``, ``Q``, ``R`` are None for ``none`` and ``fmu``; for ``python`` they are
    what the scenario gives (the factory's context), ``design_model`` defaulting to eq. 31. ``designed_for_other_sea`` is true
    when ``controller.design_disturbance`` is given: the synthesis then uses
    ``design_disturbance`` (None: designed for no disturbance) instead of the sea the run meets.
    """

    type: ControllerType
    design_model: DesignModelSpec | None = None
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    alpha: float | None = 0.0  # None: a plug-in's scenario gives none
    observer: ObserverSpec | None = None
    fin_limit: float | None = None
    fin_rate_limit: float | None = None  # [rad/s]
    designed_for_other_sea: bool = False
    design_disturbance: DisturbanceSpec | None = None
    #: ``type: python``: the factory (``FILE.py:NAME`` or ``module:NAME``) and its keyword arguments;
    #: ``type: mpc``: :func:`cosim.control.mpc.make` with the settings of ``controller.mpc``.
    factory: FactoryRef | None = None
    #: ``type: fmu``: the controller FMU, its map (contract name -> the FMU's variable) and start values.
    fmu: str | None = None
    name_map: Mapping[str, Any] = field(default_factory=dict)
    parameters: Mapping[str, Any] = field(default_factory=dict)
    #: The designed types' law: integral action, how the wave feedforward yields to a saturated
    #: fin (``none``, ``drop``, ``priority``, ``scale``, ``back_calculation``), the constant-force estimate.
    integral: IntegralSpec | None = None
    anti_windup: Literal["none", "drop", "priority", "scale", "back_calculation"] = "none"
    tracking_time: float = 1.0
    bias_estimate: BiasSpec | None = None

    def __post_init__(self) -> None:
        _freeze_arrays(self, "Q", "R")
        object.__setattr__(self, "name_map", _own_mapping(self.name_map))
        object.__setattr__(self, "parameters", _own_mapping(self.parameters))

    @property
    def designed(self) -> bool:
        """Whether the workbench designs this controller's gains (lqr, odrc, regulator)."""
        return self.type in DESIGNED_TYPES

    @property
    def feedforward(self) -> Literal["none", "ideal", "observer"]:
        """What the built-in control law's xi comes from (none for lqr, none and plug-ins)."""
        if self.type not in FEEDFORWARD_TYPES:
            return "none"
        return "ideal" if self.observer is not None and self.observer.kind == "ideal" else "observer"


@dataclass(frozen=True)
class MasterSpec:
    algorithm: Literal["jacobi", "gauss-seidel"] = "jacobi"
    divergence_limit: float = 1e6
    #: ``auto``: the compiled loop when every component allows it; ``native`` or ``python`` to insist.
    engine: Literal["auto", "native", "python"] = "auto"


@dataclass(frozen=True)
class OutputSpec:
    csv: Path
    every: int = 1
    #: The columns written after ``time``, in this order; None: every column the run records.
    signals: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Scenario:
    """One run, checked and resolved.

    Attributes
    ----------
    source
        Where it came from, for messages: the file path, or a label.
    document
        The resolved mapping (defaults filled in, paths absolute): what the result's metadata
        records and a batch run's id hashes. Nothing reads values from it; treat it as
        read-only.
    """

    name: str
    time: TimeGrid
    plant: PlantSpec
    disturbance: DisturbanceSpec | None
    controller: ControllerSpec
    master: MasterSpec
    output: OutputSpec
    source: str
    document: dict[str, Any]
    description: str = ""
    #: The depth command (``reference``); None: regulation to the operating point.
    reference: ReferenceSchedule | None = None

    def with_output(self, csv: Path) -> Scenario:
        """The same scenario writing its CSV to ``csv`` (absolute), in the document too."""
        csv = Path(csv).resolve()
        document = copy.deepcopy(self.document)
        document.setdefault("output", {})["csv"] = str(csv)
        return replace(self, output=replace(self.output, csv=csv), document=document)
