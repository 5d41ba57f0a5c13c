"""The designed controllers' law with tracking, integral action, anti-windup and a fin rate limit:
``fmus/common/depth_law.h`` (one step, one order of arithmetic), its constants as data, and the
block that runs it in the master.

:class:`LawSpec` is the law of one design: the gain row over ``[x; ff; track]`` (the state, the
feedforward that may yield to saturation: the wave estimate or state, and what tracks without
yielding: the reference ``[z_ref, z_ref']`` and the estimate of a constant force), the integral
gain, the limits and the modes. :class:`DepthLawController` runs it once per communication point,
through the native library, so the Python master, the compiled loop and an exported controller
FMU give the same bits.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from cosim.components import Stepping
from cosim.contract import FIN
from cosim.control.blocks import block_failure
from cosim.errors import CosimError

__all__ = ["FEEDFORWARD_MODES", "INTEGRAL_MODES", "DepthLawController", "LawSpec", "law_structures"]

#: ``controller.anti_windup`` modes of the feedforward, and their codes in depth_law.h.
FEEDFORWARD_MODES = {"none": 0, "drop": 1, "priority": 2, "back_calculation": 3, "scale": 4}
#: ``controller.integral.anti_windup`` modes, and their codes in depth_law.h.
INTEGRAL_MODES = {"none": 0, "conditional": 1, "back_calculation": 2}

FeedforwardMode = Literal["none", "drop", "priority", "scale", "back_calculation"]
IntegralMode = Literal["none", "conditional", "back_calculation"]


class _Law(ctypes.Structure):
    """``CosimDepthLaw`` of depth_law.h."""

    _fields_ = [
        ("n_x", ctypes.c_int32),
        ("n_ff", ctypes.c_int32),
        ("n_track", ctypes.c_int32),
        ("depth_index", ctypes.c_int32),
        ("reference_index", ctypes.c_int32),
        ("ff_mode", ctypes.c_int32),
        ("integral_mode", ctypes.c_int32),
        ("pad", ctypes.c_int32),
        ("gains", ctypes.c_void_p),
        ("k_i", ctypes.c_double),
        ("limit", ctypes.c_double),
        ("rate_step", ctypes.c_double),
        ("h", ctypes.c_double),
        ("tracking_time", ctypes.c_double),
    ]


class _State(ctypes.Structure):
    """``CosimDepthLawState`` of depth_law.h."""

    _fields_ = [("eta", ctypes.c_double), ("c", ctypes.c_double), ("previous", ctypes.c_double), ("wanted", ctypes.c_double)]


@dataclass(frozen=True, eq=False)
class LawSpec:
    """One design's law: ``u = sat(-K x - K_ff ff - K_track track - k_i eta)``, modes and limits.

    Attributes
    ----------
    K, K_ff, K_track
        Gains on the state (4), the feedforward that may yield (the wave estimate or state) and
        the tracking signals (``[z_ref, z_ref']``, the constant-force estimate).
    k_i
        Gain on the integral of the depth error (0: none).
    limit, rate
        ``|u| <= limit`` [rad], ``|u'| <= rate`` [rad/s] (None: none).
    h
        The communication step [s].
    feedforward_mode, integral_mode
        How the feedforward yields when the fin saturates, how the integral stops winding up.
    tracking_time
        T [s] of the back-calculations.
    reference_index
        Where ``z_ref`` is among the tracking signals (None: no reference).
    """

    K: np.ndarray
    K_ff: np.ndarray
    K_track: np.ndarray = field(default_factory=lambda: np.zeros(0))
    k_i: float = 0.0
    limit: float | None = None
    rate: float | None = None
    h: float = 0.01
    feedforward_mode: FeedforwardMode = "none"
    integral_mode: IntegralMode = "conditional"
    tracking_time: float = 1.0
    reference_index: int | None = None

    @property
    def gains(self) -> np.ndarray:
        """The row g = [-K, -K_ff, -K_track] the law multiplies ``[x; ff; track]`` by."""
        return np.ascontiguousarray(-np.concatenate([np.ravel(self.K), np.ravel(self.K_ff), np.ravel(self.K_track)]))

    @property
    def is_plain(self) -> bool:
        """Whether the law is the plain saturated state feedback ``sat(-K x - K_ff ff)``."""
        return self.K_track.size == 0 and self.k_i == 0.0 and self.rate is None and self.feedforward_mode == "none"


def law_structures(spec: LawSpec) -> tuple[Any, Any, np.ndarray]:
    """The law's ``CosimDepthLaw`` and a fresh ``CosimDepthLawState`` (ctypes), and the gain
    array they point to (keep all three alive together)."""
    gains = spec.gains
    n_x, n_ff, n_track = np.size(spec.K), np.size(spec.K_ff), np.size(spec.K_track)
    law = _Law()
    law.n_x, law.n_ff, law.n_track = n_x, n_ff, n_track
    law.depth_index = 3  # z in [w, q, theta, z]
    law.reference_index = -1 if spec.reference_index is None else n_x + n_ff + spec.reference_index
    law.ff_mode, law.integral_mode = FEEDFORWARD_MODES[spec.feedforward_mode], INTEGRAL_MODES[spec.integral_mode]
    law.gains = gains.ctypes.data
    law.k_i = float(spec.k_i)
    law.limit = math.nan if spec.limit is None else float(spec.limit)
    law.rate_step = math.nan if spec.rate is None else float(spec.rate) * float(spec.h)
    law.h, law.tracking_time = float(spec.h), float(spec.tracking_time)
    return law, _State(), gains


class DepthLawController:
    """The designed controller in the loop: a direct-feedthrough block whose output at t_k is the
    law's command from the inputs at t_k (``[x; ff; track]`` in that order), its state (the
    integral, the rate limit's last command) advanced once per point.

    Outputs: ``delta_s``, and ``delta_s_wanted`` (the command before saturation and rate limit).
    """

    feedthrough = True

    def __init__(self, spec: LawSpec, *, inputs: Sequence[str], name: str = "controller") -> None:
        n = np.size(spec.K) + np.size(spec.K_ff) + np.size(spec.K_track)
        if len(inputs) != n:
            raise ValueError(f"DepthLawController: {len(inputs)} inputs for gains over {n} signals")
        self.name = name
        self.spec = spec
        self.input_names = tuple(inputs)
        self.output_names: tuple[str, ...] = (FIN, f"{FIN}_wanted")
        self._law, self._state, self._gains = law_structures(spec)

    def setup(self, start_time: float, stop_time: float | None) -> None:
        self._state.eta = self._state.c = self._state.previous = self._state.wanted = 0.0

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> Stepping:
        from cosim.native import depth_law_step

        if inputs.dtype != np.float64 or not inputs.flags.c_contiguous:
            raise TypeError("DepthLawController: the input buffer must be a contiguous float64 array")
        function, law, state, address = depth_law_step(), ctypes.addressof(self._law), ctypes.addressof(self._state), inputs.ctypes.data
        record = self._state

        def read(time: float) -> None:
            outputs[0] = function(law, state, address)
            outputs[1] = record.wanted

        return Stepping(read, _no_step)

    def terminate(self) -> None:
        pass

    # The compiled loop runs the same C function on the same structures.

    def native_unsupported(self) -> str | None:
        return None

    def native_part(self) -> Any:
        from cosim.native.engine import depth_law_block

        keep = (self._law, self._state, self._gains)
        return depth_law_block(ctypes.addressof(self._law), ctypes.addressof(self._state), len(self.input_names), keep)

    def native_failure(self, call: str, status: int) -> CosimError:
        return block_failure(self.name, call, status)


def _no_step(time: float, step_size: float) -> None:
    """The law's state advances when it is read, once per point."""
