r"""Sea states to wave exosystems: spectra, discretisation, and the matrices G, H, xi0.

An irregular sea is a sum of l cosines (paper eq. 3),

.. math::

    v_j(t) = L_j \cos(-\omega_j t + \varepsilon_j), \qquad
    L_j = \sqrt{2 S(\omega_j)\, \Delta\omega_j},

with amplitudes from a wave spectrum S and phases :math:`\varepsilon_j` uniform in
[0, 2 pi) from a seed. Each component is the output of a harmonic oscillator, so the whole sea
is the linear exosystem xi' = G xi, F = H xi of paper eq. 5-7 with the interleaved state
xi = [v_1, v_1', v_2, v_2', ...] and

.. math::

    G = \operatorname{blockdiag}_j \begin{bmatrix} 0 & 1 \\ -\omega_j^2 & 0 \end{bmatrix}.

H maps the components onto the plant's four state-derivative channels [w, q, theta, z]
(:mod:`cosim.wave_forces`). :func:`exosystem_from_spectrum` does all of it from the
``disturbance.spectrum`` mapping of a scenario (SPEC section 5).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from scipy.constants import g as GRAVITY  # standard gravity, 9.80665 m/s^2
from scipy.optimize import brentq

from cosim.errors import ScenarioError
from cosim.wave_forces import constant_gain_matrix, long_wave_gain_matrix

__all__ = [
    "BIN_KINDS",
    "FORCE_MODELS",
    "GRAVITY",
    "MAX_STATES",
    "SPECTRUM_TYPES",
    "Exosystem",
    "WaveComponents",
    "depth_attenuation",
    "discretise_spectrum",
    "encounter_frequency",
    "exosystem_from_components",
    "exosystem_from_spectrum",
    "force_time_series",
    "jonswap_spectrum",
    "pierson_moskowitz_spectrum",
    "plot_waves",
    "significant_wave_height",
    "wave_number",
]

SPECTRUM_TYPES = ("jonswap", "pierson_moskowitz")
BIN_KINDS = ("equal_energy", "equal_width")
FORCE_MODELS = ("long_wave",)
#: States the WaveExosystem FMU can hold (SPEC section 2); two per wave component.
MAX_STATES = 32

_SPEC_KEYS = ("type", "Hs", "Tp", "gamma", "components", "omega", "bins", "seed", "gains", "force_model")
_DEFAULT_GAMMA = 3.3
_DEFAULT_BINS = "equal_energy"
_DEFAULT_SEED = 0

# Composite Gauss-Legendre rule for the spectral moments: vectorised (one call of S per
# integral, unlike scipy.integrate.quad) and accurate to round-off for these smooth spectra,
# so the tests can check it against quad independently.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)
# Cells of the cumulative spectrum used to bracket the equal-energy bin edges.
_CUMULATIVE_CELLS = 1024


# --------------------------------------------------------------------------- validation


def _is_number(value: Any) -> bool:
    return (
        isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _is_integer(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _check_number(
    problems: list[str],
    field: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = False,
) -> float | None:
    """Append a problem unless ``value`` is a finite number in the range; return it as float."""
    if low is not None and high is not None:
        expected = f"a number in [{low:g}, {high:g}]"
    elif low is not None:
        expected = f"a number {'>=' if low_inclusive else '>'} {low:g}"
    else:
        expected = "a number"
    if not _is_number(value):
        problems.append(f"{field}: expected {expected}, found {value!r}")
        return None
    x = float(value)
    too_low = low is not None and (x < low if (low_inclusive or high is not None) else x <= low)
    too_high = high is not None and x > high
    if too_low or too_high:
        problems.append(f"{field}: expected {expected}, found {value!r}")
        return None
    return x


def _sea_state_problems(hs: Any, tp: Any, gamma: Any | None, *, where: str) -> list[str]:
    problems: list[str] = []
    _check_number(problems, f"{where}.Hs", hs, low=0.0)
    _check_number(problems, f"{where}.Tp", tp, low=0.0)
    if gamma is not None:
        _check_number(problems, f"{where}.gamma", gamma, low=1.0, high=10.0)
    return problems


def _omega_range_problems(omega_range: Any, *, where: str) -> list[str]:
    field = f"{where}.omega"
    ok = (
        isinstance(omega_range, (list, tuple, np.ndarray))
        and len(omega_range) == 2
        and all(_is_number(v) for v in omega_range)
        and 0 < float(omega_range[0]) < float(omega_range[1])
    )
    if ok:
        return []
    return [f"{field}: expected [lo, hi] in rad/s with 0 < lo < hi, found {_show(omega_range)}"]


def _components_problems(components: Any, *, max_states: int, where: str) -> list[str]:
    most = max_states // 2
    if _is_integer(components) and 1 <= components <= most:
        return []
    return [
        f"{where}.components: expected an integer from 1 to {most} (the exosystem holds at most "
        f"max_states = {max_states} states, 2 per component), found {components!r}"
    ]


def _show(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return repr(value.tolist())
    return repr(value)


# --------------------------------------------------------------------------- spectra


def pierson_moskowitz_spectrum(omega: Any, *, hs: float, tp: float, where: str = "spectrum") -> np.ndarray:
    r"""Modified Pierson-Moskowitz (ITTC / Bretschneider) spectrum.

    .. math::

        S(\omega) = \frac{5}{16} H_s^2 \omega_0^4 \omega^{-5}
                    \exp\!\left(-\frac{5}{4}\left(\frac{\omega_0}{\omega}\right)^4\right),
        \qquad \omega_0 = \frac{2\pi}{T_p},

    whose zeroth moment over (0, inf) is exactly :math:`H_s^2 / 16`.

    Parameters
    ----------
    omega
        Frequencies [rad/s]; S = 0 at omega <= 0 (its limit at 0+).
    hs
        Significant wave height H_s > 0 [m].
    tp
        Peak period T_p > 0 [s].
    where
        Dotted name of the spectrum in error messages.

    Returns
    -------
    numpy.ndarray
        S(omega) [m^2 s / rad], the shape of ``omega``.
    """
    problems = _sea_state_problems(hs, tp, None, where=where)
    if problems:
        raise ScenarioError(problems)
    return _pierson_moskowitz(np.asarray(omega, dtype=float), float(hs), float(tp))


def _pierson_moskowitz(omega: np.ndarray, hs: float, tp: float) -> np.ndarray:
    omega_0 = 2.0 * np.pi / tp
    positive = omega > 0
    safe = np.where(positive, omega, 1.0)  # avoids 0**-5 warnings; masked out below
    s = 5.0 / 16.0 * hs**2 * omega_0**4 * safe**-5 * np.exp(-1.25 * (omega_0 / safe) ** 4)
    return np.where(positive, s, 0.0)


def jonswap_spectrum(
    omega: Any, *, hs: float, tp: float, gamma: float = _DEFAULT_GAMMA, where: str = "spectrum"
) -> np.ndarray:
    r"""JONSWAP spectrum, the Pierson-Moskowitz spectrum with a peak enhancement.

    .. math::

        S(\omega) = (1 - 0.287 \ln\gamma)\, S_{PM}(\omega)\, \gamma^{r}, \qquad
        r = \exp\!\left(-\frac{(\omega - \omega_0)^2}{2 \sigma^2 \omega_0^2}\right),

    with :math:`\sigma = 0.07` for :math:`\omega \le \omega_0` and 0.09 above. The factor
    (1 - 0.287 ln gamma) keeps the zeroth moment near :math:`H_s^2 / 16` only approximately:
    within 1 % for 1 <= gamma <= 7 and 3.6 % at gamma = 10 (checked in tests/test_waves.py).

    Parameters
    ----------
    omega
        Frequencies [rad/s]; S = 0 at omega <= 0.
    hs, tp
        Significant wave height [m] and peak period [s], both > 0.
    gamma
        Peak enhancement factor in [1, 10]; gamma = 1 is Pierson-Moskowitz.
    where
        Dotted name of the spectrum in error messages.

    Returns
    -------
    numpy.ndarray
        S(omega) [m^2 s / rad], the shape of ``omega``.
    """
    problems = _sea_state_problems(hs, tp, gamma, where=where)
    if problems:
        raise ScenarioError(problems)
    return _jonswap(np.asarray(omega, dtype=float), float(hs), float(tp), float(gamma))


def _jonswap(omega: np.ndarray, hs: float, tp: float, gamma: float) -> np.ndarray:
    omega_0 = 2.0 * np.pi / tp
    sigma = np.where(omega <= omega_0, 0.07, 0.09)
    r = np.exp(-((omega - omega_0) ** 2) / (2.0 * sigma**2 * omega_0**2))
    return (1.0 - 0.287 * np.log(gamma)) * _pierson_moskowitz(omega, hs, tp) * gamma**r


# --------------------------------------------------------------------------- discretisation


@dataclass(frozen=True, eq=False)
class WaveComponents:
    """The l cosines v_j(t) = L_j cos(-omega_j t + eps_j) a sea state is made of.

    Attributes
    ----------
    omega
        Absolute (earth-fixed) frequencies omega_j [rad/s].
    d_omega
        Bin widths Delta omega_j [rad/s].
    amplitude
        Amplitudes L_j [m].
    phase
        Phases eps_j in [0, 2 pi) [rad].

    The arrays are read-only. Compare two instances field by field (``numpy.array_equal``);
    ``==`` is identity, since elementwise array equality has no single truth value.
    """

    omega: np.ndarray
    d_omega: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray

    def __post_init__(self) -> None:
        for name in ("omega", "d_omega", "amplitude", "phase"):
            array = np.array(getattr(self, name), dtype=float)  # a private copy
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        sizes = {getattr(self, name).shape for name in ("omega", "d_omega", "amplitude", "phase")}
        if len(sizes) != 1 or self.omega.ndim != 1:
            raise ValueError(f"WaveComponents: expected four 1-D arrays of one length, found shapes {sizes}")

    def __len__(self) -> int:
        return int(self.omega.size)


def _integrate(
    spectrum: Callable[[np.ndarray], np.ndarray],
    a: np.ndarray,
    b: np.ndarray,
    *,
    moment: int = 0,
    panels: int = 64,
) -> np.ndarray:
    r"""Spectral moments :math:`\int_a^b \omega^n S(\omega)\, d\omega` for arrays of bins."""
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b = np.atleast_1d(np.asarray(b, dtype=float))
    split = np.linspace(0.0, 1.0, panels + 1)
    left = a[:, None] + (b - a)[:, None] * split[None, :-1]
    half = ((b - a) / (2 * panels))[:, None, None]
    nodes = left[:, :, None] + half * (1.0 + _GL_NODES[None, None, :])
    values = spectrum(nodes) * nodes**moment
    return np.sum(values * _GL_WEIGHTS * half, axis=(1, 2))


def discretise_spectrum(
    spectrum: Callable[[np.ndarray], np.ndarray],
    *,
    omega_range: Sequence[float],
    components: int,
    bins: str = _DEFAULT_BINS,
    seed: int = _DEFAULT_SEED,
    where: str = "spectrum",
) -> WaveComponents:
    r"""Split a spectrum over [omega_lo, omega_hi] into l cosines with random phases.

    Two ways to place the bins:

    ``equal_width``
        l bins of width :math:`\Delta\omega = (\omega_{hi} - \omega_{lo}) / l`, omega_j at the
        bin centres, :math:`L_j = \sqrt{2 S(\omega_j) \Delta\omega}` (paper eq. 4). The sum of
        :math:`L_j^2/2` is the midpoint rule for m0, which misses a narrow JONSWAP peak when l
        is small (about 8 % of m0 for Hs 2, Tp 9, gamma 3.3, l = 16 over [0.3, 2.5]).
    ``equal_energy``
        Bin edges where the cumulative integral of S over the range reaches k/l of its total,
        so every bin holds the same energy :math:`m_{0,j} = \int_{bin} S\, d\omega`;
        omega_j is the bin's energy centroid :math:`m_{1,j} / m_{0,j}` (not its midpoint), and
        :math:`L_j = \sqrt{2 m_{0,j}}`, so each component carries its bin's energy exactly and
        :math:`\sum_j L_j^2 / 2 = \int_{\omega_{lo}}^{\omega_{hi}} S\, d\omega`. The default,
        because with at most 16 components it is the one that gives back H_s.

    Phases :math:`\varepsilon_j` are uniform in [0, 2 pi) from
    ``numpy.random.default_rng(seed)``, drawn in order of increasing frequency, so the same
    seed gives identical components and the phases do not depend on the bin kind.

    Parameters
    ----------
    spectrum
        Vectorised S(omega) [m^2 s / rad], e.g. ``functools.partial(jonswap_spectrum, hs=2,
        tp=9)``.
    omega_range
        [omega_lo, omega_hi] [rad/s], 0 < lo < hi.
    components
        Number of components l >= 1.
    bins
        ``"equal_energy"`` or ``"equal_width"``.
    seed
        Seed of the phases, an integer >= 0.
    where
        Dotted name of the spectrum in error messages.

    Returns
    -------
    WaveComponents

    Raises
    ------
    ScenarioError
        For a bad range, count, bin kind or seed (all listed), or a spectrum with no energy in
        the range.
    """
    problems = _omega_range_problems(omega_range, where=where)
    if not (_is_integer(components) and components >= 1):
        problems.append(f"{where}.components: expected an integer >= 1, found {components!r}")
    if bins not in BIN_KINDS:
        problems.append(f"{where}.bins: expected one of {', '.join(BIN_KINDS)}, found {bins!r}")
    if not (_is_integer(seed) and seed >= 0):
        problems.append(f"{where}.seed: expected an integer >= 0, found {seed!r}")
    if problems:
        raise ScenarioError(problems)

    lo, hi = float(omega_range[0]), float(omega_range[1])
    l = int(components)
    # Cumulative integral on a fine grid of cells; each bin edge is then found inside its cell.
    nodes = np.linspace(lo, hi, _CUMULATIVE_CELLS + 1)
    cumulative = np.concatenate(([0.0], np.cumsum(_integrate(spectrum, nodes[:-1], nodes[1:], panels=1))))
    total = float(cumulative[-1])
    if not total > 0:
        raise ScenarioError(
            f"{where}.omega: the spectrum has no energy in [{lo:g}, {hi:g}] rad/s; widen the range "
            "towards the peak frequency 2 pi / Tp"
        )

    if bins == "equal_width":
        edges = np.linspace(lo, hi, l + 1)
        omega = 0.5 * (edges[:-1] + edges[1:])
        d_omega = np.diff(edges)
        amplitude = np.sqrt(2.0 * spectrum(omega) * d_omega)
    else:
        edges = np.empty(l + 1)
        edges[0], edges[-1] = lo, hi
        for i in range(1, l):
            target = total * i / l
            cell = int(np.clip(np.searchsorted(cumulative, target, side="right") - 1, 0, _CUMULATIVE_CELLS - 1))
            start, below = nodes[cell], cumulative[cell]

            def excess(x: float, start: float = start, rest: float = target - below) -> float:
                return float(_integrate(spectrum, start, x, panels=1)[0]) - rest

            # The cumulative integral increases, so the root in its cell is unique.
            edges[i] = brentq(excess, start, nodes[cell + 1], xtol=1e-14, rtol=4 * np.finfo(float).eps)
        m0 = _integrate(spectrum, edges[:-1], edges[1:])
        m1 = _integrate(spectrum, edges[:-1], edges[1:], moment=1)
        omega = m1 / m0
        d_omega = np.diff(edges)
        amplitude = np.sqrt(2.0 * m0)

    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, size=l)
    return WaveComponents(omega=omega, d_omega=d_omega, amplitude=amplitude, phase=phase)


def significant_wave_height(components: WaveComponents) -> float:
    r"""Significant wave height of a discretised sea, :math:`H_s = 4 \sqrt{m_0}`.

    .. math::

        m_0 = \sum_j \frac{L_j^2}{2}

    (the variance of :math:`\sum_j v_j(t)` for independent uniform phases).
    """
    return float(4.0 * np.sqrt(0.5 * np.sum(components.amplitude**2)))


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
    problems: list[str] = []
    d = _check_number(problems, "depth", depth, low=0.0, low_inclusive=True)
    if problems:
        raise ScenarioError(problems)
    return np.exp(-wave_number(omega) * d)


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
    problems = _encounter_problems(speed, heading)
    if problems:
        raise ScenarioError(problems)
    return np.abs(_signed_encounter_frequency(np.asarray(omega, dtype=float), float(speed), float(heading)))


def _encounter_problems(speed: Any, heading: Any) -> list[str]:
    problems: list[str] = []
    if (speed is None) != (heading is None):
        given, missing = ("speed", "heading") if heading is None else ("heading", "speed")
        problems.append(f"{missing}: expected a number with {given} (encounter frequency), found None")
        return problems
    if speed is not None:
        _check_number(problems, "speed", speed, low=0.0, low_inclusive=True)
        _check_number(problems, "heading", heading)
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

    def to_dict(self) -> dict[str, Any]:
        """Plain lists for YAML/JSON: ``n, G, H, xi0`` (the keys of an explicit
        ``disturbance`` block) and ``components`` (omega, d_omega, amplitude, phase, omega_e,
        phase_e) for the record."""
        c = self.components
        return {
            "n": self.n,
            "G": self.G.tolist(),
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
    max_states: int = MAX_STATES,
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
        (4, l) channel gains, F = gain @ [v_1, ..., v_l] (:mod:`cosim.wave_forces`).
    speed, heading
        Forward speed [m/s] and heading [rad] for the encounter frequency, both or neither.
    max_states
        Most exosystem states allowed (the FMU's capacity).
    """
    l = len(components)
    problems = _encounter_problems(speed, heading)
    if not (_is_integer(max_states) and max_states >= 2):
        problems.append(f"max_states: expected an integer >= 2, found {max_states!r}")
    elif 2 * l > max_states:
        problems.append(
            f"spectrum.components: expected at most {max_states // 2} components (max_states = "
            f"{max_states}), found {l}"
        )
    gain = np.asarray(gain, dtype=float)
    if gain.shape != (4, l):
        problems.append(f"gain: expected shape (4, {l}), found {gain.shape}")
    if problems:
        raise ScenarioError(problems)

    if speed is None:
        omega_e = components.omega.copy()
        phase_e = components.phase.copy()
    else:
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


