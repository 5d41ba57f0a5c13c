"""A batch's ``summary.csv``: one row per run with its varied keys, status and headline metrics."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import pandas as pd

from cosim.files import atomic_write
from cosim.post.batch_summary import SUMMARY_FIXED, cell_statistics
from cosim.post.metrics import HEADLINE_METRICS
from cosim.sim.result_files import result_paths

if TYPE_CHECKING:
    from pathlib import Path

    from cosim.batch.runs import Batch

__all__ = ["CELLS_FILE", "SUMMARY_FIXED", "summary_frame", "write_summary"]


def summary_frame(batch: Batch, records: Mapping[str, Any]) -> pd.DataFrame:
    """The summary table: one row per run, pending where no record exists yet.

    Columns: :data:`SUMMARY_FIXED`, ``case`` (if the batch has cases), the parameter columns,
    then every key of :data:`cosim.post.metrics.HEADLINE_METRICS`.
    """
    rows = []
    for run in batch.runs:
        record = records.get(run.run_id)
        status = record.status if record else "pending"
        if record is None or status == "failed":
            csv = ""
        else:
            csv = run.csv.name if status == "complete" else result_paths(run.csv, complete=False)[0].name
        row: dict[str, Any] = {
            "run_id": run.run_id,
            "name": run.name,
            "status": status,
            "error": (record.error or "") if record else "",
            "wall_time_s": record.wall_time_s if record else math.nan,
            "csv": csv,
        }
        if batch.has_cases:
            row["case"] = run.spec.case
        row.update(run.parameter_values())
        metrics = (record.metrics if record else None) or {}
        row.update({m: metrics.get(m, math.nan) for m in HEADLINE_METRICS})
        rows.append(row)
    columns = list(SUMMARY_FIXED) + (["case"] if batch.has_cases else []) + batch.parameters + list(HEADLINE_METRICS)
    return pd.DataFrame(rows, columns=columns)


#: Beside ``summary.csv``: each metric's mean, min and max over the seeds of each cell.
CELLS_FILE = "cells.csv"


def write_summary(batch: Batch, records: Mapping[str, Any]) -> Path:
    """Rewrite ``summary.csv`` atomically, and ``cells.csv`` when the batch repeats cells over
    seeds or Monte Carlo draws (:func:`cosim.post.batch_summary.cell_statistics`); return the
    summary's path."""
    frame = summary_frame(batch, records)
    atomic_write(batch.summary_path, frame.to_csv(index=False, lineterminator="\n"))
    cells = cell_statistics(frame)
    if cells is not None:
        atomic_write(batch.summary_path.with_name(CELLS_FILE), cells.to_csv(index=False, lineterminator="\n"))
    return batch.summary_path
