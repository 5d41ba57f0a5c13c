"""Wave force models: how wave components map onto the plant's state-derivative channels.

The plant is x' = A x + B delta_s + F with x = [w, q, theta, z] (SPEC section 1), so a wave
model has to say how much of each wave component v_j(t) reaches each of the four channels of
F. This module gives the two answers of SPEC section 5 as a (4 x l) *channel gain* matrix
``gain`` with F(t) = gain @ v(t), v = [v_1, ..., v_l]:

* :func:`constant_gain_matrix`: the paper's constant gains T = [T_w, T_q, T_theta, T_z];
* :func:`long_wave_gain_matrix`: a physical long-wave heave force through the vehicle's
  mass matrix, with coefficients read by :func:`load_coefficients`.

The exosystem matrices (G, H, xi0) are built from these in :mod:`cosim.waves`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from scipy.constants import g as GRAVITY  # standard gravity, 9.80665 m/s^2

from cosim.errors import ScenarioError

__all__ = [
    "DEFAULT_COEFFICIENTS",
    "RHO_SEAWATER",
    "constant_gain_matrix",
    "heave_pitch_mass_matrix",
    "load_coefficients",
    "long_wave_gain_matrix",
]

#: Density of sea water [kg/m^3].
RHO_SEAWATER = 1025.0

#: The package's copy of the REMUS coefficients (Prestero 2001), used when none are given.
DEFAULT_COEFFICIENTS = Path(__file__).resolve().parent / "plant" / "remus_prestero2001.yaml"

# The coefficients the long-wave model needs, and the section of the coefficient file each
# lives in (used only to make "missing" messages point at the right place).
_REQUIRED = {
    "m": "rigid_body",
    "B": "rigid_body",
    "Iyy": "rigid_body",
    "Z_wdot": "added_mass",
    "Z_qdot": "added_mass",
    "M_wdot": "added_mass",
    "M_qdot": "added_mass",
}


def _is_number(value: Any) -> bool:
    # bool is an int subclass; True as a mass is a typo, not a number.
    return (
        isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def load_coefficients(
    coefficients: Mapping[str, Any] | str | Path | None = None,
    *,
    where: str = "coefficients",
) -> dict[str, float]:
    """Read the hydrodynamic coefficients the long-wave force model needs.

    Parameters
    ----------
    coefficients
        A mapping, either nested like the coefficient YAML file (``rigid_body: {m: ...},
        added_mass: {Z_wdot: ...}``) or flat (``{m: ..., Z_wdot: ...}``); or the path of such a
        YAML file; or None for :data:`DEFAULT_COEFFICIENTS`, the package's REMUS file, which is
        read only now (lazily) so that importing this module needs no data file.
    where
        Name used for the coefficients in error messages.

    Returns
    -------
    dict
        ``m, B, Iyy, Z_wdot, Z_qdot, M_wdot, M_qdot`` as floats (SI units; B is the buoyancy
        force in N).

    Raises
    ------
    ScenarioError
        If the file cannot be read or parsed, or coefficients are missing or not numbers; all
        problems are listed at once.
    """
    if coefficients is None or isinstance(coefficients, (str, Path)):
        path = Path(DEFAULT_COEFFICIENTS if coefficients is None else coefficients)
        where = str(path)
        try:
            import yaml  # only needed when coefficients come from a file

            with path.open(encoding="utf-8") as stream:
                data = yaml.safe_load(stream)
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read the coefficient file ({exc.strerror})") from exc
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{path}: not valid YAML ({exc})") from exc
    else:
        data = coefficients
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{where}: expected a mapping of coefficients, found {type(data).__name__}")

    # Flatten one level so both the file's sections and a flat dict are accepted.
    flat: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            flat.update(value)
        else:
            flat[key] = value

    problems = []
    result = {}
    for key, section in _REQUIRED.items():
        if key not in flat:
            problems.append(f"{where}.{section}.{key}: expected a number, found nothing (missing)")
        elif not _is_number(flat[key]):
            problems.append(f"{where}.{section}.{key}: expected a number, found {flat[key]!r}")
        else:
            result[key] = float(flat[key])
    if not problems and result["B"] <= 0:
        problems.append(f"{where}.rigid_body.B: expected a buoyancy > 0 N, found {result['B']!r}")
    if problems:
        raise ScenarioError(problems)
    return result


def heave_pitch_mass_matrix(coefficients: Mapping[str, float]) -> np.ndarray:
    r"""The 2 x 2 heave-pitch block of the mass matrix (SPEC section 1, paper eq. 2).

    .. math::

        M = \begin{bmatrix} m - Z_{\dot w} & -Z_{\dot q} \\
                            -M_{\dot w} & I_{yy} - M_{\dot q} \end{bmatrix}

    Parameters
    ----------
    coefficients
        As returned by :func:`load_coefficients`.
    """
    c = coefficients
    return np.array(
        [
            [c["m"] - c["Z_wdot"], -c["Z_qdot"]],
            [-c["M_wdot"], c["Iyy"] - c["M_qdot"]],
        ]
    )


def constant_gain_matrix(gains: Any, attenuation: Any, *, where: str = "gains") -> np.ndarray:
    r"""Channel gains of the paper's constant-gain model.

    .. math::

        F_c(t) = T_c \sum_j a_j v_j(t), \qquad c \in \{w, q, \theta, z\},

    so ``gain[c, j] = T_c a_j``, with a_j the depth attenuation of component j (all ones when
    the paper's model is used as printed, without a depth).

    Parameters
    ----------
    gains
        ``[T_w, T_q, T_theta, T_z]``.
    attenuation
        Length-l array of factors a_j (e.g. :func:`cosim.waves.depth_attenuation`).
    where
        Name of the gains in error messages.

    Returns
    -------
    numpy.ndarray
        (4, l) channel gain matrix.
    """
    if not _is_gain_list(gains):
        raise ScenarioError(f"{where}: expected 4 numbers [T_w, T_q, T_theta, T_z], found {gains!r}")
    return np.outer(np.asarray(gains, dtype=float), np.asarray(attenuation, dtype=float))


def _is_gain_list(gains: Any) -> bool:
    return (
        isinstance(gains, (list, tuple, np.ndarray))
        and len(gains) == 4
        and all(_is_number(v) for v in gains)
    )


def long_wave_gain_matrix(
    omega: Any,
    attenuation: Any,
    *,
    coefficients: Mapping[str, Any] | str | Path | None = None,
    added_mass_moment: bool = False,
) -> np.ndarray:
    r"""Channel gains of the long-wave heave force model (SPEC section 5).

    Each wave component v_j is taken as the surface elevation measured along the body z axis
    (down, like the depth state z). In deep water the water particle under it moves in phase
    with amplitude reduced by a_j = e^{-k_j d}, so its vertical acceleration along z is

    .. math::

        a_{z,j}(t) = \frac{d^2}{dt^2}\left(a_j v_j\right) = -\omega_j^2 a_j v_j(t),
        \qquad k_j = \omega_j^2 / g,

    (amplitude :math:`\omega_j^2 L_j e^{-k_j d}`, with :math:`\omega_j` the *absolute* wave
    frequency even when the vehicle sees the encounter frequency: the water's acceleration
    does not depend on how fast the vehicle crosses it). When the wave is much longer than
    the hull the acceleration is uniform along it, and the heave force is the Froude-Krylov
    force plus the added-mass reaction,

    .. math::

        Z_\text{wave} = (\rho V - Z_{\dot w})\, a_z, \qquad V = B / (\rho g),

    with V the displaced volume from the buoyancy B. The forces enter the state derivatives
    through the mass matrix M (:func:`heave_pitch_mass_matrix`):

    .. math::

        \begin{bmatrix} F_w \\ F_q \end{bmatrix} = M^{-1}
        \begin{bmatrix} Z_\text{wave} \\ M_\text{wave} \end{bmatrix},
        \qquad F_\theta = F_z = 0.

    By default the pitch moment is zero, M_wave = 0 (SPEC section 5): with uniform
    acceleration along the hull and x_B = 0 the pressure force has no arm about the centre of
    buoyancy. This drops the added-mass coupling M_wave = -M_wdot a_z, and because M couples
    heave and pitch, F_q is then *not* zero (about -0.24 a_z for REMUS). With
    ``added_mass_moment=True`` that term is kept; for a nearly neutrally buoyant vehicle
    (rho V close to m) the force vector is then nearly M's first column times a_z, so
    F_w ~ a_z and F_q ~ 0: the vehicle moves with the water. Both neglect the wave's
    variation along the hull, which is small while the wavelength 2 pi / k is much longer
    than the 1.6 m hull.

    Parameters
    ----------
    omega
        Length-l absolute wave frequencies [rad/s].
    attenuation
        Length-l depth attenuation factors a_j (ones at the surface).
    coefficients
        Mapping or YAML path, see :func:`load_coefficients`; default the package's REMUS file.
    added_mass_moment
        Keep the added-mass pitch moment -M_wdot a_z instead of taking M_wave = 0.

    Returns
    -------
    numpy.ndarray
        (4, l) channel gain matrix, F = gain @ v.
    """
    c = load_coefficients(coefficients)
    mass = heave_pitch_mass_matrix(c)
    if abs(np.linalg.det(mass)) <= 1e-12 * np.abs(mass).max() ** 2:
        raise ScenarioError(f"coefficients: the heave-pitch mass matrix {mass.tolist()} is singular")
    volume = c["B"] / (RHO_SEAWATER * GRAVITY)
    load = np.array([RHO_SEAWATER * volume - c["Z_wdot"], -c["M_wdot"] if added_mass_moment else 0.0])
    # [F_w, F_q] per unit a_z; a_z per unit v_j is -omega_j^2 a_j.
    response = np.linalg.solve(mass, load)
    acceleration = -np.asarray(omega, dtype=float) ** 2 * np.asarray(attenuation, dtype=float)
    gain = np.zeros((4, acceleration.size))
    gain[0:2, :] = np.outer(response, acceleration)
    return gain
