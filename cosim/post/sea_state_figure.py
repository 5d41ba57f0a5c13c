"""The figure of a sea state: its spectrum, the chosen components and a sample of the force.

``cosim waves SCENARIO.yaml -o waves.png`` draws it for a scenario's ``disturbance.spectrum``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cosim.contract import DISTURBANCES, MAX_EXOSYSTEM_STATES
from cosim.errors import InputError
from cosim.numbers import number_problem
from cosim.waves.exosystem import force_time_series
from cosim.waves.sea_state import exosystem_from_spectrum, parse_sea_state
from cosim.waves.spectra import significant_wave_height

__all__ = ["plot_waves"]


def plot_waves(
    spec: Mapping[str, Any],
    *,
    path: str | Path | None = None,
    depth: float | None = None,
    speed: float | None = None,
    heading: float | None = None,
    coefficients: Mapping[str, Any] | str | Path | None = None,
    duration: float | None = None,
    max_states: int = MAX_EXOSYSTEM_STATES,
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
        spec, depth=depth, speed=speed, heading=heading, coefficients=coefficients, max_states=max_states, where=where
    )
    sea = parse_sea_state(spec, max_states=max_states, where=where)
    hs, tp = sea.hs, sea.tp
    if duration is None:
        duration = 10.0 * tp
    problem = number_problem(duration, "duration", low=0.0)
    if problem:
        raise InputError(problem)

    density = sea.density()
    lo, hi = sea.omega
    comps = exo.components
    grid = np.linspace(0.5 * lo, max(1.2 * hi, 3.0 * 2.0 * np.pi / tp), 800)

    fig = Figure(figsize=(8.0, 9.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax_s, ax_l, ax_f = fig.subplots(3, 1)

    ax_s.plot(grid, density(grid), color="C0", label=f"{sea.type} Hs={hs:g} m, Tp={tp:g} s")
    ax_s.axvspan(lo, hi, color="C0", alpha=0.08, label="discretised range")
    ax_s.plot(comps.omega, density(comps.omega), "o", color="C3", label=f"{len(comps)} components ({sea.bins})")
    ax_s.vlines(comps.omega, 0.0, density(comps.omega), color="C3", linewidth=0.8)
    ax_s.set_xlabel("omega [rad/s]")
    ax_s.set_ylabel("S(omega) [m^2 s/rad]")
    ax_s.set_title(f"Spectrum; discretised Hs = {significant_wave_height(comps):.3f} m")
    ax_s.legend(fontsize="small")

    ax_l.stem(comps.omega, comps.amplitude)
    ax_l.set_xlabel("omega [rad/s]")
    ax_l.set_ylabel("L_j [m]")
    ax_l.set_title(f"Component amplitudes (seed {sea.seed})")

    t = np.linspace(0.0, float(duration), 2000)
    force = force_time_series(exo, t)
    for c, name in enumerate(DISTURBANCES):
        if np.any(force[:, c]):
            ax_f.plot(t, force[:, c], label=name)
    ax_f.set_xlabel("t [s]")
    ax_f.set_ylabel("F (state derivative units)")
    ax_f.set_title("Disturbance on the plant channels" + ("" if depth is None else f" at depth {depth:g} m"))
    ax_f.legend(fontsize="small")

    if path is not None:
        fig.savefig(path, dpi=100)
    return fig
