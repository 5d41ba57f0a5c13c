"""Linear design models of the vertical-plane AUV, ``x' = A x + B delta_s``, x = [w, q, theta, z].

Three models:

* :func:`paper_model`: the seed paper's eq. 31 exactly as printed (forward speed 2 m/s). Use it
  to reproduce the paper.
* :func:`remus_model`: the physically consistent linearisation of the REMUS coefficients
  (Prestero 2001) at forward speed u, ``A = M^-1 C``, ``B = M^-1 D``.
* :func:`paper_slips_model`: the same coefficients linearised with the paper's three slips
  copied, which shows where eq. 31 comes from.

The coefficients are read from a YAML file (:func:`load_coefficients`); the package ships its
own copy of the REMUS data, ``remus_prestero2001.yaml``, next to this module.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cosim.control.checks import as_scalar
from cosim.errors import SynthesisError

__all__ = [
    "DEFAULT_COEFFICIENTS",
    "LINEAR_COEFFICIENTS",
    "default_coefficients_path",
    "load_coefficients",
    "mass_matrix",
    "paper_model",
    "remus_model",
    "paper_slips_model",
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

# The linearisation in the data file's notes assumes these offsets are zero; a file that sets
# them would need terms this module does not have, so it is refused rather than misread.
_ZERO_OFFSETS = ("x_G", "x_B", "z_B")


def paper_model() -> tuple[np.ndarray, np.ndarray]:
    """The paper's eq. 31 (u = 2 m/s), exactly as printed.

    .. math::

        A = \\begin{bmatrix} -1.040 & 0.865 & -0.020 & 0 \\\\ 6.000 & -0.681 & 0.708 & 0 \\\\
            0 & 1 & 0 & 0 \\\\ 1 & 0 & -2 & 0 \\end{bmatrix},\\qquad
        B = \\begin{bmatrix} -0.072 \\\\ -0.722 \\\\ 0 \\\\ 0 \\end{bmatrix}.

    Returns
    -------
    A : numpy.ndarray
        (4, 4), a new array on every call.
    B : numpy.ndarray
        (4, 1).
    """
    A = np.array(
        [
            [-1.040, 0.865, -0.020, 0.0],
            [6.000, -0.681, 0.708, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [1.0, 0.0, -2.0, 0.0],
        ]
    )
    B = np.array([[-0.072], [-0.722], [0.0], [0.0]])
    return A, B


def default_coefficients_path() -> Path:
    """Path of the REMUS coefficient file shipped inside the package."""
    return Path(str(resources.files("cosim.plant").joinpath(DEFAULT_COEFFICIENTS)))


def _is_number(value: Any) -> bool:
    # YAML reads "yes"/"true" as bool, which is an int subclass in Python: not a coefficient.
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def load_coefficients(path: str | Path | None = None) -> dict[str, float]:
    """Read a hydrodynamic coefficient file into a flat ``{name: value}`` dictionary.

    The file is a YAML mapping of groups (``rigid_body``, ``added_mass``, ...) of numeric
    coefficients, as in ``remus_prestero2001.yaml``; top-level numbers are accepted too.
    Non-numeric entries (``source``, ``linearisation_notes``) are skipped. Every coefficient of
    :data:`LINEAR_COEFFICIENTS` must be present and finite.

    Parameters
    ----------
    path
        The YAML file; default the packaged REMUS data (:func:`default_coefficients_path`).

    Returns
    -------
    dict of str to float
        Every numeric coefficient of the file, by name (group names dropped).

    Raises
    ------
    SynthesisError
        Naming the file and every missing, duplicated, non-numeric or non-finite coefficient,
        or if the file cannot be read or is not a YAML mapping.
    """
    path = default_coefficients_path() if path is None else Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SynthesisError(f"{path}: cannot read coefficient file ({exc.strerror})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SynthesisError(f"{path}: invalid YAML: {exc}") from exc
    if not isinstance(data, Mapping):
        raise SynthesisError(
            f"{path}: expected a mapping of coefficient groups but found {type(data).__name__}"
        )
    coefficients: dict[str, float] = {}
    where: dict[str, str] = {}
    problems: list[str] = []
    bad: set[str] = set()  # reported already, so not "missing" as well

    def take(key: str, value: Any, dotted: str) -> None:
        if key in coefficients:
            problems.append(f"{dotted}: duplicate coefficient (also given as {where[key]})")
            return
        if not np.isfinite(value):
            problems.append(f"{dotted}: expected a finite number but found {value}")
            bad.add(key)
            return
        coefficients[key] = float(value)
        where[key] = dotted

    for group, content in data.items():
        if isinstance(content, Mapping):
            for key, value in content.items():
                dotted = f"{group}.{key}"
                if _is_number(value):
                    take(str(key), value, dotted)
                elif str(key) in LINEAR_COEFFICIENTS:
                    problems.append(f"{dotted}: expected a number but found {value!r}")
                    bad.add(str(key))
        elif _is_number(content):
            take(str(group), content, str(group))
        elif str(group) in LINEAR_COEFFICIENTS:
            problems.append(f"{group}: expected a number but found {content!r}")
            bad.add(str(group))
    missing = [k for k in LINEAR_COEFFICIENTS if k not in coefficients and k not in bad]
    if missing:
        names = ", ".join(f"{LINEAR_COEFFICIENTS[k]}.{k}" for k in missing)
        problems.append(f"missing coefficient(s) {names}")
    if problems:
        raise SynthesisError("\n".join(f"{path}: {p}" for p in problems))
    return coefficients


def _coefficients(coefficients: Mapping[str, float] | str | Path | None) -> dict[str, float]:
    if coefficients is None or isinstance(coefficients, (str, Path)):
        return load_coefficients(coefficients)
    if not isinstance(coefficients, Mapping):
        raise SynthesisError(
            "coefficients must be a mapping of name to value, a file path or None; found "
            f"{type(coefficients).__name__}"
        )
    problems = []
    values: dict[str, float] = {}
    for key in LINEAR_COEFFICIENTS:
        if key not in coefficients:
            problems.append(f"missing coefficient {key}")
            continue
        value = coefficients[key]
        if not _is_number(value) or not np.isfinite(value):
            problems.append(f"coefficient {key}: expected a finite number but found {value!r}")
            continue
        values[key] = float(value)
    if problems:
        raise SynthesisError("coefficients: " + "; ".join(problems))
    for key in _ZERO_OFFSETS:
        if key in coefficients:
            values[key] = coefficients[key]
    return values


def _check_offsets(c: Mapping[str, float]) -> None:
    for key in _ZERO_OFFSETS:
        value = c.get(key, 0.0)
        if value != 0.0:
            raise SynthesisError(
                f"coefficient {key}: this linearisation assumes x_G = x_B = z_B = 0 but found "
                f"{key} = {value!r}"
            )


def mass_matrix(coefficients: Mapping[str, float]) -> np.ndarray:
    """Rigid-body plus added mass of the vertical plane, paper eq. (2).

    .. math::

        M = \\begin{bmatrix} m - Z_{\\dot w} & -Z_{\\dot q} & 0 & 0 \\\\
            -M_{\\dot w} & I_{yy} - M_{\\dot q} & 0 & 0 \\\\
            0 & 0 & 1 & 0 \\\\ 0 & 0 & 0 & 1 \\end{bmatrix}
    """
    c = _coefficients(coefficients)
    return np.array(
        [
            [c["m"] - c["Z_wdot"], -c["Z_qdot"], 0.0, 0.0],
            [-c["M_wdot"], c["Iyy"] - c["M_qdot"], 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def remus_model(
    *, u: float, coefficients: Mapping[str, float] | str | Path | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Physically consistent linear model from hydrodynamic coefficients at forward speed u.

    Linearising the vertical-plane equations (seed paper eq. 1, x_G = x_B = z_B = 0) about
    ``w = q = theta = 0`` gives ``A = M^-1 C``, ``B = M^-1 D`` with M from
    :func:`mass_matrix` and

    .. math::

        C = \\begin{bmatrix} Z_{uw} u & (m + Z_{uq}) u & 0 & 0 \\\\
            M_{uw} u & M_{uq} u & -z_G W & 0 \\\\ 0 & 1 & 0 & 0 \\\\ 1 & 0 & -u & 0
            \\end{bmatrix},\\qquad
        D = \\begin{bmatrix} Z_{uu\\delta} u^2 \\\\ M_{uu\\delta} u^2 \\\\ 0 \\\\ 0
            \\end{bmatrix}.

    The rigid-body terms ``m z_G q^2`` and ``-m z_G w q`` are quadratic and vanish in the
    linearisation; the net buoyancy ``(W - B) cos(theta)`` is a constant force, not part of
    A (a depth controller must reject it as a disturbance). The hydrostatic moment
    ``-z_G W theta`` is restoring (A23 < 0). At cruise speed the model is nevertheless
    open-loop unstable in heave/pitch (the Munk moment ``M_uw u`` dominates), but it is
    controllable.

    Parameters
    ----------
    u
        Forward speed, m/s, > 0 (the REMUS nominal speed is 1.54 m/s, the paper's 2 m/s).
    coefficients
        A mapping with the :data:`LINEAR_COEFFICIENTS`, a YAML file path, or None for the
        packaged REMUS data.

    Returns
    -------
    A : numpy.ndarray
        (4, 4).
    B : numpy.ndarray
        (4, 1).

    Raises
    ------
    SynthesisError
        Bad u, missing or non-numeric coefficients, or nonzero x_G, x_B, z_B.
    """
    u = as_scalar(u, "u", what="forward speed", unit=" m/s")
    c = _coefficients(coefficients)
    _check_offsets(c)
    C = np.array(
        [
            [c["Z_uw"] * u, (c["m"] + c["Z_uq"]) * u, 0.0, 0.0],
            [c["M_uw"] * u, c["M_uq"] * u, -c["z_G"] * c["W"], 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [1.0, 0.0, -u, 0.0],
        ]
    )
    D = np.array([[c["Z_uu_delta"] * u**2], [c["M_uu_delta"] * u**2], [0.0], [0.0]])
    M = mass_matrix(c)
    return np.linalg.solve(M, C), np.linalg.solve(M, D)


def paper_slips_model(
    *, u: float, coefficients: Mapping[str, float] | str | Path | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The coefficient linearisation with the seed paper's three slips copied.

    Same as :func:`remus_model` except

    1. ``Z_uq`` is not multiplied by u: ``C12 = m u + Z_uq`` instead of ``(m + Z_uq) u``,
    2. the hydrostatic moment has the wrong sign: ``C23 = +z_G W`` (A13, A23 flipped), which
       turns the pendulum into an inverted one,
    3. B lacks the ``u^2`` factor: ``D = [Z_uu_delta, M_uu_delta, 0, 0]^T``.

    At u = 2 m/s this gives A11 = -1.0425, A12 = 0.8647, A21 = 6.0039, A22 = -0.6805 (eq. 31:
    -1.040, 0.865, 6.000, -0.681) and B = [-0.125, -0.709, 0, 0]^T, which does *not* match the
    printed B = [-0.072, -0.722, 0, 0]^T. It exists to document where eq. 31 comes from; do not
    design with it.

    Parameters, returns and errors as :func:`remus_model`.
    """
    u = as_scalar(u, "u", what="forward speed", unit=" m/s")
    c = _coefficients(coefficients)
    _check_offsets(c)
    C = np.array(
        [
            [c["Z_uw"] * u, c["m"] * u + c["Z_uq"], 0.0, 0.0],
            [c["M_uw"] * u, c["M_uq"] * u, c["z_G"] * c["W"], 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [1.0, 0.0, -u, 0.0],
        ]
    )
    D = np.array([[c["Z_uu_delta"]], [c["M_uu_delta"]], [0.0], [0.0]])
    M = mass_matrix(c)
    return np.linalg.solve(M, C), np.linalg.solve(M, D)
