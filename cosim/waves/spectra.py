r"""Wave spectra and their discretisation into cosines with random phases.

An irregular sea is a sum of l cosines (paper eq. 3),

.. math::

    v_j(t) = L_j \cos(-\omega_j t + \varepsilon_j), \qquad
    L_j = \sqrt{2 S(\omega_j)\, \Delta\omega_j},

with amplitudes from a wave spectrum S (modified Pierson-Moskowitz or JONSWAP, from Hs and Tp)
and phases :math:`\varepsilon_j` uniform in [0, 2 pi) from a seed. The formulas and their
checks are in ``docs/sea-states.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.errors import InputError
from cosim.numbers import is_integer, is_number, number_problem

__all__ = [
    "BIN_KINDS",
    "SPECTRUM_TYPES",
    "WaveComponents",
    "discretise_spectrum",
    "jonswap_spectrum",
    "pierson_moskowitz_spectrum",
    "significant_wave_height",
]

SPECTRUM_TYPES = ("jonswap", "pierson_moskowitz")
BIN_KINDS = ("equal_energy", "equal_width")
DEFAULT_GAMMA = 3.3
DEFAULT_BINS = "equal_energy"
DEFAULT_SEED = 0

# Composite Gauss-Legendre rule for the spectral moments: vectorised (one call of S per
# integral, unlike scipy.integrate.quad) and accurate to round-off for these smooth spectra,
# so the tests can check it against quad independently.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)
# Cells of the cumulative spectrum used to bracket the equal-energy bin edges.
_CUMULATIVE_CELLS = 1024
# The edges' tolerance (absolute and relative, as scipy.optimize.brentq's xtol and rtol would be
# given) and a bound on Newton's passes: from the cell's linear interpolation it needs three or four.
_EDGE_XTOL, _EDGE_RTOL = 1e-14, 4 * np.finfo(float).eps
_MAX_NEWTON_STEPS = 60


# --------------------------------------------------------------------------- validation


def sea_state_problems(hs: Any, tp: Any, gamma: Any | None, *, where: str) -> list[str]:
    problems = [number_problem(hs, f"{where}.Hs", low=0.0), number_problem(tp, f"{where}.Tp", low=0.0)]
    if gamma is not None:
        problems.append(number_problem(gamma, f"{where}.gamma", low=1.0, high=10.0))
    return [p for p in problems if p]


def omega_range_problems(omega_range: Any, *, where: str) -> list[str]:
    field = f"{where}.omega"
    ok = (
        isinstance(omega_range, (list, tuple, np.ndarray))
        and len(omega_range) == 2
        and all(is_number(v) for v in omega_range)
        and 0 < float(omega_range[0]) < float(omega_range[1])
    )
    if ok:
        return []
    return [f"{field}: expected [lo, hi] in rad/s with 0 < lo < hi, found {show(omega_range)}"]


def components_problems(components: Any, *, max_states: int, where: str) -> list[str]:
    most = max_states // 2
    if is_integer(components) and 1 <= components <= most:
        return []
    return [
        f"{where}.components: expected an integer from 1 to {most} (the exosystem holds at most "
        f"max_states = {max_states} states, 2 per component), found {components!r}"
    ]


def bins_and_seed_problems(bins: Any, seed: Any, *, where: str) -> list[str]:
    """Problems of a discretisation's ``bins`` kind and phase ``seed``."""
    problems = []
    if bins not in BIN_KINDS:
        problems.append(f"{where}.bins: expected one of {', '.join(BIN_KINDS)}, found {bins!r}")
    if not (is_integer(seed) and seed >= 0):
        problems.append(f"{where}.seed: expected an integer >= 0, found {seed!r}")
    return problems


def show(value: Any) -> str:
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
    problems = sea_state_problems(hs, tp, None, where=where)
    if problems:
        raise InputError(problems)
    return _pierson_moskowitz(np.asarray(omega, dtype=float), float(hs), float(tp))


def _pierson_moskowitz(omega: np.ndarray, hs: float, tp: float) -> np.ndarray:
    omega_0 = 2.0 * np.pi / tp
    positive = omega > 0
    safe = np.where(positive, omega, 1.0)  # avoids 0**-5 warnings; masked out below
    s = 5.0 / 16.0 * hs**2 * omega_0**4 * safe**-5 * np.exp(-1.25 * (omega_0 / safe) ** 4)
    return np.where(positive, s, 0.0)


def jonswap_spectrum(omega: Any, *, hs: float, tp: float, gamma: float = DEFAULT_GAMMA, where: str = "spectrum") -> np.ndarray:
    r"""JONSWAP spectrum, the Pierson-Moskowitz spectrum with a peak enhancement.

    .. math::

        S(\omega) = (1 - 0.287 \ln\gamma)\, S_{PM}(\omega)\, \gamma^{r}, \qquad
        r = \exp\!\left(-\frac{(\omega - \omega_0)^2}{2 \sigma^2 \omega_0^2}\right),

    with :math:`\sigma = 0.07` for :math:`\omega \le \omega_0` and 0.09 above. The factor
    (1 - 0.287 ln gamma) keeps the zeroth moment near :math:`H_s^2 / 16` only approximately:
    within 1 % for 1 <= gamma <= 7 and 3.6 % at gamma = 10 (checked in tests/test_waves.py).

    Parameters and result as :func:`pierson_moskowitz_spectrum`, and ``gamma``, the peak
    enhancement factor in [1, 10] (gamma = 1 is Pierson-Moskowitz).
    """
    problems = sea_state_problems(hs, tp, gamma, where=where)
    if problems:
        raise InputError(problems)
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


