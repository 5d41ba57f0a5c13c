r"""Performance metrics of a run, computed from its result CSV alone.

Every integral runs over the samples of the actual ``time`` column inside a window
[t_from, t_to] (default: the whole file); window ends that fall between samples are not
interpolated, so the integrals cover [first sample in the window, last sample in the window].
Two integration rules are used, because the contract records two kinds of signal:

* States (``w, q, theta, z``) and every other signal are continuous in time and integrate with
  the trapezoidal rule, :func:`numpy.trapezoid`, error O(h^2).
* The fin angle ``delta_s`` is a zero-order-hold input: row k holds the value applied over
  [t_k, t_{k+1}) (``docs/results.md``). Its integrals are exact sums over the steps,
  :math:`\int u\,dt = \sum_k u_k (t_{k+1} - t_k)`; the trapezoidal rule would smear each jump
  across two steps. The list of such signals is :data:`HELD_SIGNALS`.

The states are deviations from the operating point, so a signal is its own error e(t): the
metrics measure distance from zero. A run with a depth command also records ``z_ref``; its
headline metrics then measure ``settling_time_z`` against the command, and the manoeuvre's
rise, overshoot and steady error (:mod:`cosim.post.manoeuvre`) are measured for every run.

Headline metrics (:func:`headline_metrics`, one flat row per run for a batch summary) are named
``<metric>_<signal>`` and listed with their meaning in :data:`HEADLINE_METRICS`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.contract import FIN, FIN_APPLIED, REFERENCE, STATES
from cosim.errors import ResultError
from cosim.numbers import real_scalar
from cosim.post.headline import HEADLINE_COLUMNS
from cosim.post.manoeuvre import MANOEUVRE_METRICS, manoeuvre_metrics
from cosim.sim.result_files import Result, metadata_path

if TYPE_CHECKING:
    import pandas as pd

    from cosim.post.headline import HeadlineSums

# numpy's trapezoid is scipy.integrate.trapezoid (the same formula, the same bits) without the
# third of a second scipy.integrate takes to import.
trapezoid = np.trapezoid

__all__ = [
    "DEFAULT_SIGNALS",
    "HEADLINE_METRICS",
    "HELD_SIGNALS",
    "SIGNAL_METRICS",
    "STATE_SIGNALS",
    "cost_metrics",
    "depth_command_metrics",
    "fin_metrics",
    "headline_metrics",
    "headline_sums",
    "signal_metrics",
]

#: The plant state x = [w, q, theta, z] in the order of the paper's eq. 8 (and of Q).
STATE_SIGNALS: tuple[str, ...] = STATES
#: The control input u = delta_s.
FIN_SIGNAL = FIN
#: Signals analysed when none are named (those of them that the file has).
DEFAULT_SIGNALS: tuple[str, ...] = (*STATE_SIGNALS, FIN_SIGNAL)
#: Signals recorded as zero-order-hold inputs, integrated exactly step by step.
HELD_SIGNALS: frozenset[str] = frozenset({FIN_SIGNAL})
#: Columns of :func:`signal_metrics`, after ``unit``.
SIGNAL_METRICS: tuple[str, ...] = (
    "iae",
    "ise",
    "itae",
    "rms",
    "max_abs",
    "final",
    "settling_time",
)
#: Relative tolerance of the saturation test |delta_s| >= fin_limit (1 - tol): a clipped value
#: may come back from the FMU one rounding below the limit.
SATURATION_TOLERANCE = 1e-9
#: Fraction of the largest deviation that defines the default settling band.
DEFAULT_BAND_FRACTION = 0.02

#: Every key of :func:`headline_metrics`, in order, with its meaning.
HEADLINE_METRICS: dict[str, str] = {
    **{
        f"{m}_{s}": d.format(s=s)
        for s in ("z", "theta")
        for m, d in (
            ("iae", "integral of |{s}| dt"),
            ("ise", "integral of {s}^2 dt"),
            ("itae", "integral of (t - t_from) |{s}| dt"),
            ("rms", "sqrt(ise_{s} / duration)"),
            ("max_abs", "max |{s}|"),
            ("final", "{s} at the last sample"),
            ("settling_time", "time after t_from of the last exit from the 2 % band around final_{s}"),
        )
    },
    "settling_time_z": "time after t_from of the last exit from the 2 % band around final_z; with a depth command, time "
    "after the command's start of the last exit of |z - z_ref| from 2 % of the commanded change",
    **MANOEUVRE_METRICS,
    **{f"{m}_{s}": d.format(s=s) for s in ("w", "q") for m, d in (("rms", "root mean square of {s}"), ("max_abs", "max |{s}|"))},
    "rms_delta_s": "root mean square fin angle (zero-order hold) [rad]",
    "max_abs_delta_s": "max |delta_s| [rad]",
    "rms_delta_s_rate": "root mean square fin rate, step differences / step [rad/s]",
    "max_abs_delta_s_rate": "max |delta_s_{k+1} - delta_s_k| / (t_{k+1} - t_k) [rad/s]",
    "total_variation_delta_s": "sum |delta_s_{k+1} - delta_s_k| [rad]",
    "fraction_saturated_delta_s": "fraction of time with |delta_s| at fin_limit or the plant's delta_s_applied short of it (0 if neither, nan if unknown)",
    "cost_weighted": "J = 1/2 int e^{2 alpha (t - t_0)} (x'Qx + u'Ru) dt (paper eq. 9)",
    "cost_average": "1/T int (x'Qx + u'Ru) dt",
    "cost_average_state": "1/T int x'Qx dt",
    "cost_average_input": "1/T int u'Ru dt",
}


# --------------------------------------------------------------------------------------------
# Window and integration rules


def _window(result: Result, t_from: float | None, t_to: float | None) -> slice:
    """The rows of ``result`` with t_from <= t <= t_to, as a slice; at least two."""
    t = result.time
    lo = t[0] if t_from is None else float(t_from)
    hi = t[-1] if t_to is None else float(t_to)
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        raise ResultError(f"{result.path}: window t_from = {lo:g} to t_to = {hi:g} is empty; expected finite t_from < t_to")
    # A window end typed as 10.0 must catch the sample t0 + k h that rounds to 10.000000000000002.
    tol = 1e-9 * float(np.median(np.diff(t)))
    i0 = int(np.searchsorted(t, lo - tol, side="left"))
    i1 = int(np.searchsorted(t, hi + tol, side="right"))
    if i1 - i0 < 2:
        raise ResultError(
            f"{result.path}: window [{lo:g}, {hi:g}] holds {i1 - i0} sample(s), at least 2 are "
            f"needed (the file covers [{t[0]:g}, {t[-1]:g}])"
        )
    return slice(i0, i1)


def _integral(t: np.ndarray, y: np.ndarray, *, held: bool) -> float:
    r"""The integral of y over [t_0, t_N]: trapezoid, or exact for a zero-order hold.

    For a held signal :math:`\int y\,dt = \sum_{k<N} y_k (t_{k+1} - t_k)`; the last sample is
    applied after t_N and does not count.
    """
    if held:
        return float(np.dot(y[:-1], np.diff(t)))
    return float(trapezoid(y, t))


def _time_weighted_integral(t: np.ndarray, y: np.ndarray, *, held: bool) -> float:
    r""":math:`\int (t - t_0)\, y\,dt`; for a held y the weight is integrated exactly per step."""
    s = t - t[0]
    if held:
        return float(np.dot(y[:-1], 0.5 * (s[1:] ** 2 - s[:-1] ** 2)))
    return float(trapezoid(s * y, s))


def _settling_time(t: np.ndarray, y: np.ndarray, band: float | None, *, held: bool) -> float:
    """Time after t[0] of the last exit of |y - y_final| from the band (0 if never outside)."""
    dev = np.abs(y - y[-1])
    limit = DEFAULT_BAND_FRACTION * float(dev.max()) if band is None else float(band)
    outside = np.flatnonzero(dev > limit)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])  # < N because dev[N] = 0 <= limit
    if held:
        # A held value enters the band with the jump at t_{k+1}, not gradually.
        return float(t[k + 1] - t[0])
    # The band is crossed between samples k (outside) and k + 1 (inside); linear interpolation
    # of the deviation locates it to O(h^2) instead of one whole sample.
    frac = (dev[k] - limit) / (dev[k] - dev[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]) - t[0])


def _one_signal(t: np.ndarray, y: np.ndarray, *, held: bool, band: float | None) -> dict[str, float]:
    duration = float(t[-1] - t[0])
    a = np.abs(y)
    ise = _integral(t, y * y, held=held)
    return {
        "iae": _integral(t, a, held=held),
        "ise": ise,
        "itae": _time_weighted_integral(t, a, held=held),
        "rms": math.sqrt(ise / duration),
        "max_abs": float(a.max()),
        "final": float(y[-1]),
        "settling_time": _settling_time(t, y, band, held=held),
    }


def _select_signals(result: Result, signals: Sequence[str] | str | None) -> list[str]:
    if signals is None:
        chosen = [s for s in DEFAULT_SIGNALS if s in result.signals]
        return chosen or result.signals
    chosen = [signals] if isinstance(signals, str) else list(signals)
    missing = [s for s in chosen if not result.has(s)]
    if missing:
        raise ResultError(f"{result.path}: no column {', '.join(repr(s) for s in missing)} (found: {', '.join(result.signals)})")
    return chosen


def _band_for(signal: str, band: float | Mapping[str, float] | None, result: Result) -> float | None:
    value = band.get(signal) if isinstance(band, Mapping) else band
    if value is not None and not (math.isfinite(float(value)) and float(value) >= 0.0):
        raise ResultError(f"{result.path}: settling band for '{signal}' must be >= 0, got {value}")
    return None if value is None else float(value)


# --------------------------------------------------------------------------------------------
# Public metrics


def signal_metrics(
    result: Result,
    signals: Sequence[str] | str | None = None,
    *,
    t_from: float | None = None,
    t_to: float | None = None,
    band: float | Mapping[str, float] | None = None,
) -> pd.DataFrame:
    r"""Error integrals and shape figures of recorded signals over a window.

    With e(t) the signal, T = t_to - t_from and s = t - t_from:

    .. math::

        \mathrm{IAE} = \int |e|\,dt,\quad \mathrm{ISE} = \int e^2\,dt,\quad
        \mathrm{ITAE} = \int s\,|e|\,dt,\quad \mathrm{RMS} = \sqrt{\mathrm{ISE}/T}

    ``max_abs`` = max |e|, ``final`` = e at the last sample, ``settling_time`` = s at the last
    time |e - final| is outside the band (linearly interpolated between samples; for a held
    signal the step at which it enters the band), 0 if it never is. The band defaults to 2 % of
    max |e - final|; a persistent oscillation (a sinusoidal sea) never settles in this sense, and
    its settling time comes out near the end of the window.

    Parameters
    ----------
    result
        A loaded result.
    signals
        Column names; default: those of ``w, q, theta, z, delta_s`` that the file has (or every
        column if it has none of them).
    t_from, t_to
        Window [s]; default the whole file.
    band
        Absolute settling band in the signal's unit, one value for all signals or a mapping
        signal -> band (signals not in it get the 2 % default).

    Returns
    -------
    pandas.DataFrame
        Index ``signal``; columns ``unit`` and :data:`SIGNAL_METRICS`. ``attrs["window"]`` holds
        the (first, last) sample times used.
    """
    import pandas as pd

    names = _select_signals(result, signals)
    win = _window(result, t_from, t_to)
    rows = [{"signal": name, "unit": result.unit(name), **metrics} for name, metrics in _signal_rows(result, names, win, band).items()]
    table = pd.DataFrame(rows, columns=["signal", "unit", *SIGNAL_METRICS]).set_index("signal")
    t = result.time[win]
    table.attrs["window"] = (float(t[0]), float(t[-1]))
    return table


def _signal_rows(result: Result, names: Sequence[str], win: slice, band: float | Mapping[str, float] | None) -> dict[str, dict[str, float]]:
    """:data:`SIGNAL_METRICS` of each signal over the window, by name; z's settling time is
    measured against the depth command when the run has one that changes."""
    t = result.time[win]
    rows = {name: _one_signal(t, result.column(name)[win], held=name in HELD_SIGNALS, band=_band_for(name, band, result)) for name in names}
    if "z" in rows and result.has(REFERENCE):
        against_command = _manoeuvre(result, win, _band_for("z", band, result)).get("settling_time_z")
        if against_command is not None:
            rows["z"]["settling_time"] = against_command
    return rows


def depth_command_metrics(
    result: Result, *, t_from: float | None = None, t_to: float | None = None, band: float | None = None
) -> dict[str, float]:
    """How z follows the depth command ``z_ref`` (0 without one) over a window: the keys of
    :data:`~cosim.post.manoeuvre.MANOEUVRE_METRICS`, and ``settling_time_z`` against the command
    when it changes (:mod:`cosim.post.manoeuvre`). ``band``: the settling band [m]."""
    if not result.has("z"):
        raise ResultError(f"{result.path}: no column 'z' (found: {', '.join(result.signals)})")
    return _manoeuvre(result, _window(result, t_from, t_to), _band_for("z", band, result))


def _manoeuvre(result: Result, win: slice, band: float | None = None) -> dict[str, float]:
    """:func:`~cosim.post.manoeuvre.manoeuvre_metrics` of the window; ``settling_time_z`` only
    where there is a command to settle to."""
    command = result.column(REFERENCE)[win] if result.has(REFERENCE) else None
    theta = result.column("theta")[win] if result.has("theta") else None
    metrics = manoeuvre_metrics(result.time[win], result.column("z")[win], z_ref=command, theta=theta, band=band)
    if command is None or math.isnan(metrics["settling_time_z"]):
        del metrics["settling_time_z"]
    return metrics


def _fin_limit(result: Result, fin_limit: float | None) -> float | None:
    """The fin limit to test against: given, else metadata; nan when it is not known."""
    if fin_limit is None:
        if "fin_limit" not in result.metadata:
            return math.nan  # not recorded: saturation cannot be judged
        fin_limit = result.metadata["fin_limit"]
        if fin_limit is None:
            return None  # recorded as "no limit": the fin never saturates
    value = real_scalar(fin_limit, minimum=0.0)
    if value is None:
        raise ResultError(f"{result.path}: fin_limit must be a positive angle [rad], got {fin_limit!r}")
    return value


def _held_by_plant(result: Result, win: slice, u: np.ndarray) -> np.ndarray | None:
    """Per step k of the window, whether the plant applied less fin than commanded: its
    ``delta_s_applied`` at t_k+1 (what it applied over the step, as it reports it at the step's
    end) short of the command u_k in magnitude. None: the run did not record the applied fin."""
    if not result.has(FIN_APPLIED):
        return None
    applied = result.column(FIN_APPLIED)[win]
    return np.abs(applied[1:]) < np.abs(u[:-1]) * (1.0 - SATURATION_TOLERANCE)


def fin_metrics(
    result: Result, *, t_from: float | None = None, t_to: float | None = None, fin_limit: float | None = None, signal: str = FIN_SIGNAL
) -> dict[str, float]:
    r"""Effort and activity of the fin, treated as the zero-order-hold input it is.

    With u_k the fin angle applied over [t_k, t_{k+1}) and :math:`\Delta t_k = t_{k+1} - t_k`:

    .. math::

        \mathrm{rms\_angle} = \sqrt{\tfrac{1}{T}\sum_k u_k^2 \Delta t_k},\quad
        r_k = \frac{u_{k+1} - u_k}{\Delta t_k},\quad
        \mathrm{rms\_rate} = \sqrt{\tfrac{1}{T}\sum_k r_k^2 \Delta t_k},\quad
        \mathrm{TV} = \sum_k |u_{k+1} - u_k|

    The rate is the step difference divided by the step, i.e. the slew of a fin that moves to
    each new command over one step; ``np.gradient`` would average two jumps into one and hide
    chattering. ``fraction_saturated`` = (time with |u_k| >= fin_limit (1 - 1e-9)) / T, and when
    the run recorded the fin the plant applied (``delta_s_applied``), also the time the plant held
    it short of the command: |delta_s_applied at t_k+1| < |u_k| (1 - 1e-9).

    Parameters
    ----------
    result
        A loaded result with a fin column.
    t_from, t_to
        Window [s]; default the whole file.
    fin_limit
        Fin limit [rad]; default metadata ``fin_limit``. A metadata value of null means the plant
        has no limit (fraction 0); no ``fin_limit`` key at all gives nan (unknown).
    signal
        The fin column.

    Returns
    -------
    dict
        ``rms_angle, max_abs_angle, rms_rate, max_abs_rate, total_variation, fraction_saturated,
        fin_limit`` (the limit used, nan if none).
    """
    win = _window(result, t_from, t_to)
    t = result.time[win]
    u = result.column(signal)[win]
    dt = np.diff(t)
    duration = float(t[-1] - t[0])
    du = np.diff(u)
    rate = du / dt
    limit = _fin_limit(result, fin_limit)
    held = _held_by_plant(result, win, u) if signal == FIN_SIGNAL else None
    saturated = np.zeros(len(u) - 1, dtype=bool) if held is None else held
    if limit is not None and not math.isnan(limit):
        saturated = saturated | (np.abs(u[:-1]) >= limit * (1.0 - SATURATION_TOLERANCE))
    # An unknown limit and no applied fin: saturation cannot be judged.
    unknown = limit is not None and math.isnan(limit) and held is None
    fraction = math.nan if unknown else float(np.dot(saturated, dt) / duration)
    return {
        "rms_angle": math.sqrt(_integral(t, u * u, held=True) / duration),
        "max_abs_angle": float(np.abs(u).max()),
        "rms_rate": math.sqrt(float(np.dot(rate * rate, dt)) / duration),
        "max_abs_rate": float(np.abs(rate).max()),
        "total_variation": float(np.abs(du).sum()),
        "fraction_saturated": fraction,
        "fin_limit": math.nan if limit is None else limit,
    }


def _design_value(result: Result, key: str, given: Any) -> Any:
    if given is not None:
        return given
    design = result.metadata.get("design")
    if isinstance(design, Mapping) and design.get(key) is not None:
        return design[key]
    return None


def _missing_design(result: Result, key: str) -> ResultError:
    json_path = metadata_path(result.path)
    if not result.metadata:
        where = f"there is no metadata ({json_path} not found or empty)"
    elif not isinstance(result.metadata.get("design"), Mapping):
        where = f"{json_path} has no 'design'"
    else:
        where = f"{json_path} 'design' has no '{key}'"
    return ResultError(f"{result.path}: the quadratic cost needs {key}; pass {key}=..., since {where}")


def _matrix(result: Result, key: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    try:
        m = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ResultError(f"{result.path}: {key} matrix is not numeric: {value!r}") from exc
    if key == "R" and m.ndim == 0:
        m = m.reshape(1, 1)  # a single fin: R may be given as a scalar
    if m.shape != shape:
        raise ResultError(f"{result.path}: Incompatible dimensions of {key} matrix; expected {shape} but found {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ResultError(f"{result.path}: {key} matrix has non-finite entries")
    return m


def _state_and_input(result: Result, win: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = result.time[win]
    x = np.column_stack([result.column(s)[win] for s in STATE_SIGNALS])
    # An uncontrolled run may not record a fin: it applies none.
    u = result.column(FIN_SIGNAL)[win] if FIN_SIGNAL in result.signals else np.zeros_like(t)
    return t, x, u


def _quadratic_costs(result: Result, win: slice, Q: np.ndarray, R: np.ndarray, alpha: float | None) -> dict[str, float]:
    t, x, u = _state_and_input(result, win)
    xqx = np.einsum("ki,ij,kj->k", x, Q, x)
    uru = R[0, 0] * u * u
    duration = float(t[-1] - t[0])
    state = _integral(t, xqx, held=False)
    inputs = _integral(t, uru, held=True)
    out = {
        "cost_average": (state + inputs) / duration,
        "cost_average_state": state / duration,
        "cost_average_input": inputs / duration,
    }
    if alpha is not None:
        # The paper's t runs from the initial time of the run, whatever the window.
        s = t - result.time[0]
        dt = np.diff(t)
        with np.errstate(over="ignore"):  # a persistent sea makes J grow as e^{2 alpha T}
            weight = np.exp(2.0 * alpha * s)
            w_state = 0.5 * float(trapezoid(weight * xqx, t))
            # u is constant over each step, so its weight integrates exactly:
            # int_{t_k}^{t_k+1} e^{2 alpha s} ds = e^{2 alpha s_k} expm1(2 alpha dt_k) / (2 alpha).
            step_weight = dt if alpha == 0.0 else weight[:-1] * np.expm1(2.0 * alpha * dt) / (2.0 * alpha)
            w_input = 0.5 * float(np.dot(uru[:-1], step_weight))
        out.update(
            cost_weighted=w_state + w_input,
            cost_weighted_state=w_state,
            cost_weighted_input=w_input,
        )
    return out


def cost_metrics(
    result: Result, *, Q: Any = None, R: Any = None, alpha: float | None = None, t_from: float | None = None, t_to: float | None = None
) -> dict[str, float]:
    r"""The paper's discounted quadratic cost and the undiscounted average cost.

    With x = [w, q, theta, z], u = delta_s and t_0 the first time in the file (the paper's
    initial time):

    .. math::

        J = \frac{1}{2}\int_{t_\mathrm{from}}^{t_\mathrm{to}} e^{2\alpha (t - t_0)}
            \left(x^T Q x + u^T R u\right) dt \qquad\text{(paper eq. 9)}

        \bar J = \frac{1}{T}\int_{t_\mathrm{from}}^{t_\mathrm{to}}
            \left(x^T Q x + u^T R u\right) dt

    The state term is integrated with the trapezoidal rule, the input term exactly for the
    zero-order-hold fin (including the exponential weight over each step). With alpha > 0 the
    ODRC minimises J, not the average cost; with alpha = 0, J = T/2 times the average.

    Parameters
    ----------
    result
        A loaded result with columns w, q, theta, z (delta_s absent means u = 0).
    Q, R, alpha
        Weights (4 x 4, 1 x 1 or scalar) and stability degree; each defaults to the value in
        metadata ``design``.
    t_from, t_to
        Window [s]; default the whole file.

    Returns
    -------
    dict
        ``cost_weighted, cost_weighted_state, cost_weighted_input, cost_average,
        cost_average_state, cost_average_input, alpha, duration``. J may overflow to inf for a
        long horizon under a persistent disturbance; that is what eq. 9 says.

    Raises
    ------
    ResultError
        If Q, R or alpha is neither given nor in the metadata, or has the wrong shape.
    """
    values = {}
    for key, given in (("Q", Q), ("R", R), ("alpha", alpha)):
        values[key] = _design_value(result, key, given)
        if values[key] is None:
            raise _missing_design(result, key)
    q_mat = _matrix(result, "Q", values["Q"], (4, 4))
    r_mat = _matrix(result, "R", values["R"], (1, 1))
    alpha_value = _alpha(result, values["alpha"])
    win = _window(result, t_from, t_to)
    out = _quadratic_costs(result, win, q_mat, r_mat, alpha_value)
    t = result.time[win]
    out.update(alpha=alpha_value, duration=float(t[-1] - t[0]))
    return out


def _alpha(result: Result, value: Any) -> float:
    alpha = real_scalar(value)
    if alpha is None:
        raise ResultError(f"{result.path}: alpha must be a finite number, got {value!r}")
    return alpha


def headline_sums(
    columns: Sequence[str],
    metadata: Mapping[str, Any],
    *,
    path: Path | None = None,
    Q: Any = None,
    R: Any = None,
    alpha: float | None = None,
    fin_limit: float | None = None,
    start: float | None = None,
) -> HeadlineSums:
    """The sink that makes :func:`headline_metrics` of rows given block by block (a run's, as it
    goes: :class:`cosim.post.headline.HeadlineSums`).

    Parameters
    ----------
    columns
        The blocks' columns, ``time`` first.
    metadata
        Where Q, R, alpha and the fin limit come from when not given (``design`` and ``fin_limit``,
        as in a result's metadata); ``path`` is the file the messages name.
    Q, R, alpha, fin_limit
        As for :func:`cost_metrics` and :func:`fin_metrics`.
    start
        The run's initial time (the discounted cost's t_0); default the first row's time.
    """
    from cosim.post.headline import HeadlineSums

    source = Result(None, dict(metadata), path)  # what the checks read: the metadata, the path they name
    has = set(columns)
    q_value, r_value = _design_value(source, "Q", Q), _design_value(source, "R", R)
    weights: dict[str, Any] = {}
    if q_value is not None and r_value is not None and all(s in has for s in STATE_SIGNALS):
        alpha_value = _design_value(source, "alpha", alpha)
        weights = {
            "Q": _matrix(source, "Q", q_value, (4, 4)),
            "R": _matrix(source, "R", r_value, (1, 1)),
            "alpha": None if alpha_value is None else _alpha(source, alpha_value),
        }
    limit = _fin_limit(source, fin_limit) if FIN_SIGNAL in has else math.nan
    return HeadlineSums(columns, fin_limit=limit, start=start, **weights)


def headline_metrics(
    result: Result,
    *,
    t_from: float | None = None,
    t_to: float | None = None,
    Q: Any = None,
    R: Any = None,
    alpha: float | None = None,
    fin_limit: float | None = None,
) -> dict[str, float]:
    """The flat set of metrics for one row of a batch summary.

    Always returns every key of :data:`HEADLINE_METRICS`, in that order, so that all rows of a
    summary have the same columns: a metric whose inputs the run lacks (no fin column, no
    design for the cost) is nan rather than an error. ``cost_weighted`` needs Q, R and alpha,
    the ``cost_average*`` keys only Q and R (given or from metadata ``design``). They are the
    metrics of :func:`signal_metrics`, :func:`fin_metrics` and :func:`cost_metrics`, taken by
    :func:`headline_sums` as a run takes them while it runs.

    Parameters
    ----------
    result
        A loaded result.
    t_from, t_to
        Window [s]; default the whole file.
    Q, R, alpha, fin_limit
        As for :func:`cost_metrics` and :func:`fin_metrics`.
    """
    win = _window(result, t_from, t_to)
    columns = ["time", *(s for s in HEADLINE_COLUMNS[1:] if result.has(s))]
    start = float(result.time[0])  # the paper's t runs from the initial time of the run, whatever the window
    sums = headline_sums(columns, result.metadata, path=result.path, Q=Q, R=R, alpha=alpha, fin_limit=fin_limit, start=start)
    sums.write(np.column_stack([result.column(c)[win] for c in columns]))
    return sums.metrics()
