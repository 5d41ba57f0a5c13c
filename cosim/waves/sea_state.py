r"""Sea states to wave exosystems: the ``disturbance.spectrum`` mapping of a scenario.

A sea state names a spectrum (JONSWAP or modified Pierson-Moskowitz from Hs and Tp), how many
components to split it into and how, the phases' seed, and how the components reach the plant's
channels (the paper's constant gains, or the long-wave heave force). :func:`parse_sea_state`
checks such a mapping into a :class:`SeaState` and reports every problem at once;
:func:`exosystem_from_sea_state` builds G, H, xi0 from it (``docs/sea-states.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from cosim.contract import MAX_EXOSYSTEM_STATES
from cosim.errors import InputError
from cosim.numbers import is_integer, is_number, number_problem
from cosim.waves.exosystem import Exosystem, depth_attenuation, encounter_problems, exosystem_from_components, strongest_components
from cosim.waves.forces import constant_gain_matrix, long_wave_gain_matrix
from cosim.waves.spectra import (
    DEFAULT_BINS,
    DEFAULT_GAMMA,
    DEFAULT_SEED,
    SPECTRUM_TYPES,
    _jonswap,
    _pierson_moskowitz,
    bins_and_seed_problems,
    components_problems,
    discretise_spectrum,
    omega_range_problems,
    sea_state_problems,
    show,
)

__all__ = [
    "FORCE_MODELS",
    "SPECTRUM_KEYS",
    "SeaState",
    "design_exosystem",
    "exosystem_from_sea_state",
    "exosystem_from_spectrum",
    "parse_sea_state",
    "sea_state_mapping_problems",
]

FORCE_MODELS = ("long_wave",)
#: The keys of a ``spectrum`` mapping.
SPECTRUM_KEYS = ("type", "Hs", "Tp", "gamma", "components", "omega", "bins", "seed", "gains", "force_model", "design_components")


@dataclass(frozen=True)
class SeaState:
    """A checked ``spectrum`` mapping, defaults filled in.

    Attributes
    ----------
    type
        ``jonswap`` or ``pierson_moskowitz``.
    hs, tp
        Significant wave height [m] and peak period [s].
    gamma
        JONSWAP peak enhancement (None for Pierson-Moskowitz, which ignores it).
    components
        Number of wave components l (2 l exosystem states).
    omega
        The discretised frequency range (lo, hi) [rad/s].
    bins
        ``equal_energy`` or ``equal_width``.
    seed
        Seed of the phases.
    gains
        The paper's constant channel gains [T_w, T_q, T_theta, T_z], or None.
    force_model
        ``long_wave``, or None when ``gains`` are given.
    design_components
        Design the controller and observer on this many of the strongest components
        (:func:`design_exosystem`), or None: on all of them.
    """

    type: str
    hs: float
    tp: float
    gamma: float | None
    components: int
    omega: tuple[float, float]
    bins: str
    seed: int
    gains: tuple[float, float, float, float] | None
    force_model: str | None
    design_components: int | None = None

    def density(self) -> Callable[[np.ndarray], np.ndarray]:
        """S(omega) of this sea state, vectorised."""
        if self.type == "pierson_moskowitz":
            return partial(_pierson_moskowitz, hs=self.hs, tp=self.tp)
        assert self.gamma is not None
        return partial(_jonswap, hs=self.hs, tp=self.tp, gamma=self.gamma)


def sea_state_mapping_problems(spec: Any, *, max_states: int = MAX_EXOSYSTEM_STATES, where: str = "spectrum") -> list[str]:
    """Every problem of a ``spectrum`` mapping, as ``dotted.key: expected ..., found ...``."""
    if not isinstance(spec, Mapping):
        return [f"{where}: expected a mapping (type, Hs, Tp, ...), found {show(spec)}"]
    problems: list[str] = []
    unknown = [key for key in spec if key not in SPECTRUM_KEYS]
    for key in unknown:
        problems.append(f"{where}.{key}: unknown key; expected one of {', '.join(SPECTRUM_KEYS)}")
    for key in ("type", "Hs", "Tp", "components", "omega"):
        if key not in spec:
            problems.append(f"{where}.{key}: required, found nothing (missing)")

    kind = spec.get("type")
    if "type" in spec and kind not in SPECTRUM_TYPES:
        problems.append(f"{where}.type: expected one of {', '.join(SPECTRUM_TYPES)}, found {kind!r}")
    # A missing Hs or Tp is already reported as required; a valid stand-in avoids a second line.
    gamma = spec.get("gamma", DEFAULT_GAMMA) if kind != "pierson_moskowitz" else None
    problems += sea_state_problems(spec.get("Hs", 1.0), spec.get("Tp", 1.0), gamma, where=where)
    if "components" in spec:
        problems += components_problems(spec["components"], max_states=max_states, where=where)
    if "omega" in spec:
        problems += omega_range_problems(spec["omega"], where=where)
    problems += bins_and_seed_problems(spec.get("bins", DEFAULT_BINS), spec.get("seed", DEFAULT_SEED), where=where)

    if "design_components" in spec:
        count, components = spec["design_components"], spec.get("components", 0)
        most = int(components) if is_integer(components) and int(components) >= 1 else None
        if not (is_integer(count) and count >= 1 and (most is None or count <= most)):
            bound = f"from 1 to components = {most}" if most is not None else ">= 1"
            problems.append(
                f"{where}.design_components: expected an integer {bound} (the strongest components designed on), found {count!r}"
            )
    has_gains, has_model = "gains" in spec, "force_model" in spec
    if has_gains == has_model:
        problems.append(
            f"{where}: expected exactly one of gains: [T_w, T_q, T_theta, T_z] or force_model: "
            f"{' | '.join(FORCE_MODELS)}, found {'both' if has_gains else 'neither'}"
        )
    if has_gains:
        gains = spec["gains"]
        if not (isinstance(gains, (list, tuple)) and len(gains) == 4 and all(is_number(v) for v in gains)):
            problems.append(f"{where}.gains: expected 4 numbers [T_w, T_q, T_theta, T_z], found {show(gains)}")
    if has_model and spec["force_model"] not in FORCE_MODELS:
        problems.append(f"{where}.force_model: expected one of {', '.join(FORCE_MODELS)}, found {spec['force_model']!r}")
    return problems


def parse_sea_state(spec: Any, *, max_states: int = MAX_EXOSYSTEM_STATES, where: str = "spectrum") -> SeaState:
    """Check a ``spectrum`` mapping and return it typed, defaults filled in.

    Defaults: gamma 3.3 (JONSWAP only; Pierson-Moskowitz is gamma = 1 whatever is given, so that
    a sweep over the type can keep one base file), bins equal_energy, seed 0.

    Raises
    ------
    InputError
        Every problem of the mapping at once (:func:`sea_state_mapping_problems`).
    """
    problems = sea_state_mapping_problems(spec, max_states=max_states, where=where)
    if problems:
        raise InputError(problems)
    return _sea_state(spec)


def _sea_state(spec: Mapping[str, Any]) -> SeaState:
    """The typed sea state of a mapping already checked by :func:`sea_state_mapping_problems`."""
    kind = spec["type"]
    gains = spec.get("gains")
    return SeaState(
        type=kind,
        hs=float(spec["Hs"]),
        tp=float(spec["Tp"]),
        gamma=float(spec.get("gamma", DEFAULT_GAMMA)) if kind != "pierson_moskowitz" else None,
        components=int(spec["components"]),
        omega=(float(spec["omega"][0]), float(spec["omega"][1])),
        bins=spec.get("bins", DEFAULT_BINS),
        seed=int(spec.get("seed", DEFAULT_SEED)),
        gains=None if gains is None else tuple(float(g) for g in gains),  # type: ignore[arg-type]
        force_model=spec.get("force_model"),
        design_components=None if spec.get("design_components") is None else int(spec["design_components"]),
    )


def _placement_problems(depth: Any, speed: Any, heading: Any) -> list[str]:
    """Problems with where the vehicle meets the waves: its depth, and speed and heading together."""
    problems = [p for p in [number_problem(depth, "depth", low=0.0, low_inclusive=True)] if p] if depth is not None else []
    return problems + encounter_problems(speed, heading)


def exosystem_from_sea_state(
    sea: SeaState,
    *,
    depth: float | None = None,
    speed: float | None = None,
    heading: float | None = None,
    coefficients: Mapping[str, Any] | str | Path | None = None,
    max_states: int = MAX_EXOSYSTEM_STATES,
    where: str = "spectrum",
) -> Exosystem:
    r"""Build the wave exosystem (G, H, xi0) of a sea state.

    The components come from :func:`~cosim.waves.spectra.discretise_spectrum`; H from

    * ``gains``: :math:`F_c = T_c \sum_j e^{-k_j d} v_j` (the paper's constant gains; the
      factor e^{-k_j d} only when ``depth`` is given), or
    * ``force_model: long_wave``: the heave force
      :math:`(\rho V - Z_{\dot w}) a_z` through the mass matrix,
      :func:`cosim.waves.forces.long_wave_gain_matrix` (at the surface when ``depth`` is None).

    Parameters
    ----------
    sea
        From :func:`parse_sea_state`.
    depth
        Vehicle depth d >= 0 [m] for the attenuation e^{-k d}, k = omega^2 / g (absolute
        frequency).
    speed, heading
        Forward speed [m/s] and heading [rad] (0 following, pi head seas) for the encounter
        frequency; both or neither.
    coefficients
        Vehicle coefficients for the long-wave model: mapping or YAML path; default the
        package's REMUS file (read only when the long-wave model is used).
    max_states
        Most exosystem states (the WaveExosystem FMU holds 32), so at most max_states / 2
        components.
    where
        Dotted name of the sea state in error messages, e.g. ``"disturbance.spectrum"``.

    Raises
    ------
    InputError
        Listing every problem of the keyword arguments at once.
    """
    problems = _placement_problems(depth, speed, heading)
    if problems:
        raise InputError(problems)
    components = discretise_spectrum(
        sea.density(), omega_range=sea.omega, components=sea.components, bins=sea.bins, seed=sea.seed, where=where
    )
    attenuation = depth_attenuation(components.omega, depth=0.0 if depth is None else depth)
    if sea.gains is not None:
        gain = constant_gain_matrix(list(sea.gains), attenuation, where=f"{where}.gains")
    else:
        gain = long_wave_gain_matrix(components.omega, attenuation, coefficients=coefficients)
    return exosystem_from_components(components, gain, speed=speed, heading=heading, max_states=max_states)


def design_exosystem(sea: SeaState, exo: Exosystem) -> Exosystem:
    """The exosystem the controller and observer are designed on: ``exo`` itself, or with
    ``design_components: m`` its m strongest components
    (:func:`cosim.waves.exosystem.strongest_components`, by the RMS of their push on the plant)."""
    if sea.design_components is None or sea.design_components >= len(exo.components):
        return exo
    return exo.subsystem(strongest_components(exo, sea.design_components))


# The same keyword arguments as exosystem_from_sea_state, on purpose: this is its front door for
# a plain mapping, so that both checks (the mapping's and the arguments') are reported at once.
def exosystem_from_spectrum(
    spec: Mapping[str, Any],
    *,
    depth: float | None = None,
    speed: float | None = None,
    heading: float | None = None,
    coefficients: Mapping[str, Any] | str | Path | None = None,
    max_states: int = MAX_EXOSYSTEM_STATES,
    where: str = "spectrum",
) -> Exosystem:
    """:func:`exosystem_from_sea_state` of a ``spectrum`` mapping, e.g.::

        {type: jonswap | pierson_moskowitz, Hs: 2.0, Tp: 9.0, gamma: 3.3, components: 16,
         omega: [0.3, 2.5], bins: equal_energy | equal_width, seed: 7,
         gains: [T_w, T_q, T_theta, T_z]   # or: force_model: long_wave}

    Raises
    ------
    InputError
        Every problem of the mapping and of the keyword arguments at once.
    """
    if not (is_integer(max_states) and max_states >= 2):
        raise InputError(f"max_states: expected an integer >= 2, found {max_states!r}")
    problems = sea_state_mapping_problems(spec, max_states=max_states, where=where) + _placement_problems(depth, speed, heading)
    if problems:
        raise InputError(problems)
    return exosystem_from_sea_state(
        _sea_state(spec), depth=depth, speed=speed, heading=heading, coefficients=coefficients, max_states=max_states, where=where
    )
