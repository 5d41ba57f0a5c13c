"""The designed controller and observer as an FMI 2.0 Co-Simulation FMU (``docs/ssp.md``).

:func:`sampled_law` turns a prepared scenario's design into the discrete-time law the
``DepthController`` model of ``fmus/`` computes, and :func:`build_controller_fmu` generates that
model's ``model.yaml`` (the gains and matrices are its parameters' start values), builds it with
the FMU pipeline (:mod:`cosim.fmu.build`) and adds the design record as
``resources/design.json``. With u_k held over [t_k, t_k + h] and the inputs y_k (the plant
measurements) and F_k (the wave channels) at t_k:

.. math::

    u_k = \\mathrm{sat}(-K \\hat x_k - K_\\xi \\hat\\xi_k),\\qquad
    \\hat\\xi_{k+1} = \\Phi_e \\hat\\xi_k + L F_k,\\qquad
    \\hat x_{k+1} = A_d y_k + B_d u_k + E_d F_k \\ (\\text{predict})\\ \\text{or}\\ y_k,

with ``Phi_e = Phi - L H`` (the observer), or ``xi_hat_{k+1} = Phi xi_k`` (``xi_k`` itself without
the prediction) for the ideal feedforward, and ``A_d, B_d, E_d`` the exact sampling of the design
model ``x' = A x + B u + F``. The FMU's output is a function of its state only, so in any FMI
master the control computed from y_k acts from t_{k+1} on; the prediction makes up for that step.
"""

from __future__ import annotations

import io
import json
import shutil
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from cosim.contract import DISTURBANCE_UNITS, DISTURBANCES, INITIAL_STATES, STATE_UNITS, STATES
from cosim.control import linalg
from cosim.control.law import FEEDFORWARD_MODES, INTEGRAL_MODES, FeedforwardMode, IntegralMode
from cosim.errors import BuildError, InputError
from cosim.sim.prepare import Prepared

__all__ = [
    "CONTROLLER_MODEL",
    "DESIGN_RESOURCE",
    "ExportedController",
    "SampledLaw",
    "build_controller_fmu",
    "controller_model",
    "export_controller",
    "one_step_prediction",
    "read_design",
    "sampled_law",
]

#: The model directory of ``fmus/`` that holds the law (``model.c``); its model.yaml is generated.
CONTROLLER_MODEL = "DepthController"
#: The most exosystem states the DepthController FMU holds (NXI_MAX of fmus/DepthController/model.c).
CONTROLLER_EXOSYSTEM_STATES = 32
#: Where in the FMU the design record lies.
DESIGN_RESOURCE = "resources/design.json"
#: The ``format`` field of that record.
DESIGN_FORMAT = "auv-cosim-controller/1"
#: The ``feedforward`` parameter's codes (model.c).
FEEDFORWARD_CODES = {"none": 0, "observer": 1, "ideal": 2}

Feedforward = Literal["none", "observer", "ideal"]


@dataclass(frozen=True, eq=False)
class SampledLaw:
    """A controller in the sampled form the ``DepthController`` FMU computes.

    Attributes
    ----------
    K : numpy.ndarray
        State gain (4,).
    K_xi : numpy.ndarray
        Feedforward gain (nxi,); empty for LQR.
    feedforward : str
        ``"none"``, ``"observer"`` or ``"ideal"``.
    Phi_e, L : numpy.ndarray or None
        The observer's update ``xi_hat_{k+1} = Phi_e xi_hat_k + L F_k`` with ``Phi_e = Phi - L H``
        formed as the Python observer block forms it (same bits); ``"observer"`` only.
    Phi : numpy.ndarray or None
        ``expm(G h)`` of the exosystem the run meets, the ideal feedforward's one-step prediction.
    A_d, B_d, E_d : numpy.ndarray
        The design model sampled with u and F held: (4, 4), (4,), (4, 4).
    h : float
        The communication step everything is discretised for.
    fin_limit : float or None
        Saturation ``|u| <= fin_limit`` (None: none).
    x_hat0, xi_hat0 : numpy.ndarray
        The state the first control is computed from: the plant's initial state and the initial
        estimate (the exosystem's xi0 for the ideal feedforward).
    predict : bool
        Whether x_hat is the design model's prediction (True) or the last measurement.
    anti_windup, integral_mode, k_i, fin_rate_limit, tracking_time
        The law's yielding feedforward, integral action on the depth (gain k_i, 0: none), rate
        limit [rad/s] (None: none) and back-calculation time [s], as ``cosim.control.law.LawSpec``.
    """

    K: np.ndarray
    K_xi: np.ndarray
    feedforward: Feedforward
    Phi_e: np.ndarray | None
    L: np.ndarray | None
    Phi: np.ndarray | None
    A_d: np.ndarray
    B_d: np.ndarray
    E_d: np.ndarray
    h: float
    fin_limit: float | None
    x_hat0: np.ndarray
    xi_hat0: np.ndarray
    predict: bool
    anti_windup: FeedforwardMode = "none"
    k_i: float = 0.0
    integral_mode: IntegralMode = "none"
    fin_rate_limit: float | None = None
    tracking_time: float = 1.0

    @property
    def nxi(self) -> int:
        """The number of exosystem states the feedforward uses."""
        return int(self.K_xi.shape[0])


