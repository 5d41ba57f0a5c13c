"""Tables of metrics for people and programs: several runs side by side, as text, CSV, JSON or Markdown."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Literal

import numpy as np
import pandas as pd

from cosim.post.metrics import HEADLINE_METRICS, SIGNAL_METRICS, headline_metrics, signal_metrics
from cosim.sim.result_files import Result

__all__ = ["format_table", "headline_table", "markdown_table", "metrics_table"]


def metrics_table(
    results: Iterable[Result],
    signals: Sequence[str] | str | None = None,
    *,
    t_from: float | None = None,
    t_to: float | None = None,
    band: float | Mapping[str, float] | None = None,
) -> pd.DataFrame:
    """:func:`signal_metrics` of several results, one row per file and signal.

    Returns
    -------
    pandas.DataFrame
        Columns ``name, path, signal, unit`` and :data:`SIGNAL_METRICS`, with a plain range index.
    """
    frames = []
    for result in results:
        table = signal_metrics(result, signals, t_from=t_from, t_to=t_to, band=band).reset_index()
        table.insert(0, "path", str(result.path))
        table.insert(0, "name", result.name)
        frames.append(table)
    if not frames:
        return pd.DataFrame(columns=["name", "path", "signal", "unit", *SIGNAL_METRICS])
    return pd.concat(frames, ignore_index=True)


def headline_table(results: Iterable[Result], **kwargs: Any) -> pd.DataFrame:
    """:func:`headline_metrics` of several results, one row per file.

    Returns
    -------
    pandas.DataFrame
        Columns ``name, path, status`` and the keys of :data:`HEADLINE_METRICS`; keyword
        arguments go to :func:`headline_metrics`.
    """
    rows = [
        {
            "name": r.name,
            "path": str(r.path),
            "status": r.metadata.get("status", ""),
            **headline_metrics(r, **kwargs),
        }
        for r in results
    ]
    return pd.DataFrame(rows, columns=["name", "path", "status", *HEADLINE_METRICS])


def _cell(value: Any, float_format: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, (float, np.floating)):
        return float_format % value
    return str(value)


def markdown_table(df: pd.DataFrame, *, float_format: str = "%.6g") -> str:
    """A GitHub-flavoured Markdown pipe table of ``df`` (index not included; nan as empty cell).

    Numeric columns are right-aligned. ``|`` in a cell is escaped and line breaks become spaces,
    so that every row stays one table row.
    """

    def esc(text: str) -> str:
        return text.replace("\\", "\\\\").replace("|", "\\|").replace("\r", " ").replace("\n", " ")

    header = [esc(str(c)) for c in df.columns]
    align = ["---:" if pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]) else "---" for c in df.columns]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    for row in df.itertuples(index=False, name=None):
        lines.append("| " + " | ".join(esc(_cell(v, float_format)) for v in row) + " |")
    return "\n".join(lines) + "\n"


def _json_value(value: Any) -> Any:
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


def format_table(df: pd.DataFrame, fmt: Literal["table", "csv", "json", "markdown"] = "table", *, float_format: str = "%.6g") -> str:
    """Render a metrics table as text.

    Parameters
    ----------
    df
        A table from :func:`metrics_table`, :func:`headline_table` or :func:`signal_metrics`
        (a named index becomes a column).
    fmt
        ``"table"``: aligned plain text for a terminal, floats with ``float_format``.
        ``"csv"``: CSV with full float precision (round-trips). ``"json"``: a list of row
        objects, non-finite numbers as null (JSON has no nan). ``"markdown"``: a pipe table.
    float_format
        printf format of floats in ``"table"`` and ``"markdown"``.
    """
    if any(n is not None for n in df.index.names):
        df = df.reset_index()
    if fmt == "table":
        return df.to_string(index=False, float_format=lambda v: float_format % v) + "\n"
    if fmt == "csv":
        return df.to_csv(index=False, lineterminator="\n")
    if fmt == "json":
        records = [{str(k): _json_value(v) for k, v in zip(df.columns, row)} for row in df.itertuples(index=False, name=None)]
        return json.dumps(records, indent=2) + "\n"
    if fmt == "markdown":
        return markdown_table(df, float_format=float_format)
    raise ValueError(f"format_table: fmt must be 'table', 'csv', 'json' or 'markdown', got {fmt!r}")
