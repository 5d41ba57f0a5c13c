"""Writing a file so that it is absent, the old one, or complete: never half-written.

Every file the workbench writes whole (a result's JSON, an FMU archive, the native library, a
remembered design, an FMU received by a Dask worker) is written to a hidden partial file beside
it and put in place with one rename (:func:`atomic_write`); the partial file's name says which
process wrote it (:func:`partial_path`), so that a process that died is cleaned up after.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path

__all__ = ["atomic_write", "partial_path"]


def partial_path(path: Path, pid: int) -> Path:
    """The hidden file process ``pid`` writes ``path`` to before renaming it:
    ``.<name>.<pid>.partial`` beside it."""
    return path.with_name(f".{path.name}.{pid}.partial")


def atomic_write(path: Path, content: str | bytes | Callable[[Path], None], *, durable: bool = True, unique: bool = False) -> None:
    """Write ``path`` so that it is either absent, the old one, or complete.

    The content goes to :func:`partial_path` beside it, is flushed to disk (``durable``; a file
    that can be made again, a cache entry, need not be), and replaces ``path`` in one rename.

    Parameters
    ----------
    content
        Text, bytes, or a function that writes the partial file itself (given its path).
    unique
        Name the partial file for this call alone (threads of one process writing the same
        file at once, a Dask worker's); otherwise by the process id only.

    Raises
    ------
    OSError
        The file could not be written; the partial file is gone and ``path`` is as it was.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = partial_path(path, os.getpid())
    if unique:
        partial = partial.with_name(f"{partial.name[: -len('.partial')]}.{uuid.uuid4().hex[:8]}.partial")
    try:
        if callable(content):
            content(partial)
        else:
            with open(partial, "wb") as handle:
                handle.write(content.encode("utf-8") if isinstance(content, str) else content)
        if durable:
            with open(partial, "rb") as handle:
                os.fsync(handle.fileno())
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
