"""Wave force models: how wave components map onto the plant's state-derivative channels.

The plant is x' = A x + B delta_s + F with x = [w, q, theta, z] (``docs/contract.md``), so a wave
model has to say how much of each wave component v_j(t) reaches each of the four channels of
F. This module gives the two answers of ``docs/sea-states.md`` as a (4 x l) *channel gain* matrix
``gain`` with F(t) = gain @ v(t), v = [v_1, ..., v_l]:

* :func:`constant_gain_matrix`: the paper's constant gains T = [T_w, T_q, T_theta, T_z];
* :func:`long_wave_gain_matrix`: a physical long-wave heave force through the vehicle's
  mass matrix, with coefficients read by :func:`cosim.plant.coefficients.load_coefficients`.

The exosystem matrices (G, H, xi0) are built from these in :mod:`cosim.waves.sea_state`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import InputError
from cosim.numbers import is_number
from cosim.plant.coefficients import LONG_WAVE_COEFFICIENTS, load_coefficients, mass_matrix
from cosim.waves.exosystem import GRAVITY

__all__ = ["RHO_SEAWATER", "constant_gain_matrix", "long_wave_gain_matrix"]

#: Density of sea water [kg/m^3].
RHO_SEAWATER = 1025.0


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
        Length-l array of factors a_j (e.g. :func:`cosim.waves.exosystem.depth_attenuation`).
    where
        Name of the gains in error messages.

    Returns
    -------
    numpy.ndarray
        (4, l) channel gain matrix.
    """
    if not _is_gain_list(gains):
        raise InputError(f"{where}: expected 4 numbers [T_w, T_q, T_theta, T_z], found {gains!r}")
    return np.outer(np.asarray(gains, dtype=float), np.asarray(attenuation, dtype=float))


def _is_gain_list(gains: Any) -> bool:
    return isinstance(gains, (list, tuple, np.ndarray)) and len(gains) == 4 and all(is_number(v) for v in gains)


def long_wave_gain_matrix(
    omega: Any, attenuation: Any, *, coefficients: Mapping[str, Any] | str | Path | None = None, added_mass_moment: bool = False
) -> np.ndarray:
    r"""Channel gains of the long-wave heave force model (``docs/sea-states.md``).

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
    through the mass matrix M (the heave-pitch block of :func:`cosim.plant.coefficients.mass_matrix`):

    .. math::

        \begin{bmatrix} F_w \\ F_q \end{bmatrix} = M^{-1}
        \begin{bmatrix} Z_\text{wave} \\ M_\text{wave} \end{bmatrix},
        \qquad F_\theta = F_z = 0.

    By default the pitch moment is zero, M_wave = 0 (``docs/sea-states.md``): with uniform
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
        Mapping or YAML path, see :func:`cosim.plant.coefficients.load_coefficients`; default the package's REMUS file.
    added_mass_moment
        Keep the added-mass pitch moment -M_wdot a_z instead of taking M_wave = 0.

    Returns
    -------
    numpy.ndarray
        (4, l) channel gain matrix, F = gain @ v.
    """
    c = load_coefficients(coefficients, required=LONG_WAVE_COEFFICIENTS)
    if c["B"] <= 0:
        raise InputError(f"coefficients: rigid_body.B: expected a buoyancy > 0 N, found {c['B']!r}")
    mass = mass_matrix(c)[:2, :2]
    if abs(np.linalg.det(mass)) <= 1e-12 * np.abs(mass).max() ** 2:
        raise InputError(f"coefficients: the heave-pitch mass matrix {mass.tolist()} is singular")
    volume = c["B"] / (RHO_SEAWATER * GRAVITY)
    load = np.array([RHO_SEAWATER * volume - c["Z_wdot"], -c["M_wdot"] if added_mass_moment else 0.0])
    # [F_w, F_q] per unit a_z; a_z per unit v_j is -omega_j^2 a_j.
    response = np.linalg.solve(mass, load)
    acceleration = -(np.asarray(omega, dtype=float) ** 2) * np.asarray(attenuation, dtype=float)
    gain = np.zeros((4, acceleration.size))
    gain[0:2, :] = np.outer(response, acceleration)
    return gain
