r"""The wave exosystem xi' = G xi, F = H xi (paper eq. 5-7) and the kinematics it is built from.

Each wave component is the output of a harmonic oscillator, so a sea of l components is the
linear exosystem with the interleaved state xi = [v_1, v_1', v_2, v_2', ...] and

.. math::

    G = \operatorname{blockdiag}_j \begin{bmatrix} 0 & 1 \\ -\omega_j^2 & 0 \end{bmatrix};

H maps the components onto the plant's four state-derivative channels (:mod:`cosim.waves.forces`).
A vehicle at depth d sees the motion attenuated by e^{-k d}, and with forward speed the encounter
frequency instead of the wave's own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.contract import MAX_EXOSYSTEM_STATES
from cosim.errors import InputError
from cosim.numbers import is_integer, number_problem
from cosim.waves.spectra import WaveComponents
from cosim.waves.wave_fmu import DENSE_STATES

__all__ = [
    "GRAVITY",
    "Exosystem",
    "component_strengths",
    "depth_attenuation",
    "encounter_frequency",
    "encounter_problems",
    "exosystem_from_components",
    "force_time_series",
    "strongest_components",
    "wave_number",
]

#: Standard gravity [m/s^2], exact by definition (3rd CGPM, 1901); scipy.constants.g, written out
#: because importing scipy.constants takes a third of a second.
GRAVITY = 9.80665


# --------------------------------------------------------------------------- kinematics


def wave_number(omega: Any) -> np.ndarray:
    r"""Deep-water wave number from the dispersion relation, :math:`k = \omega^2 / g` [rad/m].

    ``omega`` is the absolute (earth-fixed) frequency, not the encounter frequency.
    """
    return np.asarray(omega, dtype=float) ** 2 / GRAVITY


def depth_attenuation(omega: Any, *, depth: float) -> np.ndarray:
    r"""Deep-water decay of the wave motion with depth, :math:`e^{-k d}`, :math:`k = \omega^2/g`.

    It halves the motion at :math:`d = g \ln 2 / \omega^2`.

    Parameters
    ----------
    omega
        Absolute wave frequencies [rad/s].
    depth
        Depth of the vehicle below the mean surface, d >= 0 [m].
    """
    problem = number_problem(depth, "depth", low=0.0, low_inclusive=True)
    if problem:
        raise InputError(problem)
    return np.exp(-wave_number(omega) * float(depth))


def _signed_encounter_frequency(omega: np.ndarray, speed: float, heading: float) -> np.ndarray:
    return omega - omega**2 * speed * np.cos(heading) / GRAVITY


def encounter_frequency(omega: Any, *, speed: float, heading: float) -> np.ndarray:
    r"""Frequency at which a vehicle moving through the waves meets them.

    .. math::

        \omega_e = \left|\omega - \frac{\omega^2 U \cos\beta}{g}\right|

    A wave of wave number k = omega^2 / g travelling along the x axis, met by a vehicle whose
    position along x is U cos(beta) t, is seen as cos(k U cos(beta) t - omega t + eps).

    Parameters
    ----------
    omega
        Absolute wave frequencies [rad/s].
    speed
        Forward speed U >= 0 [m/s].
    heading
        Angle beta between the vehicle's course and the waves' direction of travel [rad]:
        0 following seas, pi / 2 beam seas, pi head seas.
    """
    problems = encounter_problems(speed, heading)
    if problems:
        raise InputError(problems)
    return np.abs(_signed_encounter_frequency(np.asarray(omega, dtype=float), float(speed), float(heading)))


def encounter_problems(speed: Any, heading: Any) -> list[str]:
    problems: list[str] = []
    if (speed is None) != (heading is None):
        given, missing = ("speed", "heading") if heading is None else ("heading", "speed")
        problems.append(f"{missing}: expected a number with {given} (encounter frequency), found None")
        return problems
    if speed is not None:
        problems += [p for p in (number_problem(speed, "speed", low=0.0, low_inclusive=True), number_problem(heading, "heading")) if p]
    return problems


# --------------------------------------------------------------------------- exosystem


@dataclass(frozen=True, eq=False)
class Exosystem:
    r"""The wave exosystem xi' = G xi, F = H xi (paper eq. 5-7).

    Attributes
    ----------
    G
        (n, n) block-diagonal oscillator matrix, blocks [[0, 1], [-omega_e,j^2, 0]].
    H
        (4, n) map of xi onto the plant channels [F_w, F_q, F_theta, F_z].
    xi0
        (n,) initial state [v_1(0), v_1'(0), ...].
    components
        The sea's components (absolute frequencies, sea phases).
    omega_e
        (l,) frequencies the vehicle sees: the encounter frequencies with forward speed,
        otherwise ``components.omega``.
    phase_e
        (l,) phases the vehicle sees: ``components.phase``, negated (mod 2 pi) where the
        signed encounter frequency is negative (the wave overtakes the vehicle faster than it
        advances), since cos(+w t + eps) = cos(-w t - eps).

    With n = 2 l, the vehicle sees v_j(t) = L_j cos(-omega_e,j t + phase_e,j).
    """

    G: np.ndarray
    H: np.ndarray
    xi0: np.ndarray
    components: WaveComponents
    omega_e: np.ndarray
    phase_e: np.ndarray

    def __post_init__(self) -> None:
        for name in ("G", "H", "xi0", "omega_e", "phase_e"):
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def n(self) -> int:
        """Number of exosystem states, 2 per component."""
        return int(self.xi0.size)

    def subsystem(self, indices: Any) -> Exosystem:
        """The exosystem of the components ``indices`` alone (0-based, in increasing order): their
        2x2 blocks of G, columns of H and entries of xi0, as if the sea had no others."""
        indices = np.asarray(indices, dtype=int)
        states = (2 * indices[:, None] + np.arange(2)).ravel()
        c = self.components
        chosen = WaveComponents(omega=c.omega[indices], d_omega=c.d_omega[indices], amplitude=c.amplitude[indices], phase=c.phase[indices])
        return Exosystem(
            G=self.G[np.ix_(states, states)],
            H=self.H[:, states],
            xi0=self.xi0[states],
            components=chosen,
            omega_e=self.omega_e[indices],
            phase_e=self.phase_e[indices],
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain lists for YAML/JSON: ``n, G, H, xi0`` (the keys of an explicit
        ``disturbance`` block) and ``components`` (omega, d_omega, amplitude, phase, omega_e,
        phase_e) for the record. A sea of more than 16 components gives G by its 2x2 diagonal
        blocks, ``G_blocks`` (l x 2 x 2), as the WaveBlocks FMU takes it: the dense G would be
        a million numbers at 512 components."""
        from cosim.control.block_diagonal import diagonal_blocks

        c = self.components
        blocks = diagonal_blocks(self.G) if self.n > DENSE_STATES else None
        return {
            "n": self.n,
            **({"G": self.G.tolist()} if blocks is None else {"G_blocks": blocks.tolist()}),
            "H": self.H.tolist(),
            "xi0": self.xi0.tolist(),
            "components": {
                "omega": c.omega.tolist(),
                "d_omega": c.d_omega.tolist(),
                "amplitude": c.amplitude.tolist(),
                "phase": c.phase.tolist(),
                "omega_e": self.omega_e.tolist(),
                "phase_e": self.phase_e.tolist(),
            },
        }


def exosystem_from_components(
    components: WaveComponents,
    gain: Any,
    *,
    speed: float | None = None,
    heading: float | None = None,
    max_states: int = MAX_EXOSYSTEM_STATES,
) -> Exosystem:
    r"""Exosystem matrices for given components and channel gains.

    With :math:`\omega_{e,j}` the frequency the vehicle sees (:func:`encounter_frequency`
    when ``speed`` and ``heading`` are given, else :math:`\omega_j`) and
    :math:`\varphi_j` its phase (see :class:`Exosystem`):

    .. math::

        v_j = L_j \cos(-\omega_{e,j} t + \varphi_j), \qquad
        \dot v_j = L_j \omega_{e,j} \sin(-\omega_{e,j} t + \varphi_j),

        G = \operatorname{blockdiag}_j \begin{bmatrix} 0 & 1 \\ -\omega_{e,j}^2 & 0
            \end{bmatrix}, \quad
        \xi_0 = [L_1 \cos\varphi_1,\; L_1 \omega_{e,1} \sin\varphi_1,\; \dots], \quad
        H_{:, 2j} = \text{gain}_{:, j},\; H_{:, 2j+1} = 0.

    Two components with the same omega_e make (G, H) unobservable, and omega_e = 0 (a
    component the vehicle rides at its phase speed) is a double-integrator block; the
    observer design reports both.

    Parameters
    ----------
    components
        From :func:`discretise_spectrum`.
    gain
        (4, l) channel gains, F = gain @ [v_1, ..., v_l] (:mod:`cosim.waves.forces`).
    speed, heading
        Forward speed [m/s] and heading [rad] for the encounter frequency, both or neither.
    max_states
        Most exosystem states allowed (the FMU's capacity).
    """
    l = len(components)
    problems = encounter_problems(speed, heading)
    if not (is_integer(max_states) and max_states >= 2):
        problems.append(f"max_states: expected an integer >= 2, found {max_states!r}")
    elif 2 * l > max_states:
        problems.append(f"spectrum.components: expected at most {max_states // 2} components (max_states = {max_states}), found {l}")
    gain = np.asarray(gain, dtype=float)
    if gain.shape != (4, l):
        problems.append(f"gain: expected shape (4, {l}), found {gain.shape}")
    if problems:
        raise InputError(problems)

    if speed is None:
        omega_e = components.omega.copy()
        phase_e = components.phase.copy()
    else:
        assert heading is not None  # both or neither, checked above
        signed = _signed_encounter_frequency(components.omega, float(speed), float(heading))
        omega_e = np.abs(signed)
        phase_e = np.where(signed < 0, np.mod(-components.phase, 2.0 * np.pi), components.phase)

    n = 2 * l
    G = np.zeros((n, n))
    H = np.zeros((4, n))
    xi0 = np.zeros(n)
    even = np.arange(0, n, 2)
    G[even, even + 1] = 1.0
    G[even + 1, even] = -(omega_e**2)
    H[:, even] = gain
    xi0[even] = components.amplitude * np.cos(phase_e)
    xi0[even + 1] = components.amplitude * omega_e * np.sin(phase_e)
    return Exosystem(G=G, H=H, xi0=xi0, components=components, omega_e=omega_e, phase_e=phase_e)


def component_strengths(exo: Exosystem) -> np.ndarray:
    r"""The RMS size of each component's push on the plant, :math:`s_j = \sqrt{\overline{\lVert
    H_j \xi_j(t) \rVert^2}}` over its period.

    With :math:`\xi_j = L_j [\cos\theta, \omega_{e,j} \sin\theta]`, :math:`\theta = -\omega_{e,j} t
    + \varphi_j`, and the columns :math:`h_{j,1}, h_{j,2}` of :math:`H_j`,

    .. math::

        s_j^2 = \frac{L_j^2}{2} \left(\lVert h_{j,1} \rVert^2 + \omega_{e,j}^2 \lVert h_{j,2} \rVert^2\right).

    Both force models push every component along one direction of the four channels
    (:mod:`cosim.waves.forces`), so the channels' different units do not change the order.
    """
    first, second = exo.H[:, 0::2], exo.H[:, 1::2]
    power = 0.5 * exo.components.amplitude**2 * (np.sum(first**2, axis=0) + exo.omega_e**2 * np.sum(second**2, axis=0))
    return np.sqrt(power)


def strongest_components(exo: Exosystem, count: int) -> np.ndarray:
    """The ``count`` components of largest :func:`component_strengths`, in increasing order of
    frequency (0-based); equally strong components are taken from the lowest frequency up."""
    order = np.argsort(-component_strengths(exo), kind="stable")
    return np.sort(order[:count])


def force_time_series(exo: Exosystem, t: Any) -> np.ndarray:
    r"""The disturbance F(t) as a direct sum of cosines, independent of G (for checking).

    .. math::

        F(t) = \sum_j \left( H_{:, 2j}\, L_j \cos(-\omega_{e,j} t + \varphi_j)
               + H_{:, 2j+1}\, L_j \omega_{e,j} \sin(-\omega_{e,j} t + \varphi_j) \right)

    Parameters
    ----------
    exo
        The exosystem.
    t
        Times [s], a 1-D array (or scalar).

    Returns
    -------
    numpy.ndarray
        (len(t), 4) array of [F_w, F_q, F_theta, F_z].
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    angle = -np.outer(t, exo.omega_e) + exo.phase_e  # (len(t), l)
    amplitude = exo.components.amplitude
    v = amplitude * np.cos(angle)
    v_dot = amplitude * exo.omega_e * np.sin(angle)
    return v @ exo.H[:, 0::2].T + v_dot @ exo.H[:, 1::2].T
