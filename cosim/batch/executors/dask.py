"""The Dask executor: runs on a ``dask.distributed`` cluster, FMUs and controller files sent by content.

Workers need no shared filesystem: the client reads each distinct file a run needs (the plant and
wave FMUs, a controller FMU, a controller's factory ``.py`` file) once and sends its bytes, keyed
by sha256, in a worker plugin (:class:`FmuCache`), so that workers started later get them too; a
worker writes them into its cache (``<fmu cache>/by-sha256/<sha256>/<file>``) if absent and points
the prepared run at that copy. A factory given as ``module:NAME`` must be importable on the
workers. Results (CSV text and metadata) come back to the client; the metadata names the client's
paths, so it does not depend on where a run ran.

On the worker, each run goes to a worker process of the worker's own (a one-process
:class:`~cosim.batch.executors.local.LocalPool` per worker thread), as on the local pool: an FMU
that crashes kills that process, not the Dask worker, so the run is failed at once with the
signal (no scheduler retries, which an existing cluster's ``allowed-failures`` would otherwise
make, each killing a worker), and a run past its time limit is stopped, or killed, the same way
as locally.

An existing scheduler must answer within a time limit (:data:`CONNECT_TIMEOUT`, ``cosim batch
--connect-timeout``): its address is checked first, then asked who it is before the client
connects, since a server that accepts and never answers would otherwise hold ``cosim batch``
forever, and one that answers in another protocol (HTTP, random bytes) makes Dask's reader
allocate what the bytes declare. Either is bad input, refused before anything is written.

This module imports ``distributed``; import it only for a Dask batch.
"""

from __future__ import annotations

import asyncio
import dataclasses
import hashlib
import logging
import multiprocessing.util
import os
import threading
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from cosim.batch.executors import RunRecord, RunTask
from cosim.errors import CosimError, InputError
from cosim.files import atomic_write

__all__ = [
    "CONNECT_TIMEOUT",
    "DaskExecutor",
    "FmuCache",
    "ask_scheduler",
    "cached_fmu",
    "check_scheduler_address",
    "run_on_dask_worker",
    "worker_fmu_cache",
]

#: Seconds an existing scheduler has to answer (``cosim batch --connect-timeout``).
CONNECT_TIMEOUT = 10.0

_EXAMPLE = "an address such as tcp://host:8786"


def worker_fmu_cache() -> Path:
    """Where a worker keeps FMUs received by content: ``$COSIM_WORKER_FMU_CACHE``, else the FMU
    build cache's ``by-sha256`` directory."""
    from cosim.cache import cache_dir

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
    atomic_write(target, content, unique=True)  # unique: a worker's threads share one pid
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


_pools = threading.local()


def _worker_pool() -> Any:
    """This worker thread's own process to run in, started on first use and replaced when a run
    kills it (threads of one worker run tasks at once, each needs its own)."""
    if getattr(_pools, "pool", None) is None:
        from cosim.batch.executors.local import LocalPool

        _pools.pool = LocalPool(workers=1)
        # The Dask worker ends without closing it: stop its process and remove its scratch folder
        # then (a worker killed outright still leaves the folder, in the temporary directory).
        multiprocessing.util.Finalize(None, _pools.pool.terminate, exitpriority=10)
    return _pools.pool


def run_on_dask_worker(task: RunTask, fmus: dict[str, tuple[str, str, str]]) -> RunRecord:
    """Run a task on a worker, with its FMUs from the worker's content-addressed cache.

    Parameters
    ----------
    task
        The task as prepared on the client (its FMU paths are the client's).
    fmus
        Role (``plant``, ``disturbance``, ``controller`` for a controller FMU, ``factory`` for a
        controller's ``.py`` file) -> (sha256, file name, client path). The metadata names the
        client path, so that it does not depend on where the run ran.
    """
    from cosim.sim.prepare import FmuController, PythonController

    try:
        local = {role: cached_fmu(sha, name) for role, (sha, name, _) in fmus.items()}
    except CosimError as error:
        return RunRecord(task.run_id, "failed", str(error))
    waves, plugin = task.prepared.waves, task.prepared.plugin
    if isinstance(plugin, FmuController) and "controller" in local:
        plugin = dataclasses.replace(plugin, fmu=plugin.fmu.relocated(local["controller"]))
    elif isinstance(plugin, PythonController) and "factory" in local:
        plugin = dataclasses.replace(plugin, factory=dataclasses.replace(plugin.factory, path=local["factory"]))
    prepared = dataclasses.replace(
        task.prepared,
        plant=task.prepared.plant.relocated(local["plant"]),
        waves=None if waves is None else waves.relocated(local["disturbance"]),
        plugin=plugin,
    )
    (record,) = _worker_pool().map_unordered([RunTask(task.run_id, prepared, task.timeout)])
    if record.metadata is not None:
        for role, (_, _, client_path) in fmus.items():
            if role in record.metadata.get("fmus", {}):
                record.metadata["fmus"][role]["path"] = client_path
        controller = record.metadata.get("controller", {})
        if "factory" in fmus and controller.get("file") is not None:
            controller["file"] = fmus["factory"][2]
        if "controller" in fmus and controller.get("fmu") is not None:
            controller["fmu"] = fmus["controller"][2]
    return record


