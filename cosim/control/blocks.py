"""The controller and the disturbance observer as co-simulation components.

They have the same step interface as an FMU slave (:class:`cosim.sim.master.Component`), so the
master treats them alike. Both precompute their matrices so a step is one matrix-vector
product into a preallocated buffer, computed by the native library's linear block
(``fmus/common/linear_block.h``): the compiled stepping loop and an exported controller FMU use
the same function, so every engine gives the same bits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from cosim.components import Stepping
from cosim.errors import CosimError


def bound_product(matrix: np.ndarray, vector: np.ndarray, out: np.ndarray, limit: float | None = None) -> Callable[[], None]:
    """``f()`` that sets ``out = matrix @ vector`` (saturated at ``|out| <= limit``) in place.

    The arrays are float64 and C-contiguous and must outlive ``f``; ``out`` must not share
    memory with ``vector``.
    """
    from cosim.native import linear_output

    for name, array in (("matrix", matrix), ("vector", vector), ("out", out)):
        if array.dtype != np.float64 or not array.flags.c_contiguous:
            raise TypeError(f"bound_product: {name} must be a contiguous float64 array")
    rows, cols = matrix.shape
    if vector.shape != (cols,) or out.shape != (rows,):
        raise ValueError(f"bound_product: a {matrix.shape} matrix maps {cols} values to {rows}, found {vector.shape} -> {out.shape}")
    function = linear_output()
    arguments = (matrix.ctypes.data, rows, cols, vector.ctypes.data, out.ctypes.data, float("nan") if limit is None else float(limit))

    def product() -> None:
        function(*arguments)

    return product


def _nothing(time: float, step_size: float) -> None:
    """The step of a block whose outputs depend on its inputs only."""


def block_failure(name: str, call: str, status: int) -> CosimError:
    """The error of a compiled-loop call on a linear block, which cannot fail: a bug if seen."""
    return CosimError(f"{name}: the compiled loop reported status {status} in {call} of a linear block, which has no failing call")


class StaticBlock:
    """A block without state, whose outputs are a function of its inputs at t_k (direct
    feedthrough): the parts of the component protocol it does nothing in. Subclasses set
    ``name`` and define ``bind`` (returning a :class:`~cosim.components.Stepping` whose ``read``
    computes the outputs) and ``native_part``."""

    feedthrough = True
    name: str

    def setup(self, start_time: float, stop_time: float | None) -> None:
        pass

    @staticmethod
    def stepping(read: Callable[[float], None]) -> Stepping:
        """The per-step calls of a block that computes its outputs when read and has no step."""
        return Stepping(read, _nothing)

    def terminate(self) -> None:
        pass

    def native_unsupported(self) -> str | None:
        return None

    def native_failure(self, call: str, status: int) -> CosimError:
        return block_failure(self.name, call, status)


class StateFeedbackController(StaticBlock):
    """Sampled state feedback with feedforward, ``u_k = -K x_k - K_xi xi_k``, optionally saturated.

    ``xi_k`` is the observer's estimate (ODRC), the true exosystem state (ideal feedforward) or
    absent (LQR). The output is computed from the inputs at t_k (direct feedthrough) and held
    over the step by the plant.

    Parameters
    ----------
    K
        State gain, shape (m, n).
    K_xi
        Feedforward gain, shape (m, nxi); nxi may be 0.
    state_inputs, feedforward_inputs
        Port names of x and xi, in gain column order.
    output
        Port name of the control.
    limit
        Saturation |u| <= limit applied in the controller (None: no saturation).
    """

    def __init__(
        self,
        K: np.ndarray,
        K_xi: np.ndarray,
        *,
        state_inputs: Sequence[str],
        feedforward_inputs: Sequence[str] = (),
        output: str = "delta_s",
        limit: float | None = None,
        name: str = "controller",
    ) -> None:
        K = np.atleast_2d(np.asarray(K, dtype=float))
        K_xi = np.asarray(K_xi, dtype=float).reshape(K.shape[0], -1)
        if K.shape[0] != 1:
            raise ValueError(f"StateFeedbackController: expected one control (K of shape (1, n)) but K is {K.shape}")
        if K.shape[1] != len(state_inputs) or K_xi.shape[1] != len(feedforward_inputs):
            raise ValueError(
                f"StateFeedbackController: gains of shapes {K.shape}, {K_xi.shape} do not match "
                f"{len(state_inputs)} state and {len(feedforward_inputs)} feedforward inputs"
            )
        self.name = name
        self.input_names = tuple(state_inputs) + tuple(feedforward_inputs)
        self.output_names: tuple[str, ...] = (output,)
        # One product with the sign folded in: u = [-K, -K_xi] [x; xi].
        self.matrix = np.ascontiguousarray(-np.hstack([K, K_xi]))
        self.limit = limit

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> Stepping:
        product = bound_product(self.matrix, inputs, outputs, self.limit)

        def read(time: float) -> None:
            product()

        return self.stepping(read)

    def native_part(self) -> Any:
        from cosim.native.engine import output_block

        return output_block(self.matrix, self.limit)


class LinearStateBlock:
    """A discrete linear state block ``x[k+1] = M [x[k]; u[k]]`` whose outputs are its state:
    ``x[k]`` at t_k (no feedthrough), stepped with the inputs at t_k.

    Parameters
    ----------
    matrix
        M, (n, n + len(inputs)).
    inputs, outputs
        Port names of u and of the state (n).
    initial
        x[0] (default zeros).
    """

    feedthrough = False

    def __init__(
        self, matrix: np.ndarray, *, inputs: Sequence[str], outputs: Sequence[str], initial: np.ndarray | None = None, name: str
    ) -> None:
        matrix = np.asarray(matrix, dtype=float)
        n = len(outputs)
        if matrix.shape != (n, n + len(inputs)):
            raise ValueError(f"{type(self).__name__} {name}: M of shape {matrix.shape} for {n} states and {len(inputs)} inputs")
        self.name = name
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        self.matrix = np.ascontiguousarray(matrix)
        self._n = n
        self.initial = np.zeros(n) if initial is None else np.asarray(initial, dtype=float).copy()
        self._stacked = np.zeros(n + len(inputs))

    def setup(self, start_time: float, stop_time: float | None) -> None:
        pass

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> Stepping:
        # The state lives in the output buffer itself: the master gathers every input before any
        # component steps, so updating it in step() is safe and saves a copy per step.
        outputs[:] = self.initial
        product, stacked, n = bound_product(self.matrix, self._stacked, outputs), self._stacked, self._n

        def read(time: float) -> None:
            pass  # the outputs already hold x[k]

        def step(time: float, step_size: float) -> None:
            stacked[:n] = outputs
            stacked[n:] = inputs
            product()

        return Stepping(read, step)

    def terminate(self) -> None:
        pass

    def native_unsupported(self) -> str | None:
        return None

    def native_failure(self, call: str, status: int) -> CosimError:
        return block_failure(self.name, call, status)

    def native_part(self) -> Any:
        from cosim.native.engine import state_block

        return state_block(self.matrix, len(self.input_names))


class DiscreteObserverBlock(LinearStateBlock):
    """Discrete disturbance observer ``xi_hat[k+1] = Phi xi_hat[k] + L (F[k] - H xi_hat[k])``.

    The estimate at t_k depends only on the observer state (no feedthrough); the step uses the
    measured disturbance F[k]. Written as one product ``xi_hat[k+1] = [Phi - L H, L] [xi_hat; F]``.

    Parameters
    ----------
    Phi, L, H
        Discrete exosystem matrix (nxi x nxi), observer gain (nxi x p) and output matrix (p x nxi).
    inputs, outputs
        Port names of F (p) and of the estimate (nxi).
    initial
        xi_hat[0] (default zeros).
    """

    def __init__(
        self,
        Phi: np.ndarray,
        L: np.ndarray,
        H: np.ndarray,
        *,
        inputs: Sequence[str],
        outputs: Sequence[str],
        initial: np.ndarray | None = None,
        name: str = "observer",
    ) -> None:
        Phi, L, H = (np.asarray(a, dtype=float) for a in (Phi, L, H))
        n = Phi.shape[0]
        if Phi.shape != (n, n) or L.shape != (n, len(inputs)) or H.shape != (len(inputs), n) or len(outputs) != n:
            raise ValueError(
                f"DiscreteObserverBlock: Phi {Phi.shape}, L {L.shape}, H {H.shape} do not match "
                f"{len(inputs)} inputs and {len(outputs)} outputs"
            )
        super().__init__(np.hstack([Phi - L @ H, L]), inputs=inputs, outputs=outputs, initial=initial, name=name)
