"""What the scenario schema cannot express: shapes, finiteness, time grid, consistency of sections.

Run after the schema (:mod:`cosim.scenario.schema`) on the raw mapping; each problem is a line
``dotted.key: expected ..., found ...``. A sea state's ``spectrum`` is checked here too, by the
parser that builds it (:func:`cosim.waves.sea_state.sea_state_mapping_problems`), so a bad sea
state is refused when the file is read, not when the run is prepared.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from cosim.errors import InputError
from cosim.scenario.model import CONTROLLER_TYPES, DESIGNED_TYPES, FEEDFORWARD_TYPES, PLUGIN_TYPES
from cosim.scenario.schema import dotted
from cosim.time_grid import step_count

__all__ = ["semantic_problems"]


def _shape(value: Any) -> tuple[int, ...] | None:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return array.shape


def _expect_shape(problems: list[str], key: str, value: Any, shape: tuple[int, ...]) -> None:
    found = _shape(value)
    if found != shape:
        shown = " x ".join(map(str, shape))
        got = "a ragged list" if found is None else (" x ".join(map(str, found)) or "a scalar")
        problems.append(f"{key}: expected a {shown} {'matrix' if len(shape) == 2 else 'vector'} but found {got}")


def _non_finite(value: Any, path: list[Any]) -> list[str]:
    """Every NaN or infinity in a YAML tree (YAML's .nan and .inf are numbers to the schema)."""
    if isinstance(value, float) and not math.isfinite(value):
        return [f"{dotted(path)}: expected a finite number but found {value!r}"]
    if isinstance(value, dict):
        return [p for key, item in value.items() for p in _non_finite(item, path + [key])]
    if isinstance(value, list):
        return [p for i, item in enumerate(value) for p in _non_finite(item, path + [i])]
    return []


def semantic_problems(data: dict[str, Any]) -> list[str]:
    """Problems that the schema cannot express: shapes, consistency between sections."""
    problems: list[str] = _non_finite(data, [])
    time = data.get("time", {})
    start, stop, step = time.get("start", 0.0), time.get("stop"), time.get("step")
    if all(isinstance(v, (int, float)) for v in (start, stop, step)) and step > 0:
        try:
            step_count(start, stop, step)
        except InputError as error:
            problems += error.problems
    disturbance = data.get("disturbance")
    nxi = _disturbance_problems(problems, disturbance, "disturbance")
    controller = data.get("controller")
    if isinstance(controller, dict):
        kind = controller.get("type")
        model = controller.get("design_model", {})
        if isinstance(model, dict):
            if ("A" in model) != ("B" in model):
                problems.append("controller.design_model: expected both A and B")
            if "A" in model:
                _expect_shape(problems, "controller.design_model.A", model["A"], (4, 4))
            if "B" in model:
                _expect_shape(problems, "controller.design_model.B", model["B"], (4, 1))
            # A coefficient file goes with the REMUS linearisation, alone or as model: remus.
            chosen = [
                k
                for k in ("A", "model", "coefficients")
                if k in model and not (k == "model" and model[k] == "remus" and "coefficients" in model)
            ]
            if len(chosen) > 1:
                problems.append(f"controller.design_model: expected one of A/B, model or coefficients (with model: remus), found {chosen}")
            if "u" in model and not (model.get("model") == "remus" or "coefficients" in model):
                problems.append("controller.design_model.u: only used with model: remus or coefficients")
            for key in ("at", "tau", "epsilon"):
                if key in model and model.get("model") != "linearize":
                    problems.append(f"controller.design_model.{key}: only used with model: linearize")
        if "Q" in controller:
            _expect_shape(problems, "controller.Q", controller["Q"], (4, 4))
        if "R" in controller:
            _expect_shape(problems, "controller.R", controller["R"], (1, 1))
        observer = controller.get("observer")
        if "design_disturbance" in controller:
            if not isinstance(disturbance, dict):
                problems.append("controller.design_disturbance: needs a disturbance section to run in")
            designed = controller["design_disturbance"]
            nxi = (
                _disturbance_problems(problems, designed, "controller.design_disturbance", needs_initial_state=False)
                if designed is not None
                else None
            )
            if designed is None and kind in ("odrc", "regulator"):
                problems.append(f"controller.design_disturbance: null (no feedforward) contradicts controller.type {kind}; use lqr")
            if designed is not None and observer == "ideal":
                problems.append(
                    "controller.observer: 'ideal' feeds the true sea's state, which a design for another sea cannot use; give poles or kalman"
                )
        if kind in FEEDFORWARD_TYPES:
            if not isinstance(disturbance, dict):
                problems.append(f"controller.type: {kind} needs a disturbance section (its feedforward acts on xi)")
            if observer is None:
                problems.append(f"controller.observer: required for {kind}: 'ideal' or {{poles: [...]}} or {{kalman: ...}}")
        elif kind == "mpc" and observer is not None and not (isinstance(observer, dict) and set(observer) == {"kalman"}):
            problems.append(
                "controller.observer: the MPC has its own Kalman observer: give {kalman: {process_noise, measurement_noise}} or nothing"
            )
        elif observer is not None and kind in CONTROLLER_TYPES and kind != "mpc":
            problems.append(f"controller.observer: not used by controller type {kind}")
        if "mpc" in controller and kind != "mpc":
            problems.append(f"controller.mpc: only used with controller type mpc, not {kind}")
        problems += _plugin_problems(controller, kind)
        problems += _law_problems(controller, kind)
        if isinstance(observer, dict):
            if ("poles" in observer) == ("kalman" in observer):
                problems.append("controller.observer: expected exactly one of poles or kalman")
            if nxi is not None and "poles" in observer and len(observer["poles"]) != nxi:
                problems.append(
                    f"controller.observer.poles: expected {nxi} poles (one per exosystem state) but found {len(observer['poles'])}"
                )
            if "kalman" in observer and "method" in observer:
                problems.append("controller.observer.method: only used with poles (the Kalman gain is designed on the sampled exosystem)")
            if nxi is not None and "xi0" in observer and len(observer["xi0"]) != nxi:
                problems.append(f"controller.observer.xi0: expected {nxi} values but found {len(observer['xi0'])}")
    problems += _reference_problems(data.get("reference"), time)
    if data.get("reference") is not None and ((data.get("controller") or {}).get("type", "none") == "none"):
        problems.append(
            "reference: controller type none follows no command; expected a controller (lqr, odrc, regulator, mpc, python or fmu)"
        )
    problems += _offset_problems((data.get("plant") or {}).get("map"))
    plant = data.get("plant") or {}
    if (
        isinstance(plant, dict)
        and plant.get("vehicle")
        and not any(isinstance(v, dict) for v in (plant.get("disturbance_inputs") or {}).values())
    ):
        problems.append("plant.vehicle: the hull the wave loads act on, but no plant.disturbance_inputs entry takes a load ({load: ...})")
    return problems


#: The controller keys each plug-in type needs, and the keys only one of them takes.
_PLUGIN_KEYS = {"python": ("factory",), "fmu": ("fmu",)}
_DESIGN_KEYS = ("Q", "R", "alpha", "design_model", "design_disturbance")


def _plugin_problems(controller: dict[str, Any], kind: Any) -> list[str]:
    """The keys of a controller of one's own: ``factory`` for python, ``fmu`` (and its ``map``) for
    fmu, ``parameters`` for either; none of them for a built-in type."""
    problems = []
    for plugin, keys in _PLUGIN_KEYS.items():
        for key in keys:
            if kind == plugin and key not in controller:
                problems.append(f"controller.{key}: required for controller type {plugin}")
            elif kind != plugin and key in controller:
                problems.append(f"controller.{key}: only used with controller type {plugin}, not {kind}")
    if "map" in controller and kind != "fmu":
        problems.append(f"controller.map: only used with controller type fmu (the controller FMU's variables), not {kind}")
    if "parameters" in controller and kind not in PLUGIN_TYPES:
        problems.append(f"controller.parameters: only used with controller types {' and '.join(PLUGIN_TYPES)}, not {kind}")
    if kind == "fmu":
        problems += [
            f"controller.{key}: not used by controller type fmu (the FMU has its own law)" for key in _DESIGN_KEYS if key in controller
        ]
        for name, value in (controller.get("parameters") or {}).items():
            if not isinstance(value, (int, float, bool, str)):
                problems.append(
                    f"controller.parameters.{name}: expected a number, true or false or text (an FMU start value), found {value!r}"
                )
    return problems


#: The designed controllers' options of their law (docs/scenarios.md).
_LAW_KEYS = ("integral", "anti_windup", "bias_estimate")


def _law_problems(controller: dict[str, Any], kind: Any) -> list[str]:
    """Integral action, anti-windup and the bias estimate belong to the designed controllers;
    anti-windup yields to a limit, so it needs one."""
    problems = []
    for key in _LAW_KEYS:
        if controller.get(key) not in (None, False) and kind not in DESIGNED_TYPES:
            problems.append(f"controller.{key}: only used with controller types {', '.join(DESIGNED_TYPES)}, not {kind}")
    if controller.get("anti_windup") not in (None, False, "none") and controller.get("fin_limit") is None:
        problems.append("controller.anti_windup: the feedforward yields when the fin saturates, so it needs controller.fin_limit")
    if "tracking_time" in controller and controller.get("anti_windup") != "back_calculation":
        problems.append("controller.tracking_time: only used with anti_windup: back_calculation")
    return problems


def _reference_problems(reference: Any, time: Any) -> list[str]:
    """A depth schedule: times increasing and within the run's [start, stop]."""
    if not isinstance(reference, dict) or not isinstance(reference.get("z"), list) or not isinstance(time, dict):
        return []
    problems = []
    start, stop = time.get("start", 0.0), time.get("stop")
    times = [point[0] for point in reference["z"] if isinstance(point, list) and point and isinstance(point[0], (int, float))]
    for i, (earlier, later) in enumerate(itertools.pairwise(times)):
        if not later > earlier:
            problems.append(f"reference.z[{i + 1}]: times must increase, but t = {later!r} follows t = {earlier!r}")
    if isinstance(stop, (int, float)) and isinstance(start, (int, float)):
        for i, t in enumerate(times):
            if not start <= t <= stop:
                problems.append(f"reference.z[{i}]: t = {t!r} is outside the run's time [{start!r}, {stop!r}]")
    return problems


def _offset_problems(name_map: Any) -> list[str]:
    """An offset (the FMU's value where the contract's is zero) belongs to the fin and the states,
    whose operating point it is; a wave channel or an initial state has none."""
    if not isinstance(name_map, dict):
        return []
    return [
        f"plant.map.{key}.offset: an offset is the operating point of the fin or a state (delta_s, w, q, theta, z), not of {key}"
        for key, entry in name_map.items()
        if isinstance(entry, dict) and "offset" in entry and key not in ("delta_s", "w", "q", "theta", "z")
    ]


def _disturbance_problems(problems: list[str], disturbance: Any, key: str, *, needs_initial_state: bool = True) -> int | None:
    """Shape problems of a disturbance block; returns its number of states when known."""
    nxi = None
    if not isinstance(disturbance, dict):
        return None
    has_matrices = any(k in disturbance for k in ("G", "H", "xi0"))
    if has_matrices and "spectrum" in disturbance:
        problems.append(f"{key}: expected either G, H, xi0 or spectrum, not both")
    elif has_matrices:
        # A sea designed for needs no initial state: only G and H go into the synthesis.
        for name in ("G", "H", "xi0") if needs_initial_state else ("G", "H"):
            if name not in disturbance:
                problems.append(f"{key}.{name}: required with G, H{', xi0' if needs_initial_state else ''}")
        G_shape = _shape(disturbance.get("G"))
        if G_shape and len(G_shape) == 2:
            nxi = G_shape[0]
            _expect_shape(problems, f"{key}.G", disturbance["G"], (nxi, nxi))
            if "H" in disturbance:
                _expect_shape(problems, f"{key}.H", disturbance["H"], (4, nxi))
            if "xi0" in disturbance:
                _expect_shape(problems, f"{key}.xi0", disturbance["xi0"], (nxi,))
            from cosim.waves.wave_fmu import exosystem_size_problems  # the wave FMUs' capacities

            problems += exosystem_size_problems(disturbance["G"], key=f"{key}.G")
    elif "spectrum" not in disturbance:
        problems.append(f"{key}: expected G, H, xi0 or spectrum")
    else:
        from cosim.waves.sea_state import sea_state_mapping_problems

        spectrum = disturbance["spectrum"]
        problems += sea_state_mapping_problems(spectrum, where=f"{key}.spectrum")
        if isinstance(spectrum, dict) and isinstance(spectrum.get("components"), int):
            nxi = 2 * spectrum["components"]
    for name in ("depth", "speed", "heading"):
        if name in disturbance and "spectrum" not in disturbance:
            problems.append(f"{key}.{name}: only used with spectrum")
    return nxi