def check_scheduler_address(address: str) -> None:
    """Refuse an address no scheduler can have: empty, of an unknown scheme, without a port or
    with one outside 1..65535.

    Raises
    ------
    InputError
        Naming ``--scheduler`` and what was expected.
    """
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    option = f"--scheduler {address}"
    if not address.strip():
        raise InputError(f"--scheduler: expected {_EXAMPLE} but found {address!r}")
    try:
        scheme, location = parse_address(address)
        get_backend(scheme)
        if scheme == "inproc":
            raise ValueError("an in-process address names no scheduler outside this process")
        host, port = parse_host_port(location)
    except ValueError as error:
        raise InputError(f"{option}: expected {_EXAMPLE} ({error})") from None
    if not host:
        raise InputError(f"{option}: expected {_EXAMPLE}, found no host")
    if not 1 <= port <= 65535:
        raise InputError(f"{option}: the port {port} is outside 1..65535; expected {_EXAMPLE}")


async def _identity(address: str, *, timeout: float) -> Any:
    from distributed import rpc
    from distributed.security import Security

    connection_args = Security().get_connection_args("client")  # as the client will connect (tls:// too)
    async with rpc(address, timeout=timeout, connection_args=connection_args) as server:
        return await server.identity()


def ask_scheduler(address: str, *, timeout: float) -> None:
    """Ask the server at ``address`` who it is, waiting at most ``timeout`` seconds in all.

    Dask's own connection times out only while the socket connects; its handshake then waits for
    as long as the server keeps silent. Here the whole exchange has the one time limit.

    Raises
    ------
    InputError
        No answer in time, no connection, an answer that is not Dask's protocol, or one from
        something other than a scheduler (a worker's address).
    """
    option = f"--scheduler {address}"
    try:
        reply = asyncio.run(asyncio.wait_for(_identity(address, timeout=timeout), timeout))
    except TimeoutError:  # before OSError: it is one
        raise InputError(
            f"{option}: no answer within {timeout:g} s (--connect-timeout); expected a Dask scheduler listening there"
        ) from None
    except OSError as error:
        raise InputError(f"{option}: cannot connect within {timeout:g} s ({error})") from None
    except Exception as error:  # what Dask's reader makes of foreign bytes: MemoryError, ValueError, ...
        raise InputError(
            f"{option}: the server there does not speak the Dask protocol ({type(error).__name__}: {error}); "
            "expected the address of a dask.distributed scheduler"
        ) from None
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise InputError(f"{option}: the server there is a Dask {kind or 'server'}, not a scheduler; expected the scheduler's address")


