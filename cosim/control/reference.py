"""Depth commands: a schedule of depths held or interpolated between times, optionally through a
second-order prefilter as autopilots use (``reference`` in a scenario, ``docs/scenarios.md``).

The schedule ``[[t_0, z_0], [t_1, z_1], ...]`` gives, at time t, ``z_ref`` and its slope: before
t_0 the operating point (0, no command), from t_i on ``z_i`` held (``step``) or ramped to
``z_{i+1}`` at t_{i+1} (``linear``), the last value held after the last time. A prefilter

.. math::

    \\ddot z_f = \\omega^2 (z_\\mathrm{sched} - z_f) - 2 \\zeta \\omega \\dot z_f

smooths the steps into what a vehicle can follow, sampled exactly with the schedule held over
each step. The reference the controllers are given is ``w_r = [z_ref, z_ref']``: the schedule's
value and slope, or the prefilter's state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from cosim.components import Stepping
from cosim.contract import REFERENCE
from cosim.control.blocks import block_failure
from cosim.errors import CosimError

__all__ = ["REFERENCE_OUTPUTS", "Prefilter", "ReferenceSchedule", "ScheduleBlock", "prefilter_matrix"]

#: The reference signals, as the loop and the result call them.
REFERENCE_OUTPUTS = (REFERENCE, f"{REFERENCE}_rate")


@dataclass(frozen=True)
class Prefilter:
    """The second-order prefilter's natural frequency [rad/s] and damping."""

    omega: float
    zeta: float = 1.0


@dataclass(frozen=True)
class ReferenceSchedule:
    """Breakpoints ``times`` (increasing) and ``depths`` [m], and how to go from one to the next."""

    times: tuple[float, ...]
    depths: tuple[float, ...]
    interpolation: Literal["step", "linear"] = "step"
    prefilter: Prefilter | None = None

    def slopes(self) -> np.ndarray:
        """The slope from each breakpoint to the next (0 after the last, and for ``step``)."""
        slopes = np.zeros(len(self.times))
        if self.interpolation == "linear":
            for i in range(len(self.times) - 1):
                slopes[i] = (self.depths[i + 1] - self.depths[i]) / (self.times[i + 1] - self.times[i])
        return slopes

    def at(self, t: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The schedule's value and slope at the times ``t`` (before the first breakpoint: 0, 0)."""
        t = np.asarray(t, dtype=float)
        times, depths, slopes = np.asarray(self.times), np.asarray(self.depths), self.slopes()
        index = np.searchsorted(times, t, side="right") - 1
        before = index < 0
        index = np.clip(index, 0, len(times) - 1)
        value = depths[index] + slopes[index] * (t - times[index])
        return np.where(before, 0.0, value), np.where(before, 0.0, slopes[index])


def prefilter_matrix(prefilter: Prefilter, *, h: float) -> np.ndarray:
    """``M`` of the sampled prefilter ``[z_f, z_f'][k+1] = M [z_f, z_f', z_sched][k]`` (exact, with
    the schedule held over the step): ``[Phi, Gamma]`` of ``expm(h [[A_f, B_f], [0, 0]])``."""
    from cosim.control import linalg

    w, zeta = float(prefilter.omega), float(prefilter.zeta)
    augmented = np.zeros((3, 3))
    augmented[0, 1] = 1.0
    augmented[1, :] = [-w * w, -2.0 * zeta * w, w * w]
    sampled = linalg.expm(augmented * h)
    return np.ascontiguousarray(sampled[:2, :])


class ScheduleBlock:
    """The schedule as a source block: outputs ``z_ref``, ``z_ref_rate`` at each point, no inputs.

    The value at t is ``z_i + s_i (t - t_i)`` for the breakpoint i at or before t, computed from t as
    the compiled loop computes it, so that both give the same bits. Its outputs at t_k are a
    function of t_k: a feedthrough block without inputs, evaluated at every point.
    """

    feedthrough = True

    def __init__(self, schedule: ReferenceSchedule, *, name: str = "reference") -> None:
        self.name = name
        self.input_names: tuple[str, ...] = ()
        self.output_names: tuple[str, ...] = REFERENCE_OUTPUTS
        self.times = np.ascontiguousarray(schedule.times, dtype=float)
        self.depths = np.ascontiguousarray(schedule.depths, dtype=float)
        self.slopes = np.ascontiguousarray(schedule.slopes(), dtype=float)

    def setup(self, start_time: float, stop_time: float | None) -> None:
        pass

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> Stepping:
        times, depths, slopes = self.times.tolist(), self.depths.tolist(), self.slopes.tolist()
        last = len(times) - 1
        at = [-1]  # the breakpoint at or before the time last read (times are read in order)

        def read(t: float) -> None:
            i = at[0]
            while i < last and t >= times[i + 1]:
                i += 1
            at[0] = i
            if i < 0:
                outputs[0] = outputs[1] = 0.0
            else:
                outputs[0] = depths[i] + slopes[i] * (t - times[i])
                outputs[1] = slopes[i]

        return Stepping(read, _no_step)

    def terminate(self) -> None:
        pass

    def native_unsupported(self) -> str | None:
        return None

    def native_part(self) -> Any:
        from cosim.native.engine import schedule_block

        return schedule_block(self.times, self.depths, self.slopes)

    def native_failure(self, call: str, status: int) -> CosimError:
        return block_failure(self.name, call, status)


def _no_step(time: float, step_size: float) -> None:
    """The schedule is a function of time: nothing to advance."""
