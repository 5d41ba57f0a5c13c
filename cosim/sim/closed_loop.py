"""The closed loop of a prepared scenario: plant FMU, wave exosystem FMU, observer, controller.

This is where the vehicle meets the generic master: the loop a
:class:`~cosim.sim.prepare.Prepared` scenario describes (:mod:`cosim.sim.loop`) becomes the master's
components and connections, :func:`run_prepared` runs them and names the recorded columns with
contract names, in memory; :func:`run_to_files` writes the result file as the rows come.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.scenario.model import Scenario
from cosim.sim.loop import ClosedLoop
from cosim.sim.master import Master, RunResult
from cosim.sim.metadata import design_metadata, run_metadata
from cosim.sim.prepare import Prepared, prepare
from cosim.sim.recording import MemoryRows, SelectedColumns
from cosim.sim.result_files import ResultWriter

__all__ = ["Outcome", "Prepared", "prepare", "run_prepared", "run_scenario", "run_to_files", "written_selection"]


@dataclass
class Outcome:
    """A finished run: its rows under the result's column names (``time`` first) and the metadata.

    A run written as it went (:func:`run_to_files`) keeps no rows in ``result``; ``headline`` are
    its headline metrics, summed as the rows came (none for fewer than two rows); ``files`` are
    the CSV and JSON it wrote.
    """

    result: RunResult
    metadata: dict[str, Any]
    files: tuple[Path, Path] | None = None
    headline: dict[str, float] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        """The columns of ``result.data``, ``time`` first."""
        return self.result.columns

    def to_frame(self) -> Any:
        """The rows as a pandas DataFrame under the result's column names."""
        return self.result.to_frame()


def _master(
    prepared: Prepared, progress: np.ndarray | None = None, block: Callable[[int, int], np.ndarray] | None = None
) -> tuple[Master, ClosedLoop]:
    scenario = prepared.scenario
    loop = prepared.loop
    master = Master(
        loop.components(),
        loop.connections,
        start=scenario.time.start,
        stop=scenario.time.stop,
        step=scenario.time.step,
        algorithm=scenario.master.algorithm,
        record_every=scenario.output.every,
        divergence_limit=scenario.master.divergence_limit,
        engine=scenario.master.engine,
        progress=progress,
        block=block,
    )
    return master, loop


def written_selection(prepared: Prepared) -> tuple[tuple[int, int], list[int]]:
    """The shape of the master's row block and where the result's columns are in a row, for a
    process that must write rows the run recorded but did not hand on (a crashed child's); no
    component is built."""
    loop = prepared.loop
    shape = loop.block_shape(steps=prepared.scenario.time.steps, every=prepared.scenario.output.every)
    return shape, loop.row_positions(prepared.written_columns)


def run_prepared(prepared: Prepared, *, timeout: float | None = None) -> Outcome:
    """Run a prepared scenario through the master, every written column kept in memory;
    ``timeout`` [s] limits the run itself, as in :func:`run_to_files`."""
    master, loop = _master(prepared)
    columns = prepared.written_columns
    memory = MemoryRows()
    began = wallclock.perf_counter()
    result = master.run(SelectedColumns([(loop.row_positions(columns), memory)]), timeout=timeout)
    elapsed = wallclock.perf_counter() - began
    result.columns, result.data = columns, memory.array(len(columns))
    return Outcome(result, run_metadata(prepared, result, elapsed))


def run_to_files(
    prepared: Prepared,
    *,
    csv: Path | None = None,
    annotate: Callable[[dict[str, Any], RunResult, dict[str, float]], None] | None = None,
    progress: np.ndarray | None = None,
    block: Callable[[int, int], np.ndarray] | None = None,
    timeout: float | None = None,
) -> Outcome:
    """Run a prepared scenario, writing its result CSV as the rows come (to ``csv``, default
    the scenario's ``output.csv``).

    Memory stays flat however long the run: the CSV is written block by block and the headline
    metrics are summed as the rows come (:func:`cosim.post.metrics.headline_sums`). A run that
    stops early still writes its rows, as the incomplete result; an exception leaves the result
    paths as they were. ``annotate(metadata, result, headline)`` may add to the metadata before
    the JSON is written (a batch adds its run's place in the batch and the headline metrics). ``progress``
    and ``block`` go to the :class:`~cosim.sim.master.Master` (a watching process's record).
    ``timeout`` [s] limits the run itself (set-up, steps, termination), not the writing of its
    files: past it the run stops between two steps and is written as incomplete.
    """
    from cosim.post.headline import HEADLINE_COLUMNS
    from cosim.post.metrics import headline_sums

    master, loop = _master(prepared, progress, block)
    columns = prepared.written_columns
    path = csv or prepared.scenario.output.csv
    summed = ["time", *(c for c in columns if c in HEADLINE_COLUMNS[1:])]
    # What the metadata will say of the design and the fin limit: the sums weigh by them.
    sums = headline_sums(summed, {"design": design_metadata(prepared), "fin_limit": prepared.scenario.controller.fin_limit}, path=path)
    with ResultWriter(path, columns) as writer:
        sink = SelectedColumns([(loop.row_positions(columns), writer), (loop.row_positions(summed), sums)])
        began = wallclock.perf_counter()
        result = master.run(sink, timeout=timeout)
        elapsed = wallclock.perf_counter() - began
        result.columns, result.data = columns, np.empty((0, len(columns)))
        metadata = run_metadata(prepared, result, elapsed, columns=columns)
        headline = sums.metrics() if sums.rows >= 2 else {}
        if annotate is not None:
            annotate(metadata, result, headline)
        files = writer.finish(metadata)
    return Outcome(result, metadata, files, headline)


def run_scenario(scenario: Scenario) -> Outcome:
    """Prepare and run one scenario."""
    return run_prepared(prepare(scenario))