def _quadrature(a: np.ndarray, b: np.ndarray, panels: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the composite Gauss-Legendre rule on each bin [a_i, b_i]: (bins, panels, 16)."""
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b = np.atleast_1d(np.asarray(b, dtype=float))
    split = np.linspace(0.0, 1.0, panels + 1)
    left = a[:, None] + (b - a)[:, None] * split[None, :-1]
    half = ((b - a) / (2 * panels))[:, None, None]
    nodes = left[:, :, None] + half * (1.0 + _GL_NODES[None, None, :])
    return nodes, _GL_WEIGHTS * half


def _integrate(
    spectrum: Callable[[np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray, *, moment: int = 0, panels: int = 64
) -> np.ndarray:
    r"""Spectral moments :math:`\int_a^b \omega^n S(\omega)\, d\omega` for arrays of bins."""
    nodes, weights = _quadrature(a, b, panels)
    values = spectrum(nodes) * nodes**moment
    return np.sum(values * weights, axis=(1, 2))


def _moments(
    spectrum: Callable[[np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray, *, panels: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """m0 and m1 of every bin from one evaluation of S (the same sums as two calls of :func:`_integrate`)."""
    nodes, weights = _quadrature(a, b, panels)
    values = spectrum(nodes)
    return np.sum(values * weights, axis=(1, 2)), np.sum(values * nodes * weights, axis=(1, 2))


def _equal_energy_edges(spectrum: Callable[[np.ndarray], np.ndarray], nodes: np.ndarray, cumulative: np.ndarray, l: int) -> np.ndarray:
    r"""The inner edges x_i, i = 1 .. l - 1, where the cumulative integral of S reaches i / l of its total.

    Each edge lies in the cell [c_i, c_i+1] of the cumulative table whose values bracket its target
    T_i, and solves :math:`g_i(x) = C(c_i) + \int_{c_i}^{x} S\, d\omega - T_i = 0`, with the
    integral on [c_i, x] by the 16-point Gauss-Legendre rule. All edges are found at once by
    Newton's method, g_i' = S, kept inside each edge's bracket (a step that leaves it, or a zero
    S, falls back to bisection): g_i increases, so the root in its cell is unique, and the same
    tolerance as a bracketing solver's is reached in a handful of vectorised passes instead of
    one scalar root search per edge.
    """
    total = cumulative[-1]
    targets = total * np.arange(1, l) / l
    cells = np.clip(np.searchsorted(cumulative, targets, side="right") - 1, 0, _CUMULATIVE_CELLS - 1)
    start, rest = nodes[cells], targets - cumulative[cells]
    below, above = start.copy(), nodes[cells + 1].copy()
    # Start from the linear interpolation of the table inside the cell.
    gained = cumulative[cells + 1] - cumulative[cells]
    x = start + (above - below) * np.divide(rest, gained, out=np.full_like(rest, 0.5), where=gained > 0)
    for _ in range(_MAX_NEWTON_STEPS):
        excess = _integrate(spectrum, start, x, panels=1) - rest
        below = np.where(excess <= 0.0, x, below)
        above = np.where(excess >= 0.0, x, above)
        slope = spectrum(x)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = x - excess / slope
        inside = (slope > 0.0) & (newton >= below) & (newton <= above)
        following = np.where(inside, newton, 0.5 * (below + above))
        done = np.abs(following - x) <= _EDGE_XTOL + _EDGE_RTOL * np.abs(x)
        x = np.where(excess == 0.0, x, following)
        if np.all(done | (excess == 0.0)):
            break
    return x


def discretise_spectrum(
    spectrum: Callable[[np.ndarray], np.ndarray],
    *,
    omega_range: Sequence[float],
    components: int,
    bins: str = DEFAULT_BINS,
    seed: int = DEFAULT_SEED,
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
        because with few components it is the one that gives back H_s (equal-width bins need many).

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
    InputError
        For a bad range, count, bin kind or seed (all listed), or a spectrum with no energy in
        the range.
    """
    problems = omega_range_problems(omega_range, where=where)
    if not (is_integer(components) and components >= 1):
        problems.append(f"{where}.components: expected an integer >= 1, found {components!r}")
    problems += bins_and_seed_problems(bins, seed, where=where)
    if problems:
        raise InputError(problems)

    lo, hi = float(omega_range[0]), float(omega_range[1])
    l = int(components)
    # Cumulative integral on a fine grid of cells; each bin edge is then found inside its cell.
    nodes = np.linspace(lo, hi, _CUMULATIVE_CELLS + 1)
    cumulative = np.concatenate(([0.0], np.cumsum(_integrate(spectrum, nodes[:-1], nodes[1:], panels=1))))
    total = float(cumulative[-1])
    if not total > 0:
        raise InputError(
            f"{where}.omega: the spectrum has no energy in [{lo:g}, {hi:g}] rad/s; widen the range towards the peak frequency 2 pi / Tp"
        )

    if bins == "equal_width":
        edges = np.linspace(lo, hi, l + 1)
        omega = 0.5 * (edges[:-1] + edges[1:])
        d_omega = np.diff(edges)
        amplitude = np.sqrt(2.0 * spectrum(omega) * d_omega)
    else:
        edges = np.concatenate(([lo], _equal_energy_edges(spectrum, nodes, cumulative, l), [hi]))
        # 64 panels per bin up to 16 bins, fewer for narrower bins: about 16 000 nodes in all.
        m0, m1 = _moments(spectrum, edges[:-1], edges[1:], panels=max(4, 1024 // l))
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
