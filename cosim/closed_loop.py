"""Assemble a scenario into the closed loop: plant FMU, wave exosystem FMU, observer, controller.

This is where the vehicle meets the generic master. :func:`prepare` does everything that can
fail on bad input (design synthesis, FMU files and variable names) without instantiating an
FMU, so ``cosim validate`` and the batch runner can refuse a scenario before anything runs;
:func:`run_prepared` then builds the components and runs the master.
"""

from __future__ import annotations

import hashlib
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.control.blocks import DiscreteObserverBlock, StateFeedbackController
from cosim.control.observer import (
    DiscreteObserver,
    discrete_kalman_observer,
    discrete_observer_from_poles,
    observer_gain,
    observer_to_dict,
    zoh_observer,
)
from cosim.control.synthesis import Design, design_lqr, design_odrc, design_regulator
from cosim.errors import ScenarioError, SynthesisError
from cosim.fmu import FmuSlave, load_model_description
from cosim.fmu_build import resolve_fmu
from cosim.gain import MatrixGain
from cosim.master import Connection, Master, RunResult
from cosim.plant_map import CONTRACT_UNITS, DISTURBANCES, FIN, STATES, PlantMapping, resolve_plant_map

DEPTH_OUTPUT = np.array([[0.0, 0.0, 0.0, 1.0]])  # the regulated output y = z
UNITS = {"time": "s", **CONTRACT_UNITS}


@dataclass
class Prepared:
    """A scenario checked and designed, ready to run."""

    scenario: dict[str, Any]
    source: str
    plant_fmu: Path
    wave_fmu: Path | None
    plant_map: PlantMapping
    G: np.ndarray | None
    H: np.ndarray | None
    xi0: np.ndarray | None
    design: Design | None
    design_model: dict[str, Any]
    observer: DiscreteObserver | None
    wave_info: dict[str, Any] = field(default_factory=dict)


def _disturbance(disturbance: dict[str, Any] | None, source: str, key: str = "disturbance") -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None, dict]:
    """G, H, xi0 of a disturbance block, explicit or built from a sea state."""
    if not disturbance:
        return None, None, None, {}
    if "spectrum" in disturbance:
        from cosim.waves import exosystem_from_spectrum

        try:
            exo = exosystem_from_spectrum(
                disturbance["spectrum"],
                depth=disturbance.get("depth"),
                speed=disturbance.get("speed"),
                heading=disturbance.get("heading"),
                where=f"{key}.spectrum",
            )
        except ScenarioError as error:
            raise ScenarioError([f"{source}: {p}" for p in error.problems]) from None
        return exo.G, exo.H, exo.xi0, {"exosystem": exo.to_dict()}
    return (np.array(disturbance["G"], dtype=float), np.array(disturbance["H"], dtype=float),
            np.array(disturbance["xi0"], dtype=float), {})


