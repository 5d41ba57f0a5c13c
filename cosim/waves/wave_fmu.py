"""The wave FMUs a sea runs on, and the two ways their exosystem matrix G is given.

Two built-in FMUs generate the disturbance xi' = G xi, F = H xi (``docs/contract.md``):

- ``WaveExosystem``: G as a dense table ``G[i,j]``, at most :data:`DENSE_STATES` = 32 states
  (16 components). The paper's cases and every sea of up to 16 components run on it.
- ``WaveBlocks``: G block diagonal in 2x2 blocks, given by the blocks only, ``G_block[k,i,j] =
  G[2k-2+i, 2k-2+j]``, up to :data:`~cosim.contract.MAX_EXOSYSTEM_STATES` = 1024 states (512
  components), at a cost per step linear in the states. A dense table of that size would be a
  million parameters; the blocks are 2048.

Both have ``n``, ``H[c,j]``, ``xi0[i]`` and the outputs ``F_*``, ``xi[i]``. A scenario that names
the default ``WaveExosystem`` runs a larger sea on ``WaveBlocks`` (:func:`wave_fmu_for`);
every sea state is block diagonal, and an explicit G of more than 32 states must be too
(:func:`exosystem_size_problems`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from cosim.contract import MAX_EXOSYSTEM_STATES

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

__all__ = ["BLOCK_FMU", "DENSE_FMU", "DENSE_STATES", "exosystem_size_problems", "takes_blocks", "wave_fmu_for"]

#: The built-in wave FMU with a dense G, the default of ``disturbance.fmu``.
DENSE_FMU = "WaveExosystem"
#: The built-in wave FMU with a block-diagonal G.
BLOCK_FMU = "WaveBlocks"
#: States the dense wave FMU holds: G[1,1] .. G[32,32].
DENSE_STATES = 32
#: The first block parameter, whose presence tells a block-form FMU.
_FIRST_BLOCK = "G_block[1,1,1]"


def wave_fmu_for(requested: str, states: int) -> str:
    """The wave FMU a sea of ``states`` states runs on: ``requested``, except that the default
    dense FMU hands a sea larger than it holds to the block-form one."""
    if requested == DENSE_FMU and states > DENSE_STATES:
        return BLOCK_FMU
    return requested


def takes_blocks(description: ModelDescription) -> bool:
    """Whether a wave FMU takes G by its 2x2 diagonal blocks (``G_block[k,i,j]``, as WaveBlocks)
    rather than as the dense table ``G[i,j]`` (as WaveExosystem)."""
    return any(variable.name == _FIRST_BLOCK for variable in description.modelVariables)


def exosystem_size_problems(G: Any, *, key: str) -> list[str]:
    """Why no wave FMU can run the explicit exosystem matrix ``G`` (n x n), as messages naming
    ``key`` (e.g. ``disturbance.G``): more than 1024 states, or more than 32 states without the
    2x2 block-diagonal structure the block-form FMU needs."""
    from cosim.control.block_diagonal import diagonal_blocks

    try:
        n = len(G)
        blocks = diagonal_blocks(G)
    except (TypeError, ValueError):  # not a matrix of numbers: the shape and number checks say so
        return []
    if n > MAX_EXOSYSTEM_STATES:
        return [f"{key}: the wave FMUs hold at most {MAX_EXOSYSTEM_STATES} states, found {n}"]
    if n > DENSE_STATES and blocks is None:
        return [
            f"{key}: {n} states need the block-diagonal wave FMU {BLOCK_FMU}; expected G block diagonal in 2x2 "
            f"blocks (zero outside them), or at most {DENSE_STATES} states for the dense {DENSE_FMU}"
        ]
    return []
