"""Named precondition checks for control design.

Every check raises :class:`~cosim.errors.SynthesisError` with a message that names the caller's
matrix and shows what was expected and what was found, in the style of python-control::

    Incompatible dimensions of Q matrix; expected (4, 4) but found (3, 3)

The structural tests (controllability, observability, stabilisability, detectability) use the
orthogonal controllability staircase rather than the rank of ``[B, A B, ..., A^(n-1) B]``: the
Krylov matrix is graded by powers of A, so its numerical rank with a default tolerance is wrong
for quite ordinary systems, while the staircase only ever takes SVDs of blocks of orthogonally
transformed data and also hands back the uncontrollable part, whose eigenvalues are what a user
needs to see in the error message.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cosim.control.block_diagonal import diagonal_blocks, unobservable_modes
from cosim.errors import SynthesisError

__all__ = [
    "as_matrix",
    "as_vector",
    "check_controllable",
    "check_detectable",
    "check_disjoint_spectra",
    "check_no_imaginary_axis_modes",
    "check_observable",
    "check_positive_definite",
    "check_positive_semidefinite",
    "check_stabilisable",
    "check_symmetric",
    "controllable_subspace",
    "format_complex",
    "relative_residual",
    "square_root_factor",
]

_EPS = np.finfo(float).eps


def format_complex(value: complex, digits: int = 6) -> str:
    """Format a (possibly complex) number compactly: ``-1.04653+0.308j`` or ``-3.39305``."""
    value = complex(value)
    if value.imag == 0.0:
        return f"{value.real:.{digits}g}"
    sign = "+" if value.imag >= 0 else "-"
    return f"{value.real:.{digits}g}{sign}{abs(value.imag):.{digits}g}j"


def _format_list(values: np.ndarray) -> str:
    return "[" + ", ".join(format_complex(v) for v in np.ravel(values)) + "]"


def _format_shape(shape: Sequence[int | None]) -> str:
    # None stands for "any size" in an expected shape; show it as a letter a reader recognises.
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"


def as_matrix(value: Any, name: str, *, shape: tuple[int | None, int | None] | None = None, kind: str = "matrix") -> np.ndarray:
    """Convert ``value`` to a finite, real, 2-D float array, checking its shape.

    Parameters
    ----------
    value
        Anything ``numpy.asarray`` accepts. A scalar becomes a (1, 1) matrix, so ``R=1`` works.
        A 1-D sequence is rejected rather than guessed to be a row or a column.
    name
        The name of the argument as the caller knows it (``"Q"``), used in every message.
    shape
        Expected shape; ``None`` in either place accepts any size there.
    kind
        Word used in the message (``"matrix"``, ``"gain"``).

    Returns
    -------
    numpy.ndarray
        A new C-contiguous float64 array (the caller's data is never aliased).

    Raises
    ------
    SynthesisError
        If the value is not numeric, not real, not 2-D, has the wrong shape or has a NaN or
        infinite entry.
    """
    if value is None:
        raise SynthesisError(f"{name} {kind} is required; found None")
    try:
        array = np.array(value, dtype=complex if np.iscomplexobj(value) else float)
    except (TypeError, ValueError) as exc:
        raise SynthesisError(f"{name} {kind} must be a numeric array; found {value!r}") from exc
    if np.iscomplexobj(array):
        if np.any(array.imag != 0.0):
            raise SynthesisError(f"{name} {kind} must be real; found complex entries")
        array = array.real.copy()
    if array.ndim == 0:
        array = array.reshape(1, 1)
    if array.ndim != 2:
        expected = _format_shape(shape) if shape is not None else "a 2-D array"
        raise SynthesisError(
            f"Incompatible dimensions of {name} {kind}; expected {expected} but found {array.ndim}-D array of shape {array.shape}"
        )
    if shape is not None and any(want is not None and want != got for want, got in zip(shape, array.shape)):
        raise SynthesisError(f"Incompatible dimensions of {name} {kind}; expected {_format_shape(shape)} but found {array.shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise SynthesisError(
            f"{name} {kind} has non-finite entries; expected finite numbers but found "
            f"{array[i, j]} at [{i}, {j}] ({int(bad.sum())} non-finite in total)"
        )
    return np.ascontiguousarray(array, dtype=float)


def as_vector(value: Any, name: str, *, length: int | None = None, complex_allowed: bool = False) -> np.ndarray:
    """Convert ``value`` to a finite 1-D array (real, or complex if allowed), checking its length.

    Raises
    ------
    SynthesisError
        If the value is not 1-D (a scalar counts as length 1), has the wrong length, is complex
        when that is not allowed, or has a non-finite entry.
    """
    if value is None:
        raise SynthesisError(f"{name} is required; found None")
    try:
        array = np.array(value, dtype=complex)
    except (TypeError, ValueError) as exc:
        raise SynthesisError(f"{name} must be a numeric vector; found {value!r}") from exc
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim != 1:
        raise SynthesisError(
            f"Incompatible dimensions of {name}; expected a 1-D vector"
            + (f" of length {length}" if length is not None else "")
            + f" but found shape {array.shape}"
        )
    if length is not None and array.size != length:
        raise SynthesisError(f"Incompatible dimensions of {name}; expected {length} entries but found {array.size}")
    bad = ~np.isfinite(array)
    if bad.any():
        i = int(np.argwhere(bad)[0, 0])
        raise SynthesisError(f"{name} has non-finite entries; expected finite numbers but found {format_complex(array[i])} at [{i}]")
    if not complex_allowed:
        if np.any(array.imag != 0.0):
            raise SynthesisError(f"{name} must be real; found complex entries")
        return array.real.copy()
    return array


def as_scalar(value: Any, name: str, *, what: str = "number", unit: str = "", minimum: float = 0.0, inclusive: bool = False) -> float:
    """A finite real scalar above (or, ``inclusive``, at least) ``minimum``.

    Raises
    ------
    SynthesisError
        Naming the argument, e.g. "h must be a finite number > 0; found -1".
    """
    bound = f"{'>=' if inclusive else '>'} {minimum:g}{unit}"
    message = f"{name} must be a finite {what} {bound}; found {value!r}"
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise SynthesisError(message) from exc
    if not (np.isfinite(number) and (number >= minimum if inclusive else number > minimum)):
        raise SynthesisError(message)
    return number


def check_symmetric(M: np.ndarray, name: str, *, rtol: float = 1e-10) -> np.ndarray:
    """Check ``M = M^T`` to ``rtol`` (relative, Frobenius) and return the symmetric part.

    The symmetric part is returned because a matrix typed into YAML is often symmetric only to
    its printed digits; the Riccati solvers assume exact symmetry.
    """
    if M.shape[0] != M.shape[1]:
        raise SynthesisError(f"Incompatible dimensions of {name} matrix; expected a square matrix but found {M.shape}")
    asym = np.linalg.norm(M - M.T)
    scale = max(np.linalg.norm(M), np.finfo(float).tiny)
    if asym > rtol * scale:
        i, j = np.unravel_index(np.argmax(np.abs(M - M.T)), M.shape)
        raise SynthesisError(
            f"{name} matrix must be symmetric; found {name}[{i}, {j}] = {M[i, j]:.6g} but "
            f"{name}[{j}, {i}] = {M[j, i]:.6g} (relative asymmetry {asym / scale:.2e}, "
            f"allowed {rtol:.0e})"
        )
    return 0.5 * (M + M.T)


def _eig_tolerance(M: np.ndarray, eigenvalues: np.ndarray | None = None) -> float:
    # Eigenvalues of a symmetric matrix are computed to about n eps ||M||; anything inside that
    # band is indistinguishable from zero. ||M||_2 of a symmetric M is its largest |eigenvalue|.
    norm = float(np.max(np.abs(eigenvalues))) if eigenvalues is not None and eigenvalues.size else float(np.linalg.norm(M, 2))
    return 10.0 * M.shape[0] * _EPS * max(norm, 1.0)


def _symmetric_eigenvalues(M: np.ndarray) -> np.ndarray:
    """eig(M) ascending for symmetric M; a diagonal M (a covariance q I of a large sea) is read off."""
    diagonal = np.diag(M)
    if np.count_nonzero(M - np.diag(diagonal)) == 0:
        return np.sort(diagonal)
    return np.linalg.eigvalsh(M)


def check_positive_semidefinite(M: np.ndarray, name: str) -> np.ndarray:
    """Check that ``M`` is symmetric positive semidefinite; return its symmetric part.

    Raises
    ------
    SynthesisError
        Naming the most negative eigenvalue.
    """
    M = check_symmetric(M, name)
    eigenvalues = _symmetric_eigenvalues(M)
    if eigenvalues[0] < -_eig_tolerance(M, eigenvalues):
        raise SynthesisError(
            f"{name} matrix must be positive semidefinite; found eigenvalue "
            f"{eigenvalues[0]:.6g} < 0 (eigenvalues {_format_list(eigenvalues)})"
        )
    return M


def check_positive_definite(M: np.ndarray, name: str) -> np.ndarray:
    """Check that ``M`` is symmetric positive definite; return its symmetric part.

    Raises
    ------
    SynthesisError
        Naming the smallest eigenvalue.
    """
    M = check_symmetric(M, name)
    eigenvalues = _symmetric_eigenvalues(M)
    if eigenvalues[0] <= _eig_tolerance(M, eigenvalues):
        raise SynthesisError(
            f"{name} matrix must be positive definite; found eigenvalue {eigenvalues[0]:.6g} <= 0 (eigenvalues {_format_list(eigenvalues)})"
        )
    return M


def controllable_subspace(A: np.ndarray, B: np.ndarray, *, tol: float | None = None) -> tuple[int, np.ndarray]:
    """Dimension of the controllable subspace of (A, B) and the uncontrollable eigenvalues.

    Computes the orthogonal controllability staircase form

    .. math::

        U^T A U = \\begin{bmatrix} A_c & A_{12} \\\\ 0 & A_u \\end{bmatrix},\\qquad
        U^T B = \\begin{bmatrix} B_c \\\\ 0 \\end{bmatrix},

    by repeated SVDs: at each stage the rank of the current input block is split off and the
    remaining subsystem ``(A22, A21)`` is reduced further, until the input block has full row
    rank (controllable) or numerical rank zero (the rest is the uncontrollable part ``A_u``).

    Parameters
    ----------
    A, B
        (n, n) and (n, m) real matrices.
    tol
        Singular values at or below ``tol`` count as zero. Default ``n^2 eps max(||A||_1,
        ||B||_1, 1)``, as in SLICOT's AB01ND.

    Returns
    -------
    rank : int
        The rank of the controllability matrix ``[B, A B, ..., A^(n-1) B]``.
    uncontrollable : numpy.ndarray
        The eigenvalues of ``A_u`` (empty when (A, B) is controllable).
    """
    n = A.shape[0]
    if tol is None:
        # The 1-norm of an (n, 0) matrix is 0; numpy before 2.2 raises on the empty reduction.
        scale = max(float(np.linalg.norm(A, 1)) if A.size else 0.0, float(np.linalg.norm(B, 1)) if B.size else 0.0, 1.0)
        tol = n * n * _EPS * scale
    A_rest, B_rest = A, B
    rank = 0
    while A_rest.shape[0] > 0:
        if B_rest.size == 0:
            return rank, np.linalg.eigvals(A_rest)
        U, s, _ = np.linalg.svd(B_rest, full_matrices=True)
        r = int(np.sum(s > tol))
        if r == 0:
            return rank, np.linalg.eigvals(A_rest)
        rank += r
        if r == A_rest.shape[0]:
            break
        T = U.T @ A_rest @ U
        B_rest = T[r:, :r]
        A_rest = T[r:, r:]
    return rank, np.zeros(0, dtype=complex)


def _check_full_rank(
    A: np.ndarray, B: np.ndarray, *, names: tuple[str, str], reason: str, tol: float | None, property_: str, matrix: str, modes: str
) -> None:
    rank, missing = controllable_subspace(A, B, tol=tol)
    n = A.shape[0]
    if rank < n:
        a, b = names
        raise SynthesisError(
            f"({a}, {b}) must be {property_}{reason}; the {matrix} matrix has rank "
            f"{rank}, expected {n}; {modes} eigenvalue(s) of {a}: {_format_list(missing)}"
        )


def check_controllable(
    A: np.ndarray, B: np.ndarray, *, names: tuple[str, str] = ("A", "B"), reason: str = "", tol: float | None = None
) -> None:
    """Check that (A, B) is controllable (rank of the controllability matrix equal to n).

    Raises
    ------
    SynthesisError
        Reporting the rank found and the uncontrollable eigenvalues.
    """
    _check_full_rank(A, B, names=names, reason=reason, tol=tol, property_="controllable", matrix="controllability", modes="uncontrollable")


def check_observable(
    A: np.ndarray, C: np.ndarray, *, names: tuple[str, str] = ("A", "C"), reason: str = "", tol: float | None = None
) -> None:
    """Check that (A, C) is observable, by the staircase on the dual pair (A^T, C^T).

    A block-diagonal A in 2x2 blocks (a sea of wave components) is tested block by block instead
    (:func:`cosim.control.block_diagonal.unobservable_modes`, the Popov-Belevitch-Hautus test),
    which finds the unobservable eigenvalues at a cost linear in the blocks.

    Raises
    ------
    SynthesisError
        Reporting the rank of the observability matrix and the unobservable eigenvalues.
    """
    blocks = diagonal_blocks(A)
    if blocks is not None:
        # A block-diagonal exosystem: the PBH test block by block, with the staircase's default
        # tolerance (docs/sea-states.md, designs on large seas). With one output the staircase's
        # chain of rank-one stages can accumulate rounding above its tolerance and pass two
        # components of one frequency as observable; the PBH test of each block does not.
        n = A.shape[0]
        if tol is None:
            tol = n * n * _EPS * max(float(np.abs(blocks).sum(axis=1).max()), float(np.linalg.norm(C, 1)) if C.size else 0.0, 1.0)
        missing = unobservable_modes(blocks, C, tol=tol)
        if missing.size:
            a, c = names
            raise SynthesisError(
                f"({a}, {c}) must be observable{reason}; the observability matrix has rank {n - missing.size}, "
                f"expected {n}; unobservable eigenvalue(s) of {a}: {_format_list(missing)}"
            )
        return
    # Eigenvalues of A^T are those of A, so the dual's uncontrollable modes are A's unobservable ones.
    _check_full_rank(A.T, C.T, names=names, reason=reason, tol=tol, property_="observable", matrix="observability", modes="unobservable")


def _check_stable_modes(
    A: np.ndarray, B: np.ndarray, *, names: tuple[str, str], reason: str, tol: float | None, property_: str, modes: str
) -> None:
    _, missing = controllable_subspace(A, B, tol=tol)
    bad = missing[missing.real >= 0.0]
    if bad.size:
        a, b = names
        raise SynthesisError(
            f"({a}, {b}) must be {property_}{reason}; expected every {modes} eigenvalue in Re < 0 but found {_format_list(bad)}"
        )


# check_stabilisable and check_detectable are one check (_check_stable_modes) on a pair and on
# its dual; their signatures and docstrings alike are the public face of that duality.
def check_stabilisable(
    A: np.ndarray, B: np.ndarray, *, names: tuple[str, str] = ("A", "B"), reason: str = "", tol: float | None = None
) -> None:
    """Check that every uncontrollable eigenvalue of (A, B) has negative real part.

    Raises
    ------
    SynthesisError
        Naming the uncontrollable eigenvalues with real part >= 0.
    """
    _check_stable_modes(A, B, names=names, reason=reason, tol=tol, property_="stabilisable", modes="uncontrollable")


def check_detectable(
    A: np.ndarray, C: np.ndarray, *, names: tuple[str, str] = ("A", "C"), reason: str = "", tol: float | None = None
) -> None:
    """Check that every unobservable eigenvalue of (A, C) has negative real part.

    Raises
    ------
    SynthesisError
        Naming the unobservable eigenvalues with real part >= 0.
    """
    _check_stable_modes(A.T, C.T, names=names, reason=reason, tol=tol, property_="detectable", modes="unobservable")


def check_no_imaginary_axis_modes(
    A: np.ndarray,
    C: np.ndarray,
    *,
    names: tuple[str, str] = ("A", "C"),
    reason: str = "",
    tol: float | None = None,
    axis_tol: float | None = None,
) -> None:
    """Check that (A, C) has no unobservable eigenvalue on the imaginary axis.

    This is the part of detectability the continuous algebraic Riccati equation needs: with
    (A, B) stabilisable, a stabilising solution exists if and only if no unobservable mode of
    (A, Q^(1/2)) lies on the imaginary axis. Unstable unobservable modes are allowed; the
    optimal gain mirrors them into the left half plane.

    Parameters
    ----------
    axis_tol
        Eigenvalues with ``|Re| <= axis_tol`` count as on the axis. Default
        ``1e-8 max(||A||_2, 1)``.
    """
    _, unobservable = controllable_subspace(A.T, C.T, tol=tol)
    if axis_tol is None:
        axis_tol = 1e-8 * max(float(np.linalg.norm(A, 2)), 1.0)
    bad = unobservable[np.abs(unobservable.real) <= axis_tol]
    if bad.size:
        a, c = names
        raise SynthesisError(
            f"({a}, {c}) has unobservable eigenvalue(s) on the imaginary axis{reason}: {_format_list(bad)}; expected |Re| > {axis_tol:.1e}"
        )


def check_disjoint_spectra(first: np.ndarray, second: np.ndarray, *, names: tuple[str, str], reason: str = "", rtol: float = 1e-8) -> None:
    """Check that two spectra have no common point (to ``rtol`` relative to their size).

    A Sylvester equation ``X P + P Y = C`` has a unique solution if and only if eig(X) and
    eig(-Y) are disjoint; pass those two spectra.

    Raises
    ------
    SynthesisError
        Reporting the closest pair and its distance.
    """
    first = np.ravel(first)
    second = np.ravel(second)
    if first.size == 0 or second.size == 0:
        return
    distance = np.abs(first[:, None] - second[None, :])
    i, j = np.unravel_index(np.argmin(distance), distance.shape)
    scale = max(np.max(np.abs(first)), np.max(np.abs(second)), 1.0)
    if distance[i, j] <= rtol * scale:
        a, b = names
        raise SynthesisError(
            f"eig({a}) and eig({b}) must be disjoint{reason}; closest pair "
            f"{format_complex(first[i])} and {format_complex(second[j])} "
            f"(distance {distance[i, j]:.2e}, expected > {rtol * scale:.1e})"
        )


def square_root_factor(M: np.ndarray) -> np.ndarray:
    """A factor ``C`` with ``C^T C = M`` for symmetric positive semidefinite ``M``.

    Only the rows of numerically nonzero eigenvalues are kept, so ``C`` is (rank, n); the
    structural tests above then see exactly the directions that ``M`` weights.
    """
    eigenvalues, vectors = np.linalg.eigh(M)
    keep = eigenvalues > _eig_tolerance(M)
    return np.sqrt(eigenvalues[keep])[:, None] * vectors[:, keep].T


def relative_residual(residual: np.ndarray, *terms: np.ndarray) -> float:
    """Relative residual ``||residual||_F / sum ||term||_F`` of a matrix equation.

    Dividing by the sum of the norms of the equation's terms (not by the solution's norm) makes
    the number comparable across equations: about ``n eps`` for a backward-stable solve.
    """
    scale = sum(float(np.linalg.norm(t)) for t in terms)
    norm = float(np.linalg.norm(residual))
    if scale == 0.0:
        return norm
    return norm / scale
