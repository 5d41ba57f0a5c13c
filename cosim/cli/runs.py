"""How ``cosim run`` tells of each run it made: a scenario's or an SSP system's, in its own process."""

from __future__ import annotations

import math
import signal
import sys
from typing import Any

from cosim.errors import EXIT_OK, EXIT_RUN_FAILED, Stopped
from cosim.post.manoeuvre import MANOEUVRE_SUMMARY

__all__ = ["SHOWN_METRICS", "report_run"]

#: The headline metrics ``cosim run`` prints after a complete run.
SHOWN_METRICS = ("iae_z", "rms_z", "max_abs_z", "max_abs_theta", "rms_delta_s", "cost_weighted", "cost_average")


def report_run(name: str, outcome: Any) -> int:
    """Print how the run ``name`` ended (:class:`cosim.sim.isolated.IsolatedOutcome`): where its
    files went and its headline metrics, or why it stopped and what was kept. Returns its exit
    status; a run that was interrupted stops the command (the runs after it do not run)."""
    if outcome.status == "complete" and outcome.files is not None:
        csv_file, json_file = outcome.files
        print(f"{name}: complete, {outcome.steps} steps in {outcome.wall_time_s:.3f} s")
        if outcome.reason:  # an FMU ended the simulation before the stop time
            print(f"  {outcome.reason}")
        print(f"  wrote {csv_file}\n  and   {json_file}")
        manoeuvre = not math.isnan(outcome.metrics.get("overshoot_z", math.nan))  # the command changed
        keys = MANOEUVRE_SUMMARY if manoeuvre else SHOWN_METRICS
        shown = [f"{k} {outcome.metrics[k]:.6g}" for k in keys if not math.isnan(outcome.metrics.get(k, math.nan))]
        if shown:
            print("  " + "  ".join(shown))
        return EXIT_OK
    after = f" after {outcome.steps} steps" if outcome.error is None else ""
    print(f"{name}: INCOMPLETE{after}: {outcome.reason}", file=sys.stderr)
    kept = f"wrote the rows so far to {outcome.files[0]}" if outcome.files else "no rows were written"
    print(f"  {kept}", file=sys.stderr)
    if outcome.interrupted:  # the rows are kept; the scenarios after this one do not run
        raise KeyboardInterrupt if outcome.stopped_by in (None, signal.SIGINT) else Stopped(outcome.stopped_by)
    return EXIT_RUN_FAILED
