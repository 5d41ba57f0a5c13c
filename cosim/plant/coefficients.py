"""Hydrodynamic coefficients of the vertical-plane vehicle: one loader and the mass matrix.

The package ships the REMUS coefficients of Prestero (2001), ``remus_prestero2001.yaml`` beside
this module, as a YAML mapping of groups (``rigid_body``, ``added_mass``, ``lift_and_moment``,
``crossflow_drag``, ``fins``, ...). :func:`load_coefficients` reads that file, another file of the
same form, or a mapping (grouped or flat) into ``{name: value}``, checking the coefficients the
caller needs; the design models (:mod:`cosim.plant.design_models`) and the long-wave force model
(:mod:`cosim.waves.forces`) both use it.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import InputError
from cosim.numbers import is_number

__all__ = [
    "DEFAULT_COEFFICIENTS",
    "LINEAR_COEFFICIENTS",
    "LONG_WAVE_COEFFICIENTS",
    "default_coefficients_path",
    "load_coefficients",
    "mass_matrix",
]

#: File name of the packaged REMUS coefficient data.
DEFAULT_COEFFICIENTS = "remus_prestero2001.yaml"

#: Coefficients the linearisation needs, with the YAML group each belongs to (for messages).
LINEAR_COEFFICIENTS: dict[str, str] = {
    "m": "rigid_body",
    "W": "rigid_body",
    "Iyy": "rigid_body",
    "z_G": "rigid_body",
    "Z_wdot": "added_mass",
    "Z_qdot": "added_mass",
    "M_wdot": "added_mass",
    "M_qdot": "added_mass",
    "Z_uq": "lift_and_moment",
    "Z_uw": "lift_and_moment",
    "M_uq": "lift_and_moment",
    "M_uw": "lift_and_moment",
    "Z_uu_delta": "fins",
    "M_uu_delta": "fins",
}

#: Coefficients the long-wave heave force model needs (B is the buoyancy force in N).
LONG_WAVE_COEFFICIENTS: dict[str, str] = {
    "m": "rigid_body",
    "B": "rigid_body",
    "Iyy": "rigid_body",
    "Z_wdot": "added_mass",
    "Z_qdot": "added_mass",
    "M_wdot": "added_mass",
    "M_qdot": "added_mass",
}


def default_coefficients_path() -> Path:
    """Path of the REMUS coefficient file shipped inside the package."""
    return Path(str(resources.files("cosim.plant").joinpath(DEFAULT_COEFFICIENTS)))


def load_coefficients(
    source: Mapping[str, Any] | str | Path | None = None, *, required: Mapping[str, str] = LINEAR_COEFFICIENTS
) -> dict[str, float]:
    """Read hydrodynamic coefficients into a flat ``{name: value}`` dictionary.

    Parameters
    ----------
    source
        A YAML file of coefficient groups (as ``remus_prestero2001.yaml``; top-level numbers
        are accepted too), a mapping of the same form or a flat one, or None for the packaged
        REMUS data (:func:`default_coefficients_path`), read only now.
    required
        Coefficient name -> its group, for messages; each must be present and a finite
        number (default :data:`LINEAR_COEFFICIENTS`).

    Returns
    -------
    dict of str to float
        Every numeric coefficient, by name (group names dropped). Non-numeric entries that are
        not required (``source``, ``linearisation_notes``) are skipped.

    Raises
    ------
    InputError
        Naming the file (or ``coefficients``) and every missing, duplicated, non-numeric or
        non-finite coefficient at once, or a file that cannot be read or is not a mapping.
    """
    if source is None or isinstance(source, (str, Path)):
        from cosim.yaml_files import read_yaml

        path = default_coefficients_path() if source is None else Path(source)
        where, data = str(path), read_yaml(path)
    else:
        where, data = "coefficients", source
    if not isinstance(data, Mapping):
        raise InputError(f"{where}: expected a mapping of coefficient groups but found {type(data).__name__}")

    coefficients: dict[str, float] = {}
    seen_at: dict[str, str] = {}
    problems: list[str] = []
    bad: set[str] = set()  # reported already, so not "missing" as well

    def take(key: str, value: Any, dotted: str) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            if key in required:
                problems.append(f"{dotted}: expected a number but found {value!r}")
                bad.add(key)
            return
        if key in coefficients:
            problems.append(f"{dotted}: duplicate coefficient (also given as {seen_at[key]})")
            return
        if not is_number(value):
            problems.append(f"{dotted}: expected a finite number but found {value}")
            bad.add(key)
            return
        coefficients[key] = float(value)
        seen_at[key] = dotted

    for group, content in data.items():
        if isinstance(content, Mapping):
            for key, value in content.items():
                take(str(key), value, f"{group}.{key}")
        else:
            take(str(group), content, str(group))
    missing = [k for k in required if k not in coefficients and k not in bad]
    if missing:
        problems.append(f"missing coefficient(s) {', '.join(f'{required[k]}.{k}' for k in missing)}")
    if problems:
        raise InputError([f"{where}: {p}" for p in problems])
    return coefficients


def mass_matrix(coefficients: Mapping[str, float]) -> np.ndarray:
    """Rigid-body plus added mass of the vertical plane, paper eq. (2).

    .. math::

        M = \\begin{bmatrix} m - Z_{\\dot w} & -Z_{\\dot q} & 0 & 0 \\\\
            -M_{\\dot w} & I_{yy} - M_{\\dot q} & 0 & 0 \\\\
            0 & 0 & 1 & 0 \\\\ 0 & 0 & 0 & 1 \\end{bmatrix}

    The heave-pitch block ``M[:2, :2]`` is what the wave forces are divided through.

    Parameters
    ----------
    coefficients
        From :func:`load_coefficients` (``m, Iyy, Z_wdot, Z_qdot, M_wdot, M_qdot``).
    """
    c = coefficients
    missing = [k for k in ("m", "Iyy", "Z_wdot", "Z_qdot", "M_wdot", "M_qdot") if k not in c]
    if missing:
        raise InputError(f"coefficients: missing coefficient(s) {', '.join(missing)} of the mass matrix")
    return np.array(
        [
            [c["m"] - c["Z_wdot"], -c["Z_qdot"], 0.0, 0.0],
            [-c["M_wdot"], c["Iyy"] - c["M_qdot"], 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