def _density(kind: str, hs: float, tp: float, gamma: float) -> Callable[[np.ndarray], np.ndarray]:
    if kind == "pierson_moskowitz":
        return partial(_pierson_moskowitz, hs=hs, tp=tp)
    return partial(_jonswap, hs=hs, tp=tp, gamma=gamma)


def _parse_spectrum(spec: Any, *, max_states: int, where: str) -> tuple[dict[str, Any], list[str]]:
    """Check a spectrum mapping; return its values with defaults and every problem found."""
    if not isinstance(spec, Mapping):
        return {}, [f"{where}: expected a mapping (type, Hs, Tp, ...), found {_show(spec)}"]
    problems: list[str] = []
    unknown = [key for key in spec if key not in _SPEC_KEYS]
    for key in unknown:
        problems.append(f"{where}.{key}: unknown key; expected one of {', '.join(_SPEC_KEYS)}")
    for key in ("type", "Hs", "Tp", "components", "omega"):
        if key not in spec:
            problems.append(f"{where}.{key}: required, found nothing (missing)")

    kind = spec.get("type")
    if "type" in spec and kind not in SPECTRUM_TYPES:
        problems.append(f"{where}.type: expected one of {', '.join(SPECTRUM_TYPES)}, found {kind!r}")
    # gamma only shapes a JONSWAP spectrum; Pierson-Moskowitz is gamma = 1 whatever is given,
    # so that a sweep over the type can keep one base file.
    gamma = spec.get("gamma", _DEFAULT_GAMMA) if kind != "pierson_moskowitz" else None
    # A missing Hs or Tp is already reported as required; a valid stand-in avoids a second line.
    problems += _sea_state_problems(spec.get("Hs", 1.0), spec.get("Tp", 1.0), gamma, where=where)
    if "components" in spec:
        problems += _components_problems(spec["components"], max_states=max_states, where=where)
    if "omega" in spec:
        problems += _omega_range_problems(spec["omega"], where=where)
    bins = spec.get("bins", _DEFAULT_BINS)
    if bins not in BIN_KINDS:
        problems.append(f"{where}.bins: expected one of {', '.join(BIN_KINDS)}, found {bins!r}")
    seed = spec.get("seed", _DEFAULT_SEED)
    if not (_is_integer(seed) and seed >= 0):
        problems.append(f"{where}.seed: expected an integer >= 0, found {seed!r}")

    has_gains, has_model = "gains" in spec, "force_model" in spec
    if has_gains == has_model:
        problems.append(
            f"{where}: expected exactly one of gains: [T_w, T_q, T_theta, T_z] or force_model: "
            f"{' | '.join(FORCE_MODELS)}, found {'both' if has_gains else 'neither'}"
        )
    if has_gains:
        gains = spec["gains"]
        if not (
            isinstance(gains, (list, tuple)) and len(gains) == 4 and all(_is_number(v) for v in gains)
        ):
            problems.append(f"{where}.gains: expected 4 numbers [T_w, T_q, T_theta, T_z], found {_show(gains)}")
    if has_model and spec["force_model"] not in FORCE_MODELS:
        problems.append(
            f"{where}.force_model: expected one of {', '.join(FORCE_MODELS)}, found {spec['force_model']!r}"
        )
    values = {
        "type": kind,
        "Hs": spec.get("Hs"),
        "Tp": spec.get("Tp"),
        "gamma": gamma,
        "components": spec.get("components"),
        "omega": spec.get("omega"),
        "bins": bins,
        "seed": seed,
        "gains": spec.get("gains"),
        "force_model": spec.get("force_model"),
    }
    return values, problems


