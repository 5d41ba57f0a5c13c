"""Reading a batch's ``summary.csv``, and the rule that tells its columns apart.

* Fixed columns, written for every run: :data:`SUMMARY_FIXED`.
* Swept parameters: every other column whose name contains a ``.``. Swept keys are dotted
  scenario keys (``controller.alpha``), and no metric name contains a dot, so the rule needs
  neither the column order nor the run metadata.
* Metrics: the remaining columns that are numeric.
* Replicates: the swept parameters that only repeat a cell with another draw of the sea or the
  Monte Carlo (a key ending in ``.seed``, ``monte_carlo.sample``): :func:`cell_statistics`
  gives each metric's mean, min and max over them, per cell of the other parameters (and case),
  since one run per cell misleads.

The batch runner writes the file (:mod:`cosim.batch.summary`); reports read it from here.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import pandas as pd

from cosim.errors import ResultError
from cosim.sim.result_files import read_csv

__all__ = [
    "CELL_METRICS",
    "SUMMARY_FIXED",
    "cell_statistics",
    "is_batch_summary",
    "metric_columns",
    "read_summary",
    "replicate_parameters",
    "swept_parameters",
]

#: Columns every summary row starts with, before the varied keys and the metrics.
SUMMARY_FIXED: tuple[str, ...] = ("run_id", "name", "status", "error", "wall_time_s", "csv")


def is_batch_summary(path: str | PathLike[str]) -> bool:
    """Whether a CSV file is a batch's summary (its header starts with the fixed columns)."""
    try:
        with open(path, encoding="utf-8", newline="") as handle:
            header = next(csv.reader(handle), [])
    except (OSError, UnicodeDecodeError):
        return False
    return tuple(c.strip() for c in header[: len(SUMMARY_FIXED)]) == SUMMARY_FIXED


def read_summary(batch_dir: str | PathLike[str]) -> pd.DataFrame:
    """Read ``<batch_dir>/summary.csv``.

    Raises
    ------
    ResultError
        If the file is missing, empty, unreadable or has no run rows.
    """
    path = Path(batch_dir) / "summary.csv"
    if not path.is_file():
        raise ResultError(f"{path}: batch summary not found")
    try:
        summary = read_csv(path)
    except pd.errors.EmptyDataError as exc:
        raise ResultError(f"{path}: empty file, expected a header and one row per run") from exc
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ResultError(f"{path}: not a readable CSV file ({exc})") from exc
    if summary.empty:
        raise ResultError(f"{path}: no runs, only a header")
    return summary


def swept_parameters(summary: pd.DataFrame) -> list[str]:
    """The swept-parameter columns of a summary: non-fixed columns with a ``.`` in the name."""
    return [c for c in summary.columns if c not in SUMMARY_FIXED and "." in str(c)]


def metric_columns(summary: pd.DataFrame, parameters: Sequence[str]) -> list[str]:
    """The metric columns of a summary: numeric columns that are neither fixed nor parameters."""
    return [
        c
        for c in summary.columns
        if c not in SUMMARY_FIXED
        and c not in parameters
        and pd.api.types.is_numeric_dtype(summary[c])
        and not pd.api.types.is_bool_dtype(summary[c])
    ]


#: The Monte Carlo's draw index column of a summary (cosim.batch.expansion writes it).
_SAMPLE = "monte_carlo.sample"
#: Metrics :func:`cell_statistics` gives by default (those the summary has).
CELL_METRICS: tuple[str, ...] = ("rms_z", "max_abs_z", "rms_theta", "rms_delta_s", "fraction_saturated_delta_s", "cost_average")


def replicate_parameters(parameters: Sequence[str]) -> list[str]:
    """The parameters that draw another sea or sample for the same cell: ``*.seed``, the Monte Carlo index."""
    return [p for p in parameters if str(p).endswith(".seed") or p == _SAMPLE]


def cell_statistics(summary: pd.DataFrame, *, metrics: Sequence[str] | None = None) -> pd.DataFrame | None:
    """Each metric's mean, min and max over the replicates of each cell; None without replicates.

    A cell is a value of ``case`` (when there are cases) and of every varied parameter that is
    not a replicate; only complete runs count, and ``runs`` says how many there were.
    """
    parameters = swept_parameters(summary)
    replicates = [p for p in replicate_parameters(parameters) if summary[p].nunique(dropna=False) > 1]
    if not replicates:
        return None
    keys = (["case"] if "case" in summary.columns else []) + [
        p for p in parameters if p not in replicates and summary[p].nunique(dropna=False) > 1
    ]
    shown = [m for m in (metrics or CELL_METRICS) if m in summary.columns]
    complete = summary[summary["status"] == "complete"] if "status" in summary.columns else summary
    rows = []
    for cell, group in complete.groupby(keys, sort=False, dropna=False) if keys else [((), complete)]:
        row = dict(zip(keys, cell if isinstance(cell, tuple) else (cell,)))
        row["runs"] = len(group)
        for metric in shown:
            values = pd.to_numeric(group[metric], errors="coerce")
            row.update({f"{metric}_mean": values.mean(), f"{metric}_min": values.min(), f"{metric}_max": values.max()})
        rows.append(row)
    return pd.DataFrame(rows)
