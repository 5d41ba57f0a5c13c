"""Linear design models of the vertical-plane AUV, ``x' = A x + B delta_s``, x = [w, q, theta, z].

Three models:

* :func:`paper_model`: the seed paper's eq. 31 exactly as printed (forward speed 2 m/s). Use it
  to reproduce the paper.
* :func:`remus_model`: the physically consistent linearisation of the REMUS coefficients
  (Prestero 2001) at forward speed u, ``A = M^-1 C``, ``B = M^-1 D``.
* :func:`paper_slips_model`: the same coefficients linearised with the paper's three slips
  copied, which shows where eq. 31 comes from.

The coefficients come from :func:`cosim.plant.coefficients.load_coefficients`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from cosim.control.checks import as_scalar
from cosim.errors import SynthesisError
from cosim.plant.coefficients import load_coefficients, mass_matrix

__all__ = ["paper_model", "paper_slips_model", "remus_model"]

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


def _check_offsets(c: Mapping[str, float]) -> None:
    for key in _ZERO_OFFSETS:
        value = c.get(key, 0.0)
        if value != 0.0:
            raise SynthesisError(f"coefficient {key}: this linearisation assumes x_G = x_B = z_B = 0 but found {key} = {value!r}")


def remus_model(*, u: float, coefficients: Mapping[str, float] | str | Path | None = None) -> tuple[np.ndarray, np.ndarray]:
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
        A mapping with the :data:`~cosim.plant.coefficients.LINEAR_COEFFICIENTS`, a YAML file
        path, or None for the packaged REMUS data.

    Returns
    -------
    A : numpy.ndarray
        (4, 4).
    B : numpy.ndarray
        (4, 1).

    Raises
    ------
    SynthesisError
        Bad u, or nonzero x_G, x_B, z_B.
    InputError
        Missing or non-numeric coefficients.
    """
    u = as_scalar(u, "u", what="forward speed", unit=" m/s")
    c = load_coefficients(coefficients)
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


def paper_slips_model(*, u: float, coefficients: Mapping[str, float] | str | Path | None = None) -> tuple[np.ndarray, np.ndarray]:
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
    c = load_coefficients(coefficients)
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