def exosystem_from_spectrum(
    spec: Mapping[str, Any],
    *,
    depth: float | None = None,
    speed: float | None = None,
    heading: float | None = None,
    coefficients: Mapping[str, Any] | str | Path | None = None,
    max_states: int = MAX_STATES,
    where: str = "spectrum",
) -> Exosystem:
    r"""Build the wave exosystem (G, H, xi0) from a sea-state description (SPEC section 5).

    The mapping is the ``disturbance.spectrum`` block of a scenario::

        {type: jonswap | pierson_moskowitz, Hs: 2.0, Tp: 9.0, gamma: 3.3, components: 16,
         omega: [0.3, 2.5], bins: equal_energy | equal_width, seed: 7,
         gains: [T_w, T_q, T_theta, T_z]   # or: force_model: long_wave}

    Defaults: gamma 3.3 (used by jonswap only), bins equal_energy, seed 0. The components
    come from :func:`discretise_spectrum`; H from

    * ``gains``: :math:`F_c = T_c \sum_j e^{-k_j d} v_j` (the paper's constant gains; the
      factor e^{-k_j d} only when ``depth`` is given), or
    * ``force_model: long_wave``: the heave force
      :math:`(\rho V - Z_{\dot w}) a_z` through the mass matrix,
      :func:`cosim.wave_forces.long_wave_gain_matrix` (at the surface when ``depth`` is None).

    Parameters
    ----------
    spec
        The spectrum mapping.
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
        Dotted name of the mapping in error messages, e.g. ``"disturbance.spectrum"``.

    Returns
    -------
    Exosystem

    Raises
    ------
    ScenarioError
        Listing every problem of the mapping and the keyword arguments at once.
    """
    if not (_is_integer(max_states) and max_states >= 2):
        raise ScenarioError(f"max_states: expected an integer >= 2, found {max_states!r}")
    values, problems = _parse_spectrum(spec, max_states=max_states, where=where)
    if depth is not None:
        _check_number(problems, "depth", depth, low=0.0, low_inclusive=True)
    problems += _encounter_problems(speed, heading)
    if problems:
        raise ScenarioError(problems)

    density = _density(values["type"], float(values["Hs"]), float(values["Tp"]), values["gamma"])
    components = discretise_spectrum(
        density,
        omega_range=values["omega"],
        components=values["components"],
        bins=values["bins"],
        seed=values["seed"],
        where=where,
    )
    attenuation = depth_attenuation(components.omega, depth=0.0 if depth is None else depth)
    if values["gains"] is not None:
        gain = constant_gain_matrix(values["gains"], attenuation, where=f"{where}.gains")
    else:
        gain = long_wave_gain_matrix(components.omega, attenuation, coefficients=coefficients)
    return exosystem_from_components(components, gain, speed=speed, heading=heading, max_states=max_states)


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