def one_step_prediction(A: np.ndarray, B: np.ndarray, *, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact sampling of ``x' = A x + B u + F`` with u and F held over a step h.

    .. math::

        x_{k+1} = A_d x_k + B_d u_k + E_d F_k,\\qquad
        \\begin{bmatrix} A_d & B_d & E_d \\end{bmatrix}
        = \\begin{bmatrix} I & 0 & 0 \\end{bmatrix}
          \\exp\\left(\\begin{bmatrix} A & B & I \\\\ 0 & 0 & 0 \\end{bmatrix} h\\right).

    Returns
    -------
    A_d, B_d, E_d
        Shapes (n, n), (n,), (n, n) for a single input u.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n = A.shape[0]
    if B.shape[1] != 1:
        raise InputError(f"one_step_prediction: expected one control input (B of shape ({n}, 1)) but found {B.shape}")
    augmented = np.zeros((2 * n + 1, 2 * n + 1))
    augmented[:n, :n] = A
    augmented[:n, n] = B[:, 0]
    augmented[:n, n + 1 :] = np.eye(n)
    top = linalg.expm(augmented * h)[:n]
    return top[:, :n].copy(), top[:, n].copy(), top[:, n + 1 :].copy()


def _initial_state(prepared: Prepared, warnings: list[str]) -> np.ndarray:
    """The plant's state at t_0 in contract units, from its operating point: its initial-state
    parameters (FMU values, less the state's ``plant.map`` offset), else 0."""
    scenario = prepared.scenario
    variables = {v.name: v for v in prepared.plant.description.modelVariables}
    operating_point = {m.contract: m.offset for m in prepared.plant_map.states}
    values = []
    for contract, state in zip(INITIAL_STATES, STATES):
        signal = prepared.plant_map.initial_states.get(contract)
        if signal is None:
            warnings.append(f"the plant FMU has no parameter for {contract}: the controller assumes {contract} = 0 for its first control")
            values.append(0.0)
            continue
        start = scenario.plant.parameters.get(signal.name, variables[signal.name].start)
        values.append((float(start if start is not None else 0.0) - operating_point[state]) / signal.scale)
    return np.array(values)


def sampled_law(prepared: Prepared, *, predict: bool = True) -> tuple[SampledLaw, list[str]]:
    """The sampled law of a prepared scenario's controller, and warnings about it.

    Raises
    ------
    InputError
        The scenario has no controller (``type: none``).
    """
    from cosim.control.blocks import DiscreteObserverBlock

    scenario = prepared.scenario
    controller = scenario.controller
    design, plant = prepared.design, prepared.design_plant
    if design is None or plant is None:
        what = {
            "none": "'none' has no controller to export",
            "python": "python is a Python object, which the DepthController FMU cannot compute",
            "mpc": "mpc solves a QP at every sample, which the DepthController FMU does not (docs/ssp.md)",
            "fmu": "fmu is an FMU already: use it as it is",
        }[controller.type]
        raise InputError(f"{scenario.source}: controller.type: {what}; expected lqr, odrc or regulator")
    spec = prepared.law.spec if prepared.law is not None else None
    if prepared.law is not None and (prepared.law.reference is not None or prepared.law.bias is not None):
        what = "a depth command (reference)" if prepared.law.reference is not None else "controller.bias_estimate"
        raise InputError(
            f"{scenario.source}: {'reference' if prepared.law.reference is not None else 'controller.bias_estimate'}: {what} is not "
            "in the DepthController FMU, which takes the measured state and wave channels only (docs/ssp.md); anti-windup, "
            "integral action and a fin rate limit are"
        )
    warnings: list[str] = []
    h = scenario.time.step
    A_d, B_d, E_d = one_step_prediction(plant[0], plant[1], h=h)
    # A wave channel the plant does not take (plant.map F_*: null) is no disturbance of the prediction.
    taken = {signal.contract for signal in prepared.plant_map.disturbances}
    E_d[:, [i for i, channel in enumerate(DISTURBANCES) if channel not in taken]] = 0.0
    feedforward: Feedforward = "none" if controller.type == "lqr" else ("observer" if prepared.observer is not None else "ideal")
    nxi = 0 if feedforward == "none" else int(design.K_xi.shape[1])
    if nxi > CONTROLLER_EXOSYSTEM_STATES:
        raise InputError(
            f"{scenario.source}: disturbance: the design has {nxi} exosystem states, and the DepthController FMU holds at most "
            f"{CONTROLLER_EXOSYSTEM_STATES}; design on the strongest {CONTROLLER_EXOSYSTEM_STATES // 2} components "
            "(disturbance.spectrum.design_components, docs/sea-states.md) to export it"
        )
    K_xi = np.asarray(design.K_xi, dtype=float).reshape(-1)[:nxi]
    Phi_e = L = Phi = None
    xi_hat0 = np.zeros(nxi)
    if feedforward == "observer":
        assert prepared.observer is not None
        observer = prepared.observer
        block = DiscreteObserverBlock(
            observer.Phi, observer.L, observer.H, inputs=DISTURBANCES, outputs=[f"xi_hat[{i + 1}]" for i in range(nxi)]
        )
        # The block's own stacked matrix [Phi - L H, L]: the FMU then computes the same bits.
        Phi_e, L = block.matrix[:, :nxi].copy(), block.matrix[:, nxi:].copy()
        if controller.observer is not None and controller.observer.xi0 is not None:
            xi_hat0 = np.array(controller.observer.xi0, dtype=float)
    elif feedforward == "ideal":
        exo = prepared.exosystem
        if exo is None or exo.G.shape[0] != nxi:
            found = "no disturbance" if exo is None else f"{exo.G.shape[0]} states"
            raise InputError(
                f"{scenario.source}: controller.observer: ideal feedforward needs the exosystem the run meets with the design's "
                f"{nxi} states, found {found}"
            )
        Phi = linalg.expm(exo.G * h)
        xi_hat0 = np.array(exo.xi0, dtype=float)
    law = SampledLaw(
        K=np.asarray(design.K, dtype=float).reshape(-1)[:4] if spec is None else spec.K,
        K_xi=K_xi,
        feedforward=feedforward,
        Phi_e=Phi_e,
        L=L,
        Phi=Phi,
        A_d=A_d,
        B_d=B_d,
        E_d=E_d,
        h=float(h),
        fin_limit=controller.fin_limit,
        x_hat0=_initial_state(prepared, warnings),
        xi_hat0=xi_hat0,
        predict=predict,
        anti_windup="none" if spec is None else spec.feedforward_mode,
        k_i=0.0 if spec is None else spec.k_i,
        integral_mode="none" if spec is None else spec.integral_mode,
        fin_rate_limit=None if spec is None else spec.rate,
        tracking_time=1.0 if spec is None else spec.tracking_time,
    )
    return law, warnings


# ---------------------------------------------------------------------------- the model


def _entry(name: str, causality: str, description: str, **fields: Any) -> dict[str, Any]:
    """One variable of model.yaml (cosim.fmu.build.load_model reads it); None fields are left out."""
    return {"name": name, "causality": causality, **{k: v for k, v in fields.items() if v is not None}, "description": description}


def _matrix(name: str, value: np.ndarray, description: str) -> dict[str, Any]:
    """A fixed parameter array whose start values are ``value`` (a vector, or a matrix row-major)."""
    array = np.asarray(value, dtype=float)
    return _entry(name, "parameter", description, shape=list(array.shape), variability="fixed", start=array.tolist())


def _integer(name: str, value: int, description: str, *, minimum: int, maximum: int) -> dict[str, Any]:
    return _entry(name, "parameter", description, type="Integer", variability="fixed", start=value, min=minimum, max=maximum)


#: The most steps of h an importer takes by default: FMPy's simulate_fmu samples the default
#: experiment at its stepSize only while that gives at most 1000 intervals (it doubles it beyond).
DEFAULT_STEPS = 1000


def default_experiment(h: float, *, start_time: float, stop_time: float) -> dict[str, float]:
    """The controller's DefaultExperiment: the step h, and the scenario's stop time or, when the
    scenario has more than :data:`DEFAULT_STEPS` steps, the end of the first of them, so that an
    importer's defaults step it at h (the only step it takes)."""
    steps = min(DEFAULT_STEPS, max(1, round((stop_time - start_time) / h)))
    stop = start_time + steps * h
    while steps > 1 and (stop - start_time) / h > DEFAULT_STEPS:  # an ulp above the limit doubles it too
        steps -= 1
        stop = start_time + steps * h
    return {"startTime": float(start_time), "stopTime": float(min(stop, stop_time)), "stepSize": float(h)}


def controller_model(law: SampledLaw, *, description: str, stop_time: float, start_time: float = 0.0) -> dict[str, Any]:
    """The ``model.yaml`` of the ``DepthController`` FMU for ``law`` (see ``fmus/DepthController/model.c``).

    The measurements and the wave channels are listed in contract order, as the C code reads
    each group as one vector; the arrays that the law does not use are left out. The FMU steps
    by h only (``canHandleVariableCommunicationStepSize`` false), and its default experiment
    says so (:func:`default_experiment`).
    """
    nxi, ideal = law.nxi, law.feedforward == "ideal"
    variables = [_entry(n, "input", f"measured {n}", unit=u, start=0.0) for n, u in zip(STATES, STATE_UNITS)]
    variables += [_entry(n, "input", f"measured wave channel {n}", unit=u, start=0.0) for n, u in zip(DISTURBANCES, DISTURBANCE_UNITS)]
    if ideal:
        variables.append(_entry("xi", "input", "true exosystem state", shape=[nxi], start=0.0))
    variables.append(_entry("delta_s", "output", "fin command", variability="discrete", unit="rad"))
    if nxi:
        variables.append(_entry("xi_hat", "output", "exosystem state the command uses", shape=[nxi], variability="discrete"))
    variables.append(_entry("x_hat", "local", "plant state the command uses", shape=[4], variability="discrete"))
    variables.append(_matrix("K", law.K.reshape(1, -1), "state gain, delta_s = -K x_hat - K_xi xi_hat"))
    if nxi:
        variables.append(_matrix("K_xi", law.K_xi.reshape(1, -1), "feedforward gain"))
    if law.Phi_e is not None and law.L is not None:
        variables += [_matrix("Phi_e", law.Phi_e, "observer update Phi - L H"), _matrix("L", law.L, "observer gain on F_w .. F_z")]
    if law.Phi is not None:
        variables.append(_matrix("Phi", law.Phi, "exosystem over one step, expm(G h)"))
    variables += [
        _matrix("A_d", law.A_d, "design model sampled: state"),
        _matrix("B_d", law.B_d.reshape(-1, 1), "design model sampled: fin"),
        _matrix("E_d", law.E_d, "design model sampled: wave channels"),
        _matrix("x_hat0", law.x_hat0, "plant state at the start time"),
    ]
    if nxi:
        variables.append(_matrix("xi_hat0", law.xi_hat0, "initial exosystem estimate"))
    limit = 0.0 if law.fin_limit is None else float(law.fin_limit)
    code = FEEDFORWARD_CODES[law.feedforward]
    variables += [
        _entry("fin_limit", "parameter", "|delta_s| <= fin_limit; 0: no limit", variability="fixed", unit="rad", start=limit, min=0.0),
        _entry("h", "parameter", "the communication step the design is discretised for", variability="fixed", unit="s", start=law.h),
        # The design's shape is fixed: min = max, so no master can set another.
        _integer("nxi", nxi, "exosystem states used", minimum=nxi, maximum=nxi),
        _integer("feedforward", code, "0 none (LQR), 1 observer, 2 ideal", minimum=code, maximum=code),
        _integer(
            "predict", int(law.predict), "1: x_hat is the design model's one-step prediction; 0: the last measurement", minimum=0, maximum=1
        ),
    ]
    rate = 0.0 if law.fin_rate_limit is None else float(law.fin_rate_limit)
    ff_mode, integral_mode = FEEDFORWARD_MODES[law.anti_windup], INTEGRAL_MODES[law.integral_mode]
    variables += [
        _entry(
            "fin_rate_limit",
            "parameter",
            "|delta_s'| <= fin_rate_limit; 0: no limit",
            variability="fixed",
            unit="rad/s",
            start=rate,
            min=0.0,
        ),
        _integer("ff_mode", ff_mode, f"how K_xi xi_hat yields to a saturated fin: {_codes(FEEDFORWARD_MODES)}", minimum=0, maximum=4),
        _entry(
            "k_i", "parameter", "integral gain on the depth error, delta_s includes -k_i eta; 0: none", variability="fixed", start=law.k_i
        ),
        _integer("integral_mode", integral_mode, f"integral anti-windup: {_codes(INTEGRAL_MODES)}", minimum=0, maximum=2),
        _entry(
            "tracking_time",
            "parameter",
            "time constant of the back-calculations",
            variability="fixed",
            unit="s",
            start=law.tracking_time,
            min=1e-9,
        ),
        _entry("eta", "local", "integral of the depth error", variability="discrete"),
        _entry("backcalc", "local", "the feedforward a back-calculation holds back", variability="discrete"),
        _entry("previous", "local", "the last command (the rate limit's start)", variability="discrete", unit="rad"),
    ]
    return {
        "modelIdentifier": CONTROLLER_MODEL,
        "description": description,
        "integrator": "discrete",
        "states": 0,
        "canInterpolateInputs": False,
        "maxOutputDerivativeOrder": 0,
        "canHandleVariableCommunicationStepSize": False,  # model.c refuses any step but h
        "defaultExperiment": default_experiment(law.h, start_time=start_time, stop_time=stop_time),
        "variables": variables,
    }


def _codes(modes: Mapping[str, int]) -> str:
    return ", ".join(f"{code} {name}" for name, code in modes.items())


def _model_text(model: Mapping[str, Any]) -> str:
    text = "# Generated by cosim export-controller (cosim/ssp/controller_fmu.py). Do not edit.\n"
    text += yaml.safe_dump(dict(model), sort_keys=False, width=140)
    # PyYAML reads YAML 1.1, where some float spellings are strings: make sure every number
    # the FMU will hold comes back exactly as it went in.
    if yaml.safe_load(text) != dict(model):
        raise BuildError(f"{CONTROLLER_MODEL} model.yaml does not read back as written")
    return text


def _stage(root: Path, model: Mapping[str, Any]) -> None:
    """A pipeline root holding the shared FMI layer and the controller's model directory."""
    from cosim.toolchain import COMMON_DIR, sources_root

    shutil.copytree(sources_root() / COMMON_DIR, root / COMMON_DIR)
    directory = root / CONTROLLER_MODEL
    directory.mkdir()
    shutil.copy2(sources_root() / CONTROLLER_MODEL / "model.c", directory / "model.c")
    (directory / "model.yaml").write_text(_model_text(model), encoding="utf-8")


def _built_fmu(model: Mapping[str, Any]) -> Path:
    """The controller built into the FMU cache, keyed like the built-in FMUs by its source hash."""
    from cosim.fmu.build import ensure_fmu

    with tempfile.TemporaryDirectory(prefix="cosim-controller-") as temp:
        root = Path(temp)
        _stage(root, model)
        return ensure_fmu(CONTROLLER_MODEL, root=root)


def build_controller_fmu(law: SampledLaw, out: Path, *, description: str, record: Mapping[str, Any], stop_time: float) -> Path:
    """Build ``law`` as an FMU at ``out`` (written atomically) with ``record`` as its design resource."""
    from cosim.files import atomic_write
    from cosim.sim.result_files import metadata_text

    built = _built_fmu(controller_model(law, description=description, stop_time=stop_time))
    with zipfile.ZipFile(built) as archive:
        members = [(info.filename, archive.read(info.filename)) for info in archive.infolist()]
    members.append((DESIGN_RESOURCE, metadata_text(record).encode("utf-8")))

    from cosim.fmu.build import write_archive

    atomic_write(Path(out), lambda partial: write_archive(partial, members))
    return Path(out)


# ---------------------------------------------------------------------------- from a scenario


@dataclass(frozen=True)
class ExportedController:
    """A controller FMU written by :func:`export_controller`."""

    path: Path
    law: SampledLaw
    record: dict[str, Any]
    warnings: list[str]


def _law_record(law: SampledLaw) -> dict[str, Any]:
    def plain(value: np.ndarray | None) -> Any:
        return None if value is None else np.asarray(value, dtype=float).tolist()

    return {
        "feedforward": law.feedforward,
        "predict": law.predict,
        "h": law.h,
        "fin_limit": law.fin_limit,
        "K": plain(law.K),
        "K_xi": plain(law.K_xi),
        "Phi_e": plain(law.Phi_e),
        "L": plain(law.L),
        "Phi": plain(law.Phi),
        "A_d": plain(law.A_d),
        "B_d": plain(law.B_d),
        "E_d": plain(law.E_d),
        "x_hat0": plain(law.x_hat0),
        "xi_hat0": plain(law.xi_hat0),
        "anti_windup": law.anti_windup,
        "k_i": law.k_i,
        "integral_mode": law.integral_mode,
        "fin_rate_limit": law.fin_rate_limit,
        "tracking_time": law.tracking_time,
    }


def _description(prepared: Prepared, law: SampledLaw, scenario_sha256: str | None) -> str:
    scenario = prepared.scenario
    controller = scenario.controller
    assert prepared.design is not None
    observer = prepared.observer.kind if prepared.observer is not None else ""
    kind = {"none": "", "observer": f" with observer ({observer})", "ideal": " with ideal feedforward"}
    worst = max(e.real for e in prepared.design.closed_loop_eigenvalues)
    delay = "delay compensated by the design model's prediction" if law.predict else "one-step delay accepted"
    origin = f"{Path(scenario.source).name} (sha256 {scenario_sha256})" if scenario_sha256 else scenario.source
    return (
        f"{controller.type.upper()}{kind[law.feedforward]} of scenario {scenario.name}: alpha = {controller.alpha:g}, "
        f"Re eig(A - B K) <= {worst:.6g}, h = {law.h:g} s, {delay}; exported by auv-cosim from {origin}; design in {DESIGN_RESOURCE}"
    )


def export_controller(prepared: Prepared, out: Path, *, predict: bool = True) -> ExportedController:
    """Write the controller of a prepared scenario as an FMU at ``out``.

    Raises
    ------
    InputError
        The scenario has no controller, or its ideal feedforward cannot be sampled.
    BuildError
        The FMU could not be compiled.
    """
    from cosim.fmu.ref import sha256_file
    from cosim.sim.metadata import design_metadata, package_versions

    scenario = prepared.scenario
    law, warnings = sampled_law(prepared, predict=predict)
    source = Path(scenario.source)
    scenario_sha256 = sha256_file(source) if source.is_file() else None
    record = {
        "format": DESIGN_FORMAT,
        "scenario": {"name": scenario.name, "source": scenario.source, "sha256": scenario_sha256, "document": scenario.document},
        "controller": {"type": scenario.controller.type, "feedforward": law.feedforward},
        "design": design_metadata(prepared),
        "design_plant": {"A": prepared.design_plant[0].tolist(), "B": prepared.design_plant[1].tolist()} if prepared.design_plant else None,
        "sampled_law": _law_record(law),
        "warnings": warnings,
        "versions": package_versions(),
    }
    description = _description(prepared, law, scenario_sha256)
    path = build_controller_fmu(law, out, description=description, record=record, stop_time=scenario.time.stop)
    return ExportedController(path, law, record, warnings)


def read_design(fmu: Path) -> dict[str, Any]:
    """The design record of an exported controller FMU."""
    with zipfile.ZipFile(fmu) as archive, archive.open(DESIGN_RESOURCE) as handle:
        return json.load(io.TextIOWrapper(handle, encoding="utf-8"))
