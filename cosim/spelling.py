"""The names closest to a mistyped one, for messages: one rule for every message that suggests.

``plant.map.z: the FMU has no variable 'depht' (closest: depth)``, ``controller.alpah: unknown key
(closest: alpha)``: wherever the workbench refuses a name it knows the right ones for, it names
the closest of them the same way, found by the same measure (:mod:`difflib`'s ratio).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["CUTOFF", "closest", "closest_hint"]

#: How alike two names must be (difflib's ratio, 0..1) for one to be suggested for the other.
CUTOFF = 0.6


def closest(name: str, candidates: Iterable[str], *, n: int = 3) -> list[str]:
    """Up to ``n`` of ``candidates`` most like ``name``, the closest first."""
    return difflib.get_close_matches(name, list(candidates), n=n, cutoff=CUTOFF)


def closest_hint(name: str, candidates: Iterable[str], *, n: int = 3) -> str:
    """`` (closest: a, b)`` for a message about ``name``, or nothing when no candidate is alike."""
    found = closest(name, candidates, n=n)
    return f" (closest: {', '.join(found)})" if found else ""
