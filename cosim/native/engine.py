"""The compiled stepping loop (``engine.c``), driven from Python.

A component that the loop can run describes itself as a :class:`NativePart`: an FMU by its
instance and exported functions, a linear block by its matrix. :class:`NativeLoop` lays the parts
out as the C structures, keeps every array they point to alive, and runs the loop a buffer of
rows at a time (:meth:`NativeLoop.run`), so the caller can write each buffer out before the next.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.native import library
from cosim.native.codes import Kind, Phase, RunState

#: How :class:`Outcome` says each state.
_STATE_WORDS = {
    RunState.DONE: "done",
    RunState.BUFFER_FULL: "full",
    RunState.FAILED: "failed",
    RunState.DIVERGED: "diverged",
    RunState.PAUSED: "paused",
}

__all__ = ["NativeLoop", "NativePart", "Outcome", "depth_law_block", "output_block", "schedule_block", "state_block"]

#: Points the compiled loop runs before it hands control back (a few ms), so that Python sees a
#: signal (Ctrl-C, a time limit) soon even when few rows are recorded.
PAUSE_EVERY = 20_000


@dataclass
class NativePart:
    """One component as the compiled loop sees it.

    FMUs (:attr:`Kind.FMI2`, :attr:`Kind.FMI3`) give their instance, the addresses of their get/set
    of reals and doStep (and for FMI 2.0 fmi2GetBooleanStatus and fmi2GetRealStatus, asked whether
    an fmi2Discard ends the simulation), value references, scales (None: all 1) and operating
    points (None: 0). Blocks give their matrix: :attr:`Kind.OUTPUT_BLOCK` computes y = M u + offset
    (saturated at ``limit``) when read, :attr:`Kind.STATE_BLOCK` steps x = M [x; u],
    :attr:`Kind.SCHEDULE` reads its breakpoints ``[times; depths; slopes]`` at t. A
    :attr:`Kind.DEPTH_LAW` gives the addresses of its law and state (``depth_law.h``).
    """

    kind: Kind
    n_in: int
    n_out: int
    instance: int = 0
    get_values: int = 0
    set_values: int = 0
    do_step: int = 0
    get_boolean_status: int = 0
    get_real_status: int = 0
    in_vrs: np.ndarray | None = None
    out_vrs: np.ndarray | None = None
    in_scale: np.ndarray | None = None
    out_scale: np.ndarray | None = None
    matrix: np.ndarray | None = None
    limit: float = math.nan
    offset: np.ndarray | None = None
    in_operating_point: np.ndarray | None = None  # FMU value = scale * value + this (then in_scale is set)
    out_operating_point: np.ndarray | None = None  # value = (FMU value - this) * out_scale (then out_scale is set)
    law: int = 0  # depth law: the address of its CosimDepthLaw
    law_state: int = 0  # depth law: the address of its CosimDepthLawState
    keep: list[Any] = field(default_factory=list)  # objects the addresses belong to


class _Component(ctypes.Structure):
    _fields_ = [
        ("kind", ctypes.c_int32),
        ("n_in", ctypes.c_int32),
        ("n_out", ctypes.c_int32),
        ("out_offset", ctypes.c_int32),
        ("in_index", ctypes.c_void_p),
        ("in_buffer", ctypes.c_void_p),
        ("in_scale", ctypes.c_void_p),
        ("out_scale", ctypes.c_void_p),
        ("instance", ctypes.c_void_p),
        ("get_values", ctypes.c_void_p),
        ("set_values", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("in_vrs", ctypes.c_void_p),
        ("out_vrs", ctypes.c_void_p),
        ("matrix", ctypes.c_void_p),
        ("limit", ctypes.c_double),
        ("offset", ctypes.c_void_p),
        ("stacked", ctypes.c_void_p),
        ("get_boolean_status", ctypes.c_void_p),
        ("get_real_status", ctypes.c_void_p),
        ("in_operating_point", ctypes.c_void_p),
        ("out_operating_point", ctypes.c_void_p),
        ("law", ctypes.c_void_p),
        ("law_state", ctypes.c_void_p),
        ("n_breaks", ctypes.c_int32),
        ("cursor", ctypes.c_int32),
    ]


class _Plan(ctypes.Structure):
    _fields_ = [
        ("n_components", ctypes.c_int32),
        ("n_stateful", ctypes.c_int32),
        ("n_feedthrough", ctypes.c_int32),
        ("n_recorded", ctypes.c_int32),
        ("components", ctypes.POINTER(_Component)),
        ("stateful", ctypes.c_void_p),
        ("feedthrough", ctypes.c_void_p),
        ("vector", ctypes.c_void_p),
        ("start", ctypes.c_double),
        ("h", ctypes.c_double),
        ("n", ctypes.c_int64),
        ("every", ctypes.c_int64),
        ("pause_every", ctypes.c_int64),
        ("gauss_seidel", ctypes.c_int32),
        ("divergence_limit", ctypes.c_double),
        ("k", ctypes.c_int64),
        ("failed_component", ctypes.c_int32),
        ("failed_call", ctypes.c_int32),
        ("failed_status", ctypes.c_int32),
        ("diverged_column", ctypes.c_int32),
        ("ended_component", ctypes.c_int32),
        ("ended_time", ctypes.c_double),
        ("progress", ctypes.c_void_p),
    ]


@dataclass
class Outcome:
    """How one call of :meth:`NativeLoop.run` ended: ``done``, ``full`` (the buffer), ``paused``
    (call again), ``failed`` or ``diverged``. ``done`` with ``ended_component`` >= 0: that FMU
    ended the simulation at ``ended_time``, and ``last`` is the last point."""

    state: str
    rows: int
    k: int  # the point the loop stopped at (the failed step, the diverged row's point)
    last: int = 0  # the last point of the run: the steps, or fewer when an FMU ended it
    component: int = -1
    call: str = ""
    status: int = 0
    column: int = 0
    ended_component: int = -1
    ended_time: float = math.nan


def output_block(matrix: np.ndarray, limit: float | None = None, offset: np.ndarray | None = None) -> NativePart:
    """A feedthrough block y = M u + offset, saturated at ``|y| <= limit`` (None: neither)."""
    rows, cols = matrix.shape
    return NativePart(
        Kind.OUTPUT_BLOCK, n_in=cols, n_out=rows, matrix=matrix, limit=math.nan if limit is None else float(limit), offset=offset
    )


def state_block(matrix: np.ndarray, n_in: int) -> NativePart:
    """A state block x[k+1] = M [x[k]; u[k]] whose outputs are its state x."""
    return NativePart(Kind.STATE_BLOCK, n_in=n_in, n_out=matrix.shape[0], matrix=matrix)


def depth_law_block(law: int, state: int, n_in: int, keep: Sequence[Any]) -> NativePart:
    """The depth law (``depth_law.h``) at the addresses of its constants and state, over ``n_in``
    inputs; its outputs are ``[delta_s, delta_s_wanted]``; ``keep`` owns the addresses."""
    return NativePart(Kind.DEPTH_LAW, n_in=n_in, n_out=2, law=law, law_state=state, keep=list(keep))


def schedule_block(times: np.ndarray, depths: np.ndarray, slopes: np.ndarray) -> NativePart:
    """A depth schedule read at each point: outputs ``[z_ref, z_ref']``, no inputs."""
    breakpoints = np.ascontiguousarray(np.vstack([times, depths, slopes]), dtype=np.float64)
    return NativePart(Kind.SCHEDULE, n_in=0, n_out=2, matrix=breakpoints)


def _address(array: np.ndarray | None) -> int | None:
    return None if array is None else int(array.ctypes.data)


class NativeLoop:
    """The compiled loop over parts bound to one signal vector.

    Parameters
    ----------
    parts
        One per component, in the master's component order.
    out_offsets
        Where each component's outputs start in ``vector``.
    in_indices
        The ``vector`` positions each component's inputs are gathered from.
    stateful, feedthrough
        Component indices: stepped (Gauss-Seidel order) and evaluated (dependency order).
    vector
        The master's signal vector ``[t, outputs..., constants...]``.
    n_recorded
        Columns of a recorded row: time and every output.
    progress
        Four float64 the loop keeps up to date for a process that watches it: before every FMU
        call the point k, the component and the call (a :class:`~cosim.native.codes.Phase`); after
        every recorded row the rows this call has written into its buffer. None: not written.
    """

    def __init__(
        self,
        parts: Sequence[NativePart],
        *,
        out_offsets: Sequence[int],
        in_indices: Sequence[np.ndarray],
        stateful: Sequence[int],
        feedthrough: Sequence[int],
        vector: np.ndarray,
        n_recorded: int,
        start: float,
        step: float,
        steps: int,
        every: int,
        gauss_seidel: bool,
        divergence_limit: float,
        progress: np.ndarray | None = None,
    ) -> None:
        self._lib = library()
        self._keep: list[Any] = [vector]
        components = (_Component * max(1, len(parts)))()
        for i, part in enumerate(parts):
            index = np.ascontiguousarray(in_indices[i], dtype=np.int64)
            buffer = np.zeros(max(1, part.n_in))
            stacked = np.zeros(max(1, part.n_in + part.n_out)) if part.kind == Kind.STATE_BLOCK else None
            arrays = [index, buffer, stacked, part.in_vrs, part.out_vrs, part.in_scale, part.out_scale, part.matrix, part.offset]
            arrays += [part.in_operating_point, part.out_operating_point]
            self._keep += [a for a in arrays if a is not None] + part.keep
            c = components[i]
            c.kind, c.n_in, c.n_out, c.out_offset = part.kind, part.n_in, part.n_out, int(out_offsets[i])
            c.in_index, c.in_buffer = _address(index), _address(buffer)
            c.in_scale, c.out_scale = _address(part.in_scale), _address(part.out_scale)
            c.instance, c.get_values, c.set_values, c.do_step = (
                part.instance or None,
                part.get_values or None,
                part.set_values or None,
                part.do_step or None,
            )
            c.in_vrs, c.out_vrs, c.matrix = _address(part.in_vrs), _address(part.out_vrs), _address(part.matrix)
            c.limit, c.offset, c.stacked = part.limit, _address(part.offset), _address(stacked)
            c.get_boolean_status, c.get_real_status = part.get_boolean_status or None, part.get_real_status or None
            c.in_operating_point, c.out_operating_point = _address(part.in_operating_point), _address(part.out_operating_point)
            c.law, c.law_state = part.law or None, part.law_state or None
            c.n_breaks = part.matrix.shape[1] if part.kind == Kind.SCHEDULE and part.matrix is not None else 0
            c.cursor = -1
        order = np.array(list(stateful) or [0], dtype=np.int32), np.array(list(feedthrough) or [0], dtype=np.int32)
        self._keep += [components, *order]
        plan = _Plan()
        plan.n_components, plan.n_stateful, plan.n_feedthrough, plan.n_recorded = len(parts), len(stateful), len(feedthrough), n_recorded
        plan.components = components
        plan.stateful, plan.feedthrough, plan.vector = _address(order[0]), _address(order[1]), _address(vector)
        plan.start, plan.h, plan.n, plan.every, plan.pause_every = float(start), float(step), int(steps), int(every), PAUSE_EVERY
        plan.gauss_seidel, plan.divergence_limit, plan.k = int(gauss_seidel), float(divergence_limit), 0
        plan.ended_component = -1
        plan.progress = _address(progress)
        if progress is not None:
            self._keep.append(progress)
        self._plan = plan
        self.n_recorded = n_recorded

    def run(self, rows: np.ndarray) -> Outcome:
        """Continue the loop, writing rows into ``rows`` (capacity x n_recorded, C-contiguous)."""
        if rows.dtype != np.float64 or not rows.flags.c_contiguous or rows.shape[1] != self.n_recorded:
            raise ValueError(f"rows: expected a contiguous float64 array of {self.n_recorded} columns")
        written = ctypes.c_int64(0)
        state = self._lib.cosim_engine_run(ctypes.byref(self._plan), rows.ctypes.data, rows.shape[0], ctypes.byref(written))
        plan = self._plan
        outcome = Outcome(
            _STATE_WORDS[RunState(state)], int(written.value), int(plan.k), int(plan.n), ended_component=int(plan.ended_component)
        )
        if outcome.ended_component >= 0:
            outcome.ended_time = float(plan.ended_time)
        if state == RunState.FAILED:
            outcome.component, outcome.call, outcome.status = (
                int(plan.failed_component),
                Phase(plan.failed_call).word,
                int(plan.failed_status),
            )
        elif state == RunState.DIVERGED:
            outcome.column = int(plan.diverged_column)
        return outcome
