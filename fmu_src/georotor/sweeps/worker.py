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
from .table import RECORDED, error_row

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
        workdir = tempfile.mkdtemp(prefix="georotor_sweep_", dir=_scratch_dir())
        # unique per process: the FMU's messages are routed to their instance by this name
        try:
            self.fmu = FMUInstance(fmu_path, f"georotor-sweep-{next(_NAMES)}", unzipdir=workdir)
        except CosimError as e:
            shutil.rmtree(workdir, ignore_errors=True)
            raise RuntimeError(str(e)) from None
        self.md = self.fmu.md
        self.recorded = [(col, self.fmu.variables[var].valueReference, absval)
                         for col, var, absval in RECORDED if var in self.fmu.variables]

    def _log_text(self) -> str:
        messages = self.fmu.messages
        return (" FMU log: " + " | ".join(messages)) if messages else ""

    def run(self, point: Mapping[str, Any], t_end: float, step: float) -> dict[str, Any]:
        """One point: set up, set start values, initialize, step to t_end, terminate, reset."""
        s = self.fmu
        s.log.clear()
        de = self.md.defaultExperiment
        t0 = float(de.startTime) if de is not None and de.startTime is not None else 0.0
        g = Grid(t0, t_end, step)
        vrs = [vr for _, vr, _ in self.recorded]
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
        out: dict[str, Any] = {col: math.nan for col, _, _ in RECORDED}
        for j, (col, _, absval) in enumerate(self.recorded):
            x = np.abs(rec[:, j]) if absval else rec[:, j]
            out[col] = float(x.max())
        return out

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
    """Free every cached FMU instance of this process and delete its extracted files."""
    with _LOCK:
        while _INSTANCES:
            _INSTANCES.popitem()[1].close()


atexit.register(clear_instances)


class InstanceCachePlugin(_WorkerPlugin):
    """Frees the worker's FMU instances when the worker closes (registered by sweep())."""

    name = "georotor-fmu-instances"
    idempotent = True  # registered by every sweep; a worker keeps its instances across sweeps

    def teardown(self, worker: Any) -> None:
        clear_instances()


def run_point(point: Mapping[str, Any], fmu: str, digest: str, t_end: float, step: float,
              data: bytes | None = None, rig_run: bool = False) -> dict[str, Any]:
    """Run one point in this process (the task every worker runs); never raises for a bad
    point: its row carries the error. ``data``: the FMU's bytes (else ``fmu`` is read);
    ``rig_run``: the point through the drive-coupled rig (georotor.host.rig)."""
    t_start = time.perf_counter()
    try:
        if rig_run:
            res = dict(rig.sweep_point(fmu, dict(point), t_end, step))
            res = {col: float(res.get(col, math.nan)) for col, _, _ in RECORDED}
        else:
            with _LOCK:
                inst = _instance(digest, fmu, data)
            t_start = time.perf_counter()  # a point's cost, not the one-time instantiation
            try:
                res = inst.run(point, t_end, step)
            except Exception as e:
                return error_row(f"{e}{inst._log_text()}", time.perf_counter() - t_start)
            finally:
                if inst.broken:  # fmi2Reset failed: a fresh instance for the next point
                    with _LOCK:
                        _INSTANCES.pop(digest, None)
                    inst.close()
    except Exception as e:
        return error_row(f"{type(e).__name__}: {e}", time.perf_counter() - t_start)
    res.update(wall_s=time.perf_counter() - t_start, error="")
    return res
