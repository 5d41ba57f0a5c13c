"""The worker side of the Dask executor: FMUs by content, and the task a worker runs.

Workers share no filesystem with the client. The client registers :class:`FmuCache`, a worker
plugin carrying the bytes of each distinct FMU of the batch keyed by sha256; every worker, also
one that joins or is restarted later, writes them into its cache
(``<dir>/<sha256>/<file name>``, see :func:`worker_fmu_cache`) when absent. A task names its
FMUs by sha256 only, so the bytes cross the network once per worker, not once per run.

This module imports ``distributed``; :mod:`cosim.executors` imports it only for a Dask batch.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import uuid
from pathlib import Path
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from cosim.errors import CosimError
from cosim.executors import RunRecord, RunTask, run_task

__all__ = ["FmuCache", "cached_fmu", "run_on_dask_worker", "worker_fmu_cache"]


def worker_fmu_cache() -> Path:
    """Where a worker keeps FMUs received by content: ``$COSIM_WORKER_FMU_CACHE``, else the FMU
    build cache's ``by-sha256`` directory."""
    from cosim.fmu_build import cache_dir

    configured = os.environ.get("COSIM_WORKER_FMU_CACHE")
    return Path(configured) if configured else cache_dir() / "by-sha256"


def cached_fmu(sha256: str, filename: str, content: bytes | None = None) -> Path:
    """The worker's copy of an FMU, written atomically from ``content`` if absent.

    Raises
    ------
    CosimError
        If the bytes do not have the expected sha256, or the FMU is absent and no bytes are given.
    """
    target = worker_fmu_cache() / sha256 / filename
    if target.is_file():
        return target
    if content is None:
        raise CosimError(f"{filename} (sha256 {sha256}) is not in this worker's FMU cache {target.parent.parent}")
    found = hashlib.sha256(content).hexdigest()
    if found != sha256:
        raise CosimError(f"{filename}: received FMU bytes with sha256 {found}, expected {sha256}")
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{filename}.{os.getpid()}.{uuid.uuid4().hex[:8]}.partial")
    partial.write_bytes(content)
    os.replace(partial, target)
    return target


class FmuCache(WorkerPlugin):
    """A worker plugin that puts the FMUs of a batch into each worker's cache.

    Parameters
    ----------
    fmus
        sha256 -> (file name, bytes).
    """

    def __init__(self, fmus: dict[str, tuple[str, bytes]]) -> None:
        self.fmus = fmus

    def setup(self, worker: Any) -> None:
        for sha256, (filename, content) in self.fmus.items():
            cached_fmu(sha256, filename, content)


def run_on_dask_worker(task: RunTask, fmus: dict[str, tuple[str, str, str]]) -> RunRecord:
    """Run a task on a worker, with its FMUs from the worker's content-addressed cache.

    Parameters
    ----------
    task
        The task as prepared on the client (its FMU paths are the client's).
    fmus
        Role (``plant``, ``disturbance``) -> (sha256, file name, client path). The metadata
        names the client path, so that it does not depend on where the run ran.
    """
    try:
        local = {role: cached_fmu(sha, name) for role, (sha, name, _) in fmus.items()}
    except CosimError as error:
        return RunRecord(task.run_id, "failed", str(error))
    prepared = dataclasses.replace(task.prepared, plant_fmu=local["plant"], wave_fmu=local.get("disturbance"))
    record = run_task(RunTask(task.run_id, prepared))
    if record.metadata is not None:
        for role, (_, _, client_path) in fmus.items():
            if role in record.metadata.get("fmus", {}):
                record.metadata["fmus"][role]["path"] = client_path
    return record
