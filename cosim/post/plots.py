"""Figures from result files: time histories and batch metric sweeps.

Figures are built on :class:`matplotlib.figure.Figure` with an explicit Agg canvas rather than
through ``pyplot``: no GUI backend is touched, nothing is shown, and no figure lingers in
pyplot's registry when a batch makes hundreds of them. Output format follows the file suffix.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cosim.errors import ResultError
from cosim.post.metrics import HELD_SIGNALS
from cosim.sim.result_files import Result

__all__ = [
    "DEFAULT_PLOT_SIGNALS",
    "IMAGE_SUFFIXES",
    "plot_metric_sweeps",
    "plot_results",
    "save_figure",
    "sweep_figure",
]

#: Panels drawn when none are named: the paper's x1..x4 and u, those present in every result.
DEFAULT_PLOT_SIGNALS: tuple[str, ...] = ("w", "q", "theta", "z", "delta_s")
#: File suffixes :func:`save_figure` writes.
IMAGE_SUFFIXES: frozenset[str] = frozenset({".png", ".svg", ".pdf"})
#: Legends with more entries than this are left out: they would cover the curves.
MAX_LEGEND_ENTRIES = 12


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | PathLike[str], *, dpi: int = 150) -> Path:
    """Write ``fig`` to ``path`` in the format of its suffix (.png, .svg or .pdf).

    Raises
    ------
    ResultError
        If the suffix is not one of :data:`IMAGE_SUFFIXES`.
    """
    path = Path(path)
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise ResultError(f"{path}: unsupported image type '{path.suffix}'; expected one of {', '.join(sorted(IMAGE_SUFFIXES))}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def _labels(results: Sequence[Result]) -> list[str]:
    names = [r.name for r in results]
    if len(set(names)) == len(names):
        return names
    # Same run name in two files (e.g. two batches): only the paths tell the curves apart.
    return [str(r.path) for r in results]


def _ylabel(signal: str, results: Sequence[Result]) -> str:
    units = list(dict.fromkeys(r.unit(signal) for r in results if r.unit(signal)))
    return f"{signal} [{' | '.join(units)}]" if units else signal


def plot_results(
    results: Result | Iterable[Result],
    *,
    signals: Sequence[str] | None = None,
    path: str | PathLike[str] | None = None,
    title: str | None = None,
) -> Figure:
    """Time histories of one or more runs, one panel per signal on a shared time axis.

    Drawn like the comparison figures of a control paper (x1..x4 and u, LQR against ODRC): one
    line per result, labelled with its run name, the legend on the top panel, and the y label
    carrying the unit (metadata ``units``, else the contract units). The fin is drawn as the
    staircase it is (zero-order hold).

    Parameters
    ----------
    results
        A result or several.
    signals
        Panels, top to bottom; default those of ``w, q, theta, z, delta_s`` present in every
        result.
    path
        If given, the figure is also written there (.png, .svg or .pdf by suffix).
    title
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One Axes per signal, each with one Line2D per result.

    Raises
    ------
    ResultError
        If there is nothing to plot or a named signal is missing from a result.
    """
    results = [results] if isinstance(results, Result) else list(results)
    if not results:
        raise ResultError("plot_results: no results to plot")
    if signals is None:
        signals = [s for s in DEFAULT_PLOT_SIGNALS if all(s in r.data.columns for r in results)]
        if not signals:
            raise ResultError("plot_results: none of " + ", ".join(DEFAULT_PLOT_SIGNALS) + " is in every result; name the signals to plot")
    else:
        signals = [signals] if isinstance(signals, str) else list(signals)
        for r in results:
            missing = [s for s in signals if s not in r.data.columns]
            if missing:
                raise ResultError(f"{r.path}: no column {', '.join(repr(s) for s in missing)} (found: {', '.join(r.signals)})")
    labels = _labels(results)
    fig = _new_figure(7.0, 1.0 + 1.7 * len(signals))
    axes = fig.subplots(len(signals), 1, sharex=True, squeeze=False)[:, 0]
    for ax, signal in zip(axes, signals):
        style = "steps-post" if signal in HELD_SIGNALS else "default"
        for result, label in zip(results, labels):
            ax.plot(result.time, result.column(signal), label=label, drawstyle=style, linewidth=1.2)
        ax.set_ylabel(_ylabel(signal, results))
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    if len(results) <= MAX_LEGEND_ENTRIES:
        axes[0].legend(loc="best", fontsize="small")
    if title:
        fig.suptitle(title)
    if path is not None:
        save_figure(fig, path)
    return fig


def _is_numeric(column: pd.Series) -> bool:
    if pd.api.types.is_bool_dtype(column):
        return False
    return bool(pd.to_numeric(column, errors="coerce").notna().all())


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "x"


def _require_columns(summary: pd.DataFrame, names: Iterable[str], what: str) -> None:
    missing = [n for n in names if n not in summary.columns]
    if missing:
        raise ResultError(
            f"batch summary has no {what} column {', '.join(repr(m) for m in missing)} (found: {', '.join(map(str, summary.columns))})"
        )


def sweep_figure(summary: pd.DataFrame, *, metric: str, parameter: str, parameters: Sequence[str] | None = None) -> Figure:
    """One metric against one swept parameter, one line per combination of the others.

    Only runs with ``status == "complete"`` (when there is a status column) and a finite metric
    value are drawn: an incomplete run's metric covers a shorter horizon and is not comparable.
    A numeric parameter is the x axis (logarithmic when positive and spanning a factor 100 or
    more); a categorical one (``controller.type``, a pole list, ...) becomes a categorical axis.
    The other parameters in ``parameters`` that take more than one value split the runs into
    lines, labelled ``key=value, ...``. Where several runs share a point (Monte Carlo seeds not
    in ``parameters``) the line shows their mean and the runs are drawn as dots.

    Returns
    -------
    matplotlib.figure.Figure
        One Axes; its lines are the groups, in sorted order of the other parameters' values.
    """
    parameters = [parameter] if parameters is None else list(parameters)
    _require_columns(summary, [metric], "metric")
    _require_columns(summary, {parameter, *parameters}, "parameter")
    others = [p for p in parameters if p != parameter and summary[p].nunique(dropna=False) > 1]

    data = summary
    if "status" in data.columns:
        data = data[data["status"] == "complete"]
    values = pd.to_numeric(data[metric], errors="coerce")
    data = data.assign(_y=values)[np.isfinite(values)]

    numeric = _is_numeric(summary[parameter])
    if numeric:
        data = data.assign(_x=pd.to_numeric(data[parameter]))
    else:
        # Categories in order of first appearance in the whole summary, so that every line and
        # every figure of the batch shares the same axis.
        categories = list(dict.fromkeys(summary[parameter].astype(str)))
        data = data.assign(_x=data[parameter].astype(str).map(categories.index))

    fig = _new_figure(6.0, 4.0)
    ax = fig.subplots()
    groups = data.groupby(others, sort=True, dropna=False) if others else [((), data)]
    n_lines = 0
    for key, group in groups:
        key = key if isinstance(key, tuple) else (key,)
        mean = group.groupby("_x")["_y"].mean().sort_index()
        label = ", ".join(f"{p}={v}" for p, v in zip(others, key)) or metric
        (line,) = ax.plot(mean.index, mean.to_numpy(), marker="o", label=label)
        if len(group) > len(mean):
            ax.plot(group["_x"], group["_y"], linestyle="none", marker=".", alpha=0.4, color=line.get_color())
        n_lines += 1
    if not numeric:
        ax.set_xticks(range(len(categories)), categories)
        ax.set_xlim(-0.5, len(categories) - 0.5)  # keep the end categories off the frame
    elif len(data) and (data["_x"] > 0).all() and data["_x"].max() >= 100 * data["_x"].min():
        ax.set_xscale("log")
    ax.set_xlabel(parameter)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric} vs {parameter}")
    ax.grid(True, alpha=0.3)
    if others and n_lines <= MAX_LEGEND_ENTRIES:
        ax.legend(fontsize="small")
    return fig


def plot_metric_sweeps(
    summary: pd.DataFrame, *, metrics: Sequence[str], parameters: Sequence[str], out_dir: str | PathLike[str]
) -> list[Path]:
    """Every metric against every swept parameter, one PNG each (see :func:`sweep_figure`).

    Parameters
    ----------
    summary
        A batch summary (``summary.csv`` as a DataFrame).
    metrics
        Metric columns to plot.
    parameters
        Swept parameter columns (dotted scenario keys); each becomes the x axis once, the others
        split the lines.
    out_dir
        Directory for the files, created if needed; files are named
        ``<metric>-vs-<parameter>.png``.

    Returns
    -------
    list of Path
        The files written, metric-major.
    """
    _require_columns(summary, metrics, "metric")
    _require_columns(summary, parameters, "parameter")
    out_dir = Path(out_dir)
    written = []
    for metric in metrics:
        for parameter in parameters:
            fig = sweep_figure(summary, metric=metric, parameter=parameter, parameters=parameters)
            written.append(save_figure(fig, out_dir / f"{_slug(metric)}-vs-{_slug(parameter)}.png"))
    return written