# --------------------------------------------------------------------------- plot


def plot_waves(
    spec: Mapping[str, Any],
    *,
    path: str | Path | None = None,
    depth: float | None = None,
    speed: float | None = None,
    heading: float | None = None,
    coefficients: Mapping[str, Any] | str | Path | None = None,
    duration: float | None = None,
    max_states: int = MAX_STATES,
    where: str = "spectrum",
) -> Any:
    """Three panels for a sea state: spectrum, component amplitudes, force sample.

    Top: the continuous spectrum with the discretisation range shaded and the chosen
    components marked at (omega_j, S(omega_j)). Middle: the amplitudes L_j against omega_j.
    Bottom: F(t) (:func:`force_time_series`) over ``duration`` seconds (default 10 Tp).
    Drawn on a figure with its own Agg canvas, so no pyplot state or display is touched.

    Parameters
    ----------
    spec, depth, speed, heading, coefficients, max_states, where
        As for :func:`exosystem_from_spectrum`.
    path
        Where to write the image (format from the suffix, e.g. ``.png``); None to only draw.
    duration
        Length of the force sample [s], > 0.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    exo = exosystem_from_spectrum(
        spec,
        depth=depth,
        speed=speed,
        heading=heading,
        coefficients=coefficients,
        max_states=max_states,
        where=where,
    )
    values, _ = _parse_spectrum(spec, max_states=max_states, where=where)
    hs, tp = float(values["Hs"]), float(values["Tp"])
    if duration is None:
        duration = 10.0 * tp
    problems: list[str] = []
    _check_number(problems, "duration", duration, low=0.0)
    if problems:
        raise ScenarioError(problems)

    density = _density(values["type"], hs, tp, values["gamma"])
    lo, hi = (float(v) for v in values["omega"])
    comps = exo.components
    grid = np.linspace(0.5 * lo, max(1.2 * hi, 3.0 * 2.0 * np.pi / tp), 800)

    fig = Figure(figsize=(8.0, 9.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax_s, ax_l, ax_f = fig.subplots(3, 1)

    ax_s.plot(grid, density(grid), color="C0", label=f"{values['type']} Hs={hs:g} m, Tp={tp:g} s")
    ax_s.axvspan(lo, hi, color="C0", alpha=0.08, label="discretised range")
    ax_s.plot(comps.omega, density(comps.omega), "o", color="C3", label=f"{len(comps)} components ({values['bins']})")
    ax_s.vlines(comps.omega, 0.0, density(comps.omega), color="C3", linewidth=0.8)
    ax_s.set_xlabel("omega [rad/s]")
    ax_s.set_ylabel("S(omega) [m^2 s/rad]")
    ax_s.set_title(f"Spectrum; discretised Hs = {significant_wave_height(comps):.3f} m")
    ax_s.legend(fontsize="small")

    ax_l.stem(comps.omega, comps.amplitude)
    ax_l.set_xlabel("omega [rad/s]")
    ax_l.set_ylabel("L_j [m]")
    ax_l.set_title(f"Component amplitudes (seed {values['seed']})")

    t = np.linspace(0.0, float(duration), 2000)
    force = force_time_series(exo, t)
    for c, name in enumerate(("F_w", "F_q", "F_theta", "F_z")):
        if np.any(force[:, c]):
            ax_f.plot(t, force[:, c], label=name)
    ax_f.set_xlabel("t [s]")
    ax_f.set_ylabel("F (state derivative units)")
    ax_f.set_title("Disturbance on the plant channels" + ("" if depth is None else f" at depth {depth:g} m"))
    ax_f.legend(fontsize="small")

    if path is not None:
        fig.savefig(path, dpi=100)
    return fig
