"""Recording a run's rows: fixed-size blocks handed to a sink, and the divergence check of each row.

The loops (the Python master's and the compiled one) record into a block of rows and hand each
full block to a :class:`RowSink`: in memory for the Python API (:class:`MemoryRows`), or a file
streamed to disk (:mod:`cosim.sim.result_files`), so that memory stays bounded however long the
run and the rows recorded before a crash are already on disk.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

__all__ = ["BLOCK_ROWS", "MemoryRows", "RowSink", "SelectedColumns", "divergence"]

#: Rows per block: large enough that handing a block over costs nothing per step, small enough
#: that a block of a wide sea state (78 columns) is a few MB.
BLOCK_ROWS = 4096


class RowSink(Protocol):
    """Where recorded rows go, block by block, in order."""

    def write(self, rows: np.ndarray) -> None:
        """Take a block of rows (time first); the array is reused after the call returns."""


class MemoryRows:
    """Rows kept in memory, joined into one array at the end."""

    def __init__(self) -> None:
        self._blocks: list[np.ndarray] = []

    def write(self, rows: np.ndarray) -> None:
        self._blocks.append(rows.copy())

    def array(self, columns: int) -> np.ndarray:
        return np.concatenate(self._blocks) if self._blocks else np.empty((0, columns))


class SelectedColumns:
    """Hand on some columns of every block, in a given order, to each of several sinks.

    ``selections[i]`` are the column indices ``sinks[i]`` receives (a recorded row is
    ``[t, every output...]`` in the master's order; a result file wants its own order and maybe
    fewer columns).
    """

    def __init__(self, pairs: list[tuple[list[int], RowSink]]) -> None:
        self._pairs = [(np.array(selection, dtype=np.intp), sink) for selection, sink in pairs]

    def write(self, rows: np.ndarray) -> None:
        for selection, sink in self._pairs:
            sink.write(rows.take(selection, axis=1))


def divergence(row: np.ndarray, limit: float) -> int | None:
    """The first column (of the row, time being 0) that is not finite, else the first beyond ``limit``; None if neither."""
    values = row[1:]
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        return int(bad[0]) + 1
    if math.isfinite(limit):
        large = np.flatnonzero(np.abs(values) > limit)
        if large.size:
            return int(large[0]) + 1
    return None