class DaskExecutor:
    """Runs on a ``dask.distributed`` cluster: an existing one, or a LocalCluster to try it out.

    Parameters
    ----------
    scheduler
        Address of an existing scheduler (``tcp://host:8786``).
    local_workers
        Otherwise, start a LocalCluster of this many worker processes, one thread each.
    connect_timeout
        Seconds the scheduler has to answer (:func:`ask_scheduler`).
    """

    writes_files = False  # workers may not share the client's disk: results come back to be written

    def __init__(self, *, scheduler: str | None = None, local_workers: int | None = None, connect_timeout: float = CONNECT_TIMEOUT) -> None:
        if (scheduler is None) == (local_workers is None):
            raise ValueError("DaskExecutor: give exactly one of scheduler or local_workers")
        if local_workers is not None and local_workers < 1:
            raise ValueError(f"local_workers: expected a number >= 1 but found {local_workers}")
        if not connect_timeout > 0:
            raise ValueError(f"connect_timeout: expected a number > 0 but found {connect_timeout}")
        self.scheduler = scheduler
        self.local_workers = local_workers
        self.connect_timeout = connect_timeout
        self.client: Any = None
        self._cluster: Any = None

    def describe(self) -> str:
        if self.client is None:
            return "Dask (not connected)"
        workers = len(self.client.scheduler_info().get("workers", {}))
        where = self.scheduler or "LocalCluster"
        return f"Dask {where}, {workers} worker{'s' if workers != 1 else ''}"

    def __enter__(self) -> DaskExecutor:
        import dask  # importable: this module imports distributed, which needs it
        from distributed import Client, LocalCluster

        # Dask logs every worker start and loss, and a task lost with a worker as an error; a
        # run's death is in its record, so Dask's lines show only on request (cosim -v).
        if logging.getLogger().getEffectiveLevel() > logging.INFO:
            logging.getLogger("distributed").setLevel(logging.CRITICAL)
        if self.scheduler is not None:
            check_scheduler_address(self.scheduler)
            ask_scheduler(self.scheduler, timeout=self.connect_timeout)
            try:
                self.client = Client(self.scheduler, timeout=f"{self.connect_timeout}s")
            except (OSError, TimeoutError) as error:
                raise InputError(f"--scheduler {self.scheduler}: cannot connect: {error}") from None
            return self
        # One task per worker thread, none queued behind it, and a lost worker's runs failed,
        # not retried (runs crash in processes of their own, so a lost worker is not a run's
        # doing). Dask's statistical profiler samples the task thread every 10 ms; off, a run is
        # 15 % faster.
        settings = {
            "distributed.scheduler.allowed-failures": 0,
            "distributed.scheduler.worker-saturation": 1.0,
            "distributed.worker.profile.enabled": False,
        }
        with dask.config.set(settings):
            self._cluster = LocalCluster(
                n_workers=self.local_workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
        self.client = Client(self._cluster)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
        self.client = self._cluster = None

    def _fmu_refs(self, tasks: Sequence[RunTask]) -> tuple[list[dict[str, tuple[str, str, str]]], dict[str, tuple[str, bytes]]]:
        """Each task's FMUs by (sha256, file name, client path), and the bytes of each distinct one."""
        from cosim.sim.prepare import FmuController, PythonController

        refs, blobs = [], {}
        for task in tasks:
            fmus: dict[str, tuple[str, str, str]] = {}
            files: list[tuple[str, str, Path]] = []  # role, sha256, path
            for role, ref in (("plant", task.prepared.plant), ("disturbance", task.prepared.waves)):
                if ref is not None:
                    files.append((role, ref.sha256, ref.path))
            plugin = task.prepared.plugin
            if isinstance(plugin, FmuController):
                files.append(("controller", plugin.fmu.sha256, plugin.fmu.path))
            elif isinstance(plugin, PythonController) and plugin.factory.path is not None:
                files.append(("factory", plugin.factory.sha256, plugin.factory.path))
            for role, sha256, path in files:
                if sha256 not in blobs:  # each distinct file is read once
                    blobs[sha256] = (path.name, path.read_bytes())
                fmus[role] = (sha256, path.name, str(path))
            refs.append(fmus)
        return refs, blobs

    def map_unordered(self, tasks: Sequence[RunTask]) -> Iterator[RunRecord]:
        """Submit every task, yielding records as they finish."""
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        client = self.client
        refs, blobs = self._fmu_refs(tasks)
        plugin = "cosim-fmus-" + hashlib.sha256("".join(sorted(blobs)).encode()).hexdigest()[:16]
        client.register_plugin(FmuCache(blobs), name=plugin)

        def submit(task: RunTask, fmus: dict[str, tuple[str, str, str]]) -> Any:
            key = f"cosim-run-{task.run_id}-{uuid.uuid4().hex[:8]}"
            return client.submit(run_on_dask_worker, task, fmus, key=key)

        futures = {submit(t, f): t for t, f in zip(tasks, refs)}
        try:
            for future in as_completed(list(futures)):
                task = futures.pop(future)
                try:
                    record = future.result()
                except KilledWorker as error:  # the Dask worker itself was lost (a crashing run kills only its own process)
                    where = getattr(error.last_worker, "address", "a Dask worker")
                    record = RunRecord(task.run_id, "failed", f"Dask worker {where} lost while running it (its log says why)")
                except Exception as error:
                    record = RunRecord(task.run_id, "failed", f"{type(error).__name__}: {error}")
                future.release()
                yield record
        finally:
            if futures:
                client.cancel(list(futures))
            try:
                client.unregister_worker_plugin(plugin)
            except Exception:
                pass
