"""What the scenario schema cannot express: shapes, finiteness, time grid, consistency of sections.

Run after the schema (:mod:`cosim.scenario.schema`) on the raw mapping; each problem is a line
``dotted.key: expected ..., found ...``. A sea state's ``spectrum`` is checked here too, by the
parser that builds it (:func:`cosim.waves.sea_state.sea_state_mapping_problems`), so a bad sea
state is refused when the file is read, not when the run is prepared.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.errors import InputError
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
        if kind in ("odrc", "regulator"):
            if not isinstance(disturbance, dict):
                problems.append(f"controller.type: {kind} needs a disturbance section (its feedforward acts on xi)")
            if observer is None:
                problems.append(f"controller.observer: required for {kind}: 'ideal' or {{poles: [...]}} or {{kalman: ...}}")
        elif observer is not None and kind in ("lqr", "none"):
            problems.append(f"controller.observer: not used by controller type {kind}")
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
    return problems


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
