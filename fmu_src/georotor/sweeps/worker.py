"""The worker side of a sweep: one FMU instance per FMU and process, fmi2Reset between points.

A worker process keeps one extracted FMU and one instance per FMU (keyed by the FMU's SHA-256,
so a rebuilt FMU at the same path is never mistaken for the old one) and for each point does
fmi2SetupExperiment, sets the point's values as start values, initializes, takes the
communication steps of :class:`georotor.core.grid.Grid` up to t_end, terminates and calls
fmi2Reset, which restores every start value: points cannot leak into each other and a row is
the same whichever worker ran it, in whatever order. A point the FMU refuses becomes an error
row with the FMU's log message; the sweep goes on.
"""

from __future__ import annotations

import atexit
import itertools
import math
import os
import shutil
import tempfile
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..core.grid import Grid
from ..host import rig
from ..host.fmu import CosimError, FMUInstance
from .spec import DEFAULT_OUTPUTS
from .table import STATS, error_row, result_columns

try:  # dask is the "sweep" extra: only the plugin base class is needed at import time
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:  # pragma: no cover - without dask, sweep() says what to install
    _WorkerPlugin = object  # type: ignore[assignment,misc]

MAX_INSTANCES = 4  # FMUs kept instantiated per worker process
_NAMES = itertools.count()  # instance names, unique per process


