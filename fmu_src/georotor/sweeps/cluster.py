"""Where a sweep runs: a dask Client on a running scheduler, or on a LocalCluster of
single-threaded worker processes (the FMUs run in the host's Python and hold its lock, so
threads would not run in parallel)."""

from __future__ import annotations

import logging
import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from ..errors import GeorotorError


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Spawn worker processes with SIGINT ignored (they inherit it): a terminal's Ctrl-C goes
    to the whole process group, and only this process should handle it, cleanly."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextmanager
def _quiet_dask_logs(level: int = logging.ERROR) -> Iterator[None]:
    """The in-process scheduler's logs below ``level`` (e.g. INFO: comms closed while the
    cluster shuts down after Ctrl-C) off for the cluster's whole life, close included."""
    names = ["distributed"] + [n for n in logging.Logger.manager.loggerDict
                               if n.startswith("distributed.")]
    saved = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(max(level, saved[n]))
    try:
        yield
    finally:
        for n, lvl in saved.items():
            logging.getLogger(n).setLevel(lvl)


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None,
                n_tasks: int | None = None) -> Iterator[Any]:
    """A Client on a running scheduler, or on a LocalCluster of single-threaded processes
    that is closed (workers ended) when the block exits."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover
        raise GeorotorError("scheduler", "sweeps need dask.distributed: "
                            "pip install 'georotor[sweep]'") from None
    if scheduler is not None and workers is not None:
        raise GeorotorError("workers", "give either workers (a local cluster) or scheduler "
                            "(an existing one), not both")
    if scheduler is not None:
        client = Client(scheduler, timeout="30s")
        try:
            yield client
        finally:
            client.close()
        return
    n = workers if workers is not None else min(os.cpu_count() or 1, max(1, n_tasks or 1))
    if n < 1:
        raise GeorotorError("workers", f"must be >= 1, got {n}")
    # Our own cluster, our own messages: a point's failure is in its row, and what dask would
    # log on a loaded machine at shutdown (a heartbeat racing the scheduler's close) is noise.
    with _quiet_dask_logs(logging.CRITICAL):
        with _sigint_ignored():
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.CRITICAL)
        try:
            client = Client(cluster)
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()


@contextmanager
def client_scope(client: Any, workers: int | None, scheduler: str | None,
                  n: int) -> Iterator[Any]:
    if client is not None:
        yield client
    else:
        with dask_client(workers, scheduler, n) as c:
            yield c
