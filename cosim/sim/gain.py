"""A static affine gain as a co-simulation component: y = M u (+ b), evaluated at t_k."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cosim.components import Stepping
from cosim.control.blocks import StaticBlock, bound_product


class MatrixGain(StaticBlock):
    """Direct-feedthrough block ``y = M u + b``, e.g. wave channels onto a foreign plant's force
    inputs, or an SSP connection's linear transformation.

    Parameters
    ----------
    matrix
        Shape (len(outputs), len(inputs)).
    inputs, outputs
        Port names.
    offset
        b, one per output (None: no offset). Added after the product, in both engines.
    limit
        Saturation ``|y| <= limit`` after the offset (None: none): a command limiter.
    """

    def __init__(
        self,
        matrix: np.ndarray,
        *,
        inputs: Sequence[str],
        outputs: Sequence[str],
        name: str,
        offset: Sequence[float] | None = None,
        limit: float | None = None,
    ) -> None:
        matrix = np.asarray(matrix, dtype=float)
        if matrix.shape != (len(outputs), len(inputs)):
            raise ValueError(
                f"MatrixGain {name}: matrix of shape {matrix.shape} does not map {len(inputs)} inputs to {len(outputs)} outputs"
            )
        self.name = name
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        self.matrix = np.ascontiguousarray(matrix)
        self.offset = None if offset is None else np.ascontiguousarray(offset, dtype=float)
        self.limit = limit
        if self.offset is not None and self.offset.shape != (len(outputs),):
            raise ValueError(f"MatrixGain {name}: offset of shape {self.offset.shape} for {len(outputs)} outputs")

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> Stepping:
        # The product saturates only without an offset: the limit applies to M u + b, as in C.
        offset, limit = self.offset, self.limit
        product = bound_product(self.matrix, inputs, outputs, limit if offset is None else None)

        def read(time: float) -> None:
            product()
            if offset is not None:
                np.add(outputs, offset, out=outputs)
                if limit is not None:
                    np.clip(outputs, -limit, limit, out=outputs)

        return self.stepping(read)

    def native_part(self) -> Any:
        from cosim.native.engine import output_block

        return output_block(self.matrix, self.limit, offset=self.offset)