class _Instance:
    """An extracted FMU and one instance, instantiated once, reset after every point."""

    def __init__(self, fmu_path: str) -> None:
        self.broken = False
        # running a point (set and read under _LOCK): clear_instances() then leaves the
        # instance to the point's thread to close after it, instead of freeing it under it
        self.busy = self.closing = False
        workdir = tempfile.mkdtemp(prefix="georotor_sweep_", dir=_scratch_dir())
        # unique per process: the FMU's messages are routed to their instance by this name
        try:
            self.fmu = FMUInstance(fmu_path, f"georotor-sweep-{next(_NAMES)}", unzipdir=workdir)
        except CosimError as e:
            shutil.rmtree(workdir, ignore_errors=True)
            raise RuntimeError(str(e)) from None
        self.md = self.fmu.md

    def _log_text(self) -> str:
        messages = self.fmu.messages
        return (" FMU log: " + " | ".join(messages)) if messages else ""

    def run(self, point: Mapping[str, Any], t_end: float, step: float,
            outputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """One point: set up, set start values, initialize, step to t_end, terminate, reset.
        Returns the communication points and the outputs there (rows: points)."""
        s = self.fmu
        s.log.clear()
        de = self.md.defaultExperiment
        t0 = float(de.startTime) if de is not None and de.startTime is not None else 0.0
        g = Grid(t0, t_end, step)
        vrs = [s.variables[name].valueReference for name in outputs]
        rec = np.zeros((g.n + 1, len(vrs)))
        try:
            s.call("setupExperiment", startTime=t0, stopTime=t_end)
            s.set_start_values(point)
            s.call("enterInitializationMode")
            s.call("exitInitializationMode")
            if vrs:
                rec[0] = s.get("Real", vrs)
            for k in range(g.n):
                t = g.point(k)
                s.call("doStep", currentCommunicationPoint=t,
                       communicationStepSize=g.point(k + 1) - t)
                if vrs:
                    rec[k + 1] = s.get("Real", vrs)
            s.call("terminate")
        finally:
            try:
                s.call("reset")  # back to "instantiated" with every start value restored
            except Exception:  # keep the point's own error; replace the instance next time
                self.broken = True
        return np.array(g.points()), rec

    def close(self) -> None:
        self.fmu.close()  # frees the instance and deletes the extracted files


def _scratch_dir() -> str | None:
    """The dask worker's own local directory (dask deletes it with the worker, also when a
    worker is ended mid-task, e.g. after Ctrl-C), or None (the system's temp) elsewhere."""
    try:
        from distributed import get_worker

        return get_worker().local_directory
    except (ImportError, ValueError):
        return None


# One cache per process: the worker's own module globals (threads_per_worker = 1).
_INSTANCES: OrderedDict[str, _Instance] = OrderedDict()
_LOCK = threading.Lock()


def _instance(digest: str, fmu: str, data: bytes | None) -> _Instance:
    inst = _INSTANCES.get(digest)
    if inst is not None:
        _INSTANCES.move_to_end(digest)
        return inst
    if data is not None:  # the scattered bytes: no shared file system needed
        d = tempfile.mkdtemp(prefix="georotor_fmu_", dir=_scratch_dir())
        path = os.path.join(d, os.path.basename(fmu) or "model.fmu")
        with open(path, "wb") as fh:
            fh.write(data)
        try:
            inst = _Instance(path)
        finally:
            shutil.rmtree(d, ignore_errors=True)
    else:
        inst = _Instance(fmu)
    _INSTANCES[digest] = inst
    while len(_INSTANCES) > MAX_INSTANCES:  # (closing evicted ones: not a core.cache.LRU)
        _INSTANCES.popitem(last=False)[1].close()
    return inst


def clear_instances() -> None:
    """Free every cached FMU instance of this process and delete its extracted files; one
    that is running a point (a worker closing after Ctrl-C cancelled its task, which dask
    does not stop) is closed by that point's thread when it ends: freeing it under the
    running point made its next call fail ("fmi2GetReal: instance ... was already freed")."""
    with _LOCK:
        while _INSTANCES:
            inst = _INSTANCES.popitem()[1]
            if inst.busy:
                inst.closing = True
            else:
                inst.close()


atexit.register(clear_instances)


class InstanceCachePlugin(_WorkerPlugin):
    """Frees the worker's FMU instances when the worker closes (registered by sweep())."""

    name = "georotor-fmu-instances"
    idempotent = True  # registered by every sweep; a worker keeps its instances across sweeps

    def teardown(self, worker: Any) -> None:
        clear_instances()


def summarize(t: np.ndarray, rec: np.ndarray, outputs: tuple[str, ...],
              stats: tuple[str, ...] = (), omega: float | None = None,
              t_steady: float | None = None) -> dict[str, float]:
    """The recorded columns of a point from its outputs ``rec`` (rows: the communication
    points t): max |value| of each output; ``rms``: the root mean square over every point;
    ``amplitude``: sqrt(a^2 + b^2) of the least-squares fit a cos(omega t) + b sin(omega t) + c
    over t >= t_steady (the steady harmonic at the forcing frequency, after the transient)."""
    out: dict[str, float] = {}
    for j, name in enumerate(outputs):
        out[f"max_abs_{name}"] = float(np.abs(rec[:, j]).max())
    if "rms" in stats:
        for j, name in enumerate(outputs):
            out[f"rms_{name}"] = float(np.sqrt(np.mean(rec[:, j] ** 2)))
    if "amplitude" in stats:
        sel = t >= (t_steady if t_steady is not None else 0.5 * (t[0] + t[-1]))
        ts = t[sel]
        basis = np.column_stack([np.cos(omega * ts), np.sin(omega * ts), np.ones_like(ts)])
        coef = np.linalg.lstsq(basis, rec[sel], rcond=None)[0]
        for j, name in enumerate(outputs):
            out[f"{STATS['amplitude']}_{name}"] = float(math.hypot(coef[0, j], coef[1, j]))
    return out


_BLAS_SET: list[int] = []  # the BLAS threads this worker process was given


def _worker_blas_threads(n: int | None) -> None:
    """A worker's BLAS threads, set for the process on its first point (threadpoolctl walks
    the loaded libraries: once, not per point)."""
    if n and _BLAS_SET != [n]:
        from ..host.console import set_blas_threads

        set_blas_threads(n)
        _BLAS_SET[:] = [n]


def run_point(point: Mapping[str, Any], fmu: str, digest: str, t_end: float, step: float,
              data: bytes | None = None, rig_run: bool = False,
              outputs: tuple[str, ...] = DEFAULT_OUTPUTS, stats: tuple[str, ...] = (),
              omega: float | None = None, t_steady: float | None = None,
              blas_threads: int | None = None) -> dict[str, Any]:
    """Run one point in this process (the task every worker runs); never raises for a bad
    point: its row carries the error. ``blas_threads``: this worker's BLAS threads (set once
    per worker process; None or 0 leaves them). ``data``: the FMU's bytes (else ``fmu`` is read);
    ``rig_run``: the point through the drive-coupled rig (georotor.host.rig); ``outputs``,
    ``stats``, ``t_steady``: what is recorded (:func:`summarize`) at the forcing frequency,
    the point's Omega or else ``omega`` (the FMU's start value)."""
    columns = result_columns(outputs, stats)
    _worker_blas_threads(blas_threads)
    t_start = time.perf_counter()
    try:
        if rig_run:
            t, rec = rig.sweep_point(fmu, dict(point), t_end, step, outputs)
        else:
            with _LOCK:
                inst = _instance(digest, fmu, data)
                inst.busy = True
            t_start = time.perf_counter()  # a point's cost, not the one-time instantiation
            try:
                t, rec = inst.run(point, t_end, step, outputs)
            except Exception as e:
                return error_row(f"{e}{inst._log_text()}", time.perf_counter() - t_start,
                                 columns)
            finally:
                with _LOCK:
                    inst.busy = False
                    if inst.broken and _INSTANCES.get(digest) is inst:
                        _INSTANCES.pop(digest)  # fmi2Reset failed: a fresh one next time
                    close = inst.broken or inst.closing
                if close:
                    inst.close()
        w = None if omega is None else float(point.get("Omega", omega))  # the point's own
        res: dict[str, Any] = summarize(t, rec, outputs, stats, w, t_steady)
    except Exception as e:
        return error_row(f"{type(e).__name__}: {e}", time.perf_counter() - t_start, columns)
    res.update(wall_s=time.perf_counter() - t_start, error="")
    return res