def _design_model(
    controller: dict[str, Any], plant: dict[str, Any], plant_fmu: Path, source: str
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """A, B for the synthesis and a record of where they came from."""
    model = controller["design_model"]
    if "A" in model:
        return np.array(model["A"], dtype=float), np.array(model["B"], dtype=float), {"source": "scenario A, B"}
    from cosim.plant.design_models import paper_model, remus_model

    if model.get("model") == "paper":
        A, B = paper_model()
        return A, B, {"source": "paper eq. 31"}
    if model.get("model") == "linearize":
        from cosim.linearize import DEFAULT_EPSILON, DEFAULT_TAU, linearize_fmu

        found = linearize_fmu(
            plant_fmu,
            parameters=plant.get("parameters"),
            name_map=plant.get("map"),
            at=model.get("at"),
            tau=model.get("tau", DEFAULT_TAU),
            epsilon=model.get("epsilon", DEFAULT_EPSILON),
            source=f"{source}: controller.design_model",
        )
        record = {**found.to_dict(), "source": f"linearised from the plant FMU {plant_fmu.name}"}
        return np.array(found.A), np.array(found.B), record
    speed = float(model.get("u", plant.get("parameters", {}).get("u", 2.0)))
    A, B = remus_model(u=speed, coefficients=model.get("coefficients"))
    origin = model.get("coefficients", "REMUS coefficients (Prestero 2001)")
    return A, B, {"source": f"linearised from {origin} at u = {speed} m/s"}


def _synthesise(controller: dict[str, Any], A, B, G, H) -> Design | None:
    kind = controller["type"]
    if kind == "none":
        return None
    Q, R, alpha = controller["Q"], controller["R"], float(controller["alpha"])
    if kind == "lqr":
        return design_lqr(A, B, Q, R, alpha=alpha, G=G, H=H)
    if kind == "odrc":
        return design_odrc(A, B, Q, R, alpha=alpha, G=G, H=H)
    return design_regulator(A, B, Q, R, alpha=alpha, G=G, H=H, C=DEPTH_OUTPUT)


def _observer(controller: dict[str, Any], G, H, h: float) -> DiscreteObserver | None:
    spec = controller.get("observer")
    if controller["type"] not in ("odrc", "regulator") or spec in (None, "ideal"):
        return None
    if "kalman" in spec:
        noise = spec["kalman"]
        nxi, p = G.shape[0], H.shape[0]
        W = noise.get("process_noise", 1e-3)
        V = noise.get("measurement_noise", 1e-4)
        W = np.eye(nxi) * W if np.isscalar(W) else W
        V = np.eye(p) * V if np.isscalar(V) else V
        return discrete_kalman_observer(G, H, h=h, process_noise=W, measurement_noise=V)
    poles = [complex(*p) if isinstance(p, list) else p for p in spec["poles"]]
    if spec.get("method") == "zoh":
        return zoh_observer(G, H, observer_gain(G, H, poles), h=h)
    return discrete_observer_from_poles(G, H, poles, h=h)


def prepare(scenario: dict[str, Any], *, source: str) -> Prepared:
    """Design the controller and observer and locate the FMUs; no FMU is instantiated."""
    controller = scenario["controller"]
    G, H, xi0, wave_info = _disturbance(scenario.get("disturbance"), source)
    # The controller may be designed for another sea than the one it meets (a mismatch study).
    G_design, H_design = G, H
    if "design_disturbance" in controller:
        G_design, H_design, _, design_info = _disturbance(controller["design_disturbance"], source, "controller.design_disturbance")
        wave_info["design_exosystem"] = design_info.get("exosystem") or (
            None if G_design is None else {"G": G_design.tolist(), "H": H_design.tolist()})
    plant_fmu = resolve_fmu(scenario["plant"]["fmu"], what=f"{source}: plant.fmu")
    plant_map = resolve_plant_map(
        load_model_description(plant_fmu), plant_fmu, scenario["plant"], source=source, with_disturbance=G is not None
    )
    try:
        if controller["type"] != "none":
            A, B, model_info = _design_model(controller, scenario["plant"], plant_fmu, source)
        else:
            A = B = None
            model_info = {}
        design = _synthesise(controller, A, B, G_design, H_design)
        observer = _observer(controller, G_design, H_design, float(scenario["time"]["step"]))
    except SynthesisError as error:
        raise ScenarioError(f"{source}: controller: {error}") from None
    wave_fmu = resolve_fmu(scenario["disturbance"]["fmu"], what=f"{source}: disturbance.fmu") if G is not None else None
    return Prepared(scenario, source, plant_fmu, wave_fmu, plant_map, G, H, xi0, design, model_info, observer, wave_info)


def _wave_parameters(G: np.ndarray, H: np.ndarray, xi0: np.ndarray) -> dict[str, Any]:
    """Start values of the WaveExosystem FMU for the leading n x n block.

    The FMU's defaults (paper case 1) are non-zero only in the first two states, so setting
    the leading max(n, 2) block overrides every default that matters and leaves the rest zero.
    """
    n = G.shape[0]
    m = max(n, 2)
    pad = lambda a, shape: np.pad(a, [(0, s - d) for s, d in zip(shape, a.shape)])  # noqa: E731
    G, H, xi0 = pad(G, (m, m)), pad(H, (4, m)), pad(xi0, (m,))
    values: dict[str, Any] = {"n": n}
    values.update({f"G[{i + 1},{j + 1}]": float(G[i, j]) for i in range(m) for j in range(m)})
    values.update({f"H[{c + 1},{j + 1}]": float(H[c, j]) for c in range(4) for j in range(m)})
    values.update({f"xi0[{i + 1}]": float(xi0[i]) for i in range(m)})
    return values


def build_components(prepared: Prepared) -> tuple[list, list[Connection], dict[str, str]]:
    """The components, their connections, and the CSV column name of each recorded signal."""
    scenario = prepared.scenario
    mapping = prepared.plant_map
    state_names = [m.name for m in mapping.states]
    plant_inputs = [mapping.fin.name] + [m.name for m in mapping.disturbances] + list(mapping.disturbance_matrix)
    plant = FmuSlave(
        prepared.plant_fmu,
        name="plant",
        inputs=plant_inputs,
        outputs=state_names,
        start_values=scenario["plant"]["parameters"],
        scales=mapping.scales(),
    )
    components: list = [plant]
    connections: list[Connection] = []
    columns = {f"plant.{m.name}": m.contract for m in mapping.states}
    columns["controller.delta_s"] = FIN
    nxi = 0 if prepared.G is None else prepared.G.shape[0]
    xi_names = [f"xi[{i + 1}]" for i in range(nxi)]
    if prepared.G is not None:
        waves = FmuSlave(
            prepared.wave_fmu,
            name="waves",
            outputs=list(DISTURBANCES) + xi_names,
            start_values=_wave_parameters(prepared.G, prepared.H, prepared.xi0),
        )
        components.insert(0, waves)  # before the plant: with Gauss-Seidel the plant sees F at t_k+1
        connections += [Connection(f"waves.{m.contract}", f"plant.{m.name}") for m in mapping.disturbances]
        if mapping.disturbance_matrix:
            targets = list(mapping.disturbance_matrix)
            gain = MatrixGain(np.array(list(mapping.disturbance_matrix.values())), inputs=DISTURBANCES, outputs=targets, name="wave_map")
            components.append(gain)
            connections += [Connection(f"waves.{d}", f"wave_map.{d}") for d in DISTURBANCES]
            connections += [Connection(f"wave_map.{t}", f"plant.{t}") for t in targets]
        columns.update({f"waves.{d}": d for d in DISTURBANCES})
        columns.update({f"waves.{x}": x for x in xi_names})
    design = prepared.design
    if design is not None:
        controller = scenario["controller"]
        n_design = design.K_xi.shape[1] if controller["type"] != "lqr" else 0
        feedforward = [f"xi[{i + 1}]" for i in range(n_design)]
        gain_ff = design.K_xi if feedforward else np.zeros((1, 0))
        block = StateFeedbackController(
            design.K, gain_ff, state_inputs=STATES, feedforward_inputs=feedforward, limit=controller.get("fin_limit")
        )
        components.append(block)
        connections += [Connection(f"plant.{m.name}", f"controller.{m.contract}") for m in mapping.states]
        connections.append(Connection("controller.delta_s", f"plant.{mapping.fin.name}"))
        if feedforward and prepared.observer is not None:
            hat_names = [f"xi_hat[{i + 1}]" for i in range(n_design)]
            observer_spec = controller["observer"]
            initial = observer_spec.get("xi0") if isinstance(observer_spec, dict) else None
            observer = DiscreteObserverBlock(
                prepared.observer.Phi, prepared.observer.L, prepared.observer.H,
                inputs=DISTURBANCES, outputs=hat_names, initial=initial,
            )
            components.append(observer)
            connections += [Connection(f"waves.{d}", f"observer.{d}") for d in DISTURBANCES]
            connections += [Connection(f"observer.{h}", f"controller.{x}") for h, x in zip(hat_names, feedforward)]
            columns.update({f"observer.{h}": h for h in hat_names})
        elif feedforward:  # ideal feedforward: the true exosystem state
            connections += [Connection(f"waves.{x}", f"controller.{x}") for x in xi_names]
    return components, connections, columns


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


@dataclass
class Outcome:
    """A finished run: the recorded rows under their CSV names and the metadata."""

    result: RunResult
    columns: list[str]
    metadata: dict[str, Any]


def run_prepared(prepared: Prepared) -> Outcome:
    """Run a prepared scenario through the master."""
    scenario = prepared.scenario
    components, connections, names = build_components(prepared)
    time = scenario["time"]
    master = Master(
        components,
        connections,
        start=time["start"],
        stop=time["stop"],
        step=time["step"],
        algorithm=scenario["master"]["algorithm"],
        record_every=scenario["output"]["every"],
        divergence_limit=scenario["master"]["divergence_limit"],
    )
    began = wallclock.perf_counter()
    result = master.run()
    elapsed = wallclock.perf_counter() - began
    # CSV order: states, fin, forces, exosystem, estimate (the order of `names`).
    order = list(names)
    keep = sorted((i for i, c in enumerate(result.columns) if c in names), key=lambda i: order.index(result.columns[i]))
    columns = [names[result.columns[i]] for i in keep]
    result.data = result.data[:, [0] + [1 + i for i in keep]]
    result.columns = columns
    return Outcome(result, columns, metadata(prepared, result, elapsed))


def metadata(prepared: Prepared, result: RunResult, elapsed: float) -> dict[str, Any]:
    """What a result JSON records beside its CSV."""
    import platform

    import fmpy
    import pandas
    import scipy

    import cosim

    scenario = prepared.scenario
    design = prepared.design
    fmus = {"plant": {"path": str(prepared.plant_fmu), "sha256": sha256_of(prepared.plant_fmu)}}
    if prepared.wave_fmu is not None:
        fmus["disturbance"] = {"path": str(prepared.wave_fmu), "sha256": sha256_of(prepared.wave_fmu)}
    design_info: dict[str, Any] | None = None
    if design is not None:
        design_info = design.to_dict()
        design_info.update(
            {
                "Q": scenario["controller"]["Q"],
                "R": scenario["controller"]["R"],
                "alpha": float(scenario["controller"]["alpha"]),
                "design_model": prepared.design_model,
                "feedforward": "none" if design.kind == "lqr" else
                ("ideal" if scenario["controller"].get("observer") == "ideal" else "observer"),
            }
        )
        if prepared.observer is not None:
            design_info["observer"] = observer_to_dict(prepared.observer)
    return {
        "format": "auv-cosim-result/1",
        "name": scenario["name"],
        "status": result.status,
        "reason": result.reason,
        "steps_completed": result.steps,
        "wall_time_s": elapsed,
        "scenario": scenario,
        "source": prepared.source,
        "design": design_info,
        "fin_limit": scenario["controller"].get("fin_limit"),
        "units": {c: UNITS.get(c, "1") for c in ["time"] + list(result.columns)},
        "fmus": fmus,
        "master": {"algorithm": scenario["master"]["algorithm"], "step": scenario["time"]["step"]},
        "warnings": prepared.plant_map.warnings + result.warnings,
        "plant_map": {
            "fin": vars(prepared.plant_map.fin),
            "states": [vars(m) for m in prepared.plant_map.states],
            "disturbances": [vars(m) for m in prepared.plant_map.disturbances],
            "disturbance_inputs": prepared.plant_map.disturbance_matrix,
        },
        "wave": prepared.wave_info,
        "versions": {
            "cosim": cosim.__version__, "fmpy": fmpy.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "pandas": pandas.__version__, "python": platform.python_version(),
        },
    }


def run_scenario(scenario: dict[str, Any], *, source: str = "scenario") -> Outcome:
    """Prepare and run one resolved scenario."""
    return run_prepared(prepare(scenario, source=source))


__all__ = ["Outcome", "Prepared", "build_components", "prepare", "run_prepared", "run_scenario"]
