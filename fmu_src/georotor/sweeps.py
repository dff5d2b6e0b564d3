"""Parameter sweeps of an FMU on dask.distributed: one fmpy run of the FMU per point.

``sweep(fmu, {"Omega": [...], "method": [...]}, t_end)`` runs every point of the product of
the value lists and returns a :class:`SweepTable`, one row per point in input order: the
point's parameters, ``max_abs_q1``, ``max_abs_q2``, ``max_energy`` (maxima over every
communication point, the start included), ``wall_s`` (the point's run, reset to terminate)
and ``error`` (empty, or why the point failed).

How a point runs: a worker process keeps one extracted FMU and one fmpy ``FMU2Slave``
instance per FMU (keyed by the FMU's SHA-256, so a rebuilt FMU at the same path is never
mistaken for the old one) and for each point does fmi2SetupExperiment, sets the point's values
as start values, initializes, takes fixed communication steps ``step`` (default: the FMU's
DefaultExperiment stepSize; a last shorter step if t_end is not a multiple) up to t_end,
terminates and calls fmi2Reset, which restores every start value, so points cannot leak into
each other and a row is the same whichever worker ran it, in whatever order. A point the FMU
refuses (fmi2Error, e.g. m = -1 or an unknown method) becomes an ``error`` row with the FMU's
log message; the sweep goes on.

Where it runs: a ``LocalCluster`` of ``workers`` processes with one thread each (pythonfmu
FMUs run in the host's Python and hold its GIL, so threads would not run in parallel), or
an existing scheduler at ``scheduler`` (its address). The FMU's bytes are scattered to the
workers, so remote workers need no shared file system, only georotor installed (the task
function is :func:`run_point` of this module).

Ctrl-C (KeyboardInterrupt) cancels what has not finished, closes the cluster and raises
:class:`SweepInterrupted`, whose ``table`` holds the rows that finished (in input order).
"""

from __future__ import annotations

import atexit
import csv
import hashlib
import itertools
import logging
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import cosim
from .cosim import convert_value
from .errors import GeorotorError

try:  # dask is the "sweep" extra: only the plugin base class is needed at import time
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:  # pragma: no cover - without dask, sweep() says what to install
    _WorkerPlugin = object  # type: ignore[assignment,misc]

RESULT_COLUMNS = ("max_abs_q1", "max_abs_q2", "max_energy", "wall_s", "error")
# (column, FMU variable, take |.|): the outputs recorded at every communication point
RECORDED = (("max_abs_q1", "q1", True), ("max_abs_q2", "q2", True),
            ("max_energy", "energy", False))
_MAX_INSTANCES = 4  # FMUs kept instantiated per worker process
_NAMES = itertools.count()  # instance names, unique per process


# --- the FMU's variables and value types ------------------------------------------------


@dataclass(frozen=True)
class Variable:
    """What a sweep needs of a modelDescription variable."""

    name: str
    type: str  # Real, Integer, Boolean, String (Enumeration is treated as Integer)
    causality: str
    start: Any


@dataclass(frozen=True)
class FMUInfo:
    path: str
    model_name: str
    variables: dict[str, Variable]  # the ones a sweep may set (start values)
    start_time: float
    stop_time: float | None
    step: float | None


def _settable(v: Any) -> bool:
    """Variables whose start value a master may set before initialization (FMI 2.0)."""
    return v.causality in ("parameter", "input") or (
        v.causality == "output" and getattr(v, "initial", None) == "exact")


def fmu_info(fmu: str | os.PathLike) -> FMUInfo:
    """Read the modelDescription: settable variables with their types, DefaultExperiment."""
    from fmpy import read_model_description

    path = os.path.abspath(os.fspath(fmu))
    if not os.path.isfile(path):
        raise GeorotorError("fmu", f"no such file: {path}")
    md = read_model_description(path)
    if md.coSimulation is None:
        raise GeorotorError("fmu", f"{path} is not a co-simulation FMU")
    variables = {}
    for v in md.modelVariables:
        if _settable(v):
            typ = "Integer" if v.type == "Enumeration" else v.type
            start = None if v.start is None else convert_value(typ, v.start, v.name)
            variables[v.name] = Variable(v.name, typ, v.causality, start)
    de = md.defaultExperiment
    start = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    stop = float(de.stopTime) if de is not None and de.stopTime is not None else None
    step = float(de.stepSize) if de is not None and de.stepSize is not None else None
    return FMUInfo(path, md.modelName, variables, start, stop, step)


def check_params(info: FMUInfo, params: Mapping[str, Sequence[Any]]) -> dict[str, list]:
    """The value lists converted to the variables' types; names the FMU lacks are an error."""
    unknown = [n for n in params if n not in info.variables]
    if unknown:
        raise GeorotorError(
            unknown[0], f"{info.model_name} has no settable variable {unknown[0]!r}; it has: "
            + ", ".join(info.variables))
    out = {}
    for name, values in params.items():
        vals = [values] if isinstance(values, (str, bytes)) else list(values)
        if not vals:
            raise GeorotorError(name, "needs at least one value")
        out[name] = [convert_value(info.variables[name].type, v, name) for v in vals]
    return out


def grid(params: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """The product of the value lists, the last name varying fastest."""
    names = list(params)
    return [dict(zip(names, combo)) for combo in itertools.product(*params.values())]


def communication_steps(t0: float, t_end: float, step: float) -> tuple[int, float]:
    """(number of full steps, length of a last shorter step or 0.0) to go from t0 to t_end.

    A remainder below 1e-9 steps is rounding, not a step (t_end = n * step in decimal)."""
    span = t_end - t0
    n = math.floor(span / step + 1e-9)
    rest = span - n * step
    return n, (rest if rest > 1e-9 * step else 0.0)


# --- the worker side: one instance per FMU and process, fmi2Reset between points -------


class _Instance:
    """An extracted FMU and one instance (georotor.cosim's FMU2Slave wrapper, which keeps the
    FMU's log messages), instantiated once, reset after every point."""

    def __init__(self, fmu_path: str) -> None:
        from fmpy import read_model_description

        self.md = read_model_description(fmu_path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.broken = False
        # unique per process: the FMU's messages are routed to their instance by this name
        name = f"georotor-sweep-{next(_NAMES)}"
        inst = cosim.Instance(name, Path(fmu_path), {}, self.vars, self.md)
        workdir = tempfile.mkdtemp(prefix="georotor_sweep_", dir=_scratch_dir())
        try:
            self.fmu = cosim._Slave(inst, unzipdir=workdir)
        except cosim.CosimError as e:
            shutil.rmtree(workdir, ignore_errors=True)
            raise RuntimeError(str(e)) from None
        self.slave = self.fmu.fmu
        self.recorded = [(col, self.vars[var].valueReference, absval)
                         for col, var, absval in RECORDED if var in self.vars]

    def _log_text(self) -> str:
        messages = self.fmu.messages
        return (" FMU log: " + " | ".join(messages)) if messages else ""

    def _set(self, name: str, value: Any) -> None:
        v = self.vars[name]
        self.fmu.set(cosim._KIND[v.type], [v.valueReference],
                     [cosim.convert_value(v.type, value, name)])

    def run(self, point: Mapping[str, Any], t_end: float, step: float) -> dict[str, Any]:
        """One point: set up, set start values, initialize, step to t_end, terminate, reset."""
        s = self.slave
        self.fmu.log.clear()
        de = self.md.defaultExperiment
        t0 = float(de.startTime) if de is not None and de.startTime is not None else 0.0
        n, last = communication_steps(t0, t_end, step)
        vrs = [vr for _, vr, _ in self.recorded]
        rec = np.zeros((n + 1 + (last > 0), len(vrs)))
        try:
            s.setupExperiment(startTime=t0, stopTime=t_end)
            for name, value in point.items():
                self._set(name, value)
            s.enterInitializationMode()
            s.exitInitializationMode()
            if vrs:
                rec[0] = s.getReal(vrs)
            t = t0
            for i in range(1, n + 1):
                s.doStep(currentCommunicationPoint=t, communicationStepSize=step)
                t += step  # the FMU's own clock advances the same way (no drift between them)
                if vrs:
                    rec[i] = s.getReal(vrs)
            if last > 0:
                s.doStep(currentCommunicationPoint=t, communicationStepSize=last)
                if vrs:
                    rec[-1] = s.getReal(vrs)
            s.terminate()
        finally:
            try:
                s.reset()  # back to "instantiated" with every start value restored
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
    while len(_INSTANCES) > _MAX_INSTANCES:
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


def _error_row(message: str, wall: float = math.nan) -> dict[str, Any]:
    row: dict[str, Any] = {col: math.nan for col, _, _ in RECORDED}
    row.update(wall_s=wall, error=message)
    return row


def run_point(point: Mapping[str, Any], fmu: str, digest: str, t_end: float, step: float,
              data: bytes | None = None, rig: bool = False) -> dict[str, Any]:
    """Run one point in this process (the task every worker runs); never raises for a bad
    point: its row carries the error. ``data``: the FMU's bytes (else ``fmu`` is read)."""
    t_start = time.perf_counter()
    try:
        if rig:
            res = dict(cosim.sweep_point(fmu, dict(point), t_end, step))
            res = {col: float(res.get(col, math.nan)) for col, _, _ in RECORDED}
        else:
            with _LOCK:
                inst = _instance(digest, fmu, data)
            t_start = time.perf_counter()  # a point's cost, not the one-time instantiation
            try:
                res = inst.run(point, t_end, step)
            except Exception as e:
                return _error_row(f"{e}{inst._log_text()}", time.perf_counter() - t_start)
            finally:
                if inst.broken:  # fmi2Reset failed: a fresh instance for the next point
                    with _LOCK:
                        _INSTANCES.pop(digest, None)
                    inst.close()
    except Exception as e:
        return _error_row(f"{type(e).__name__}: {e}", time.perf_counter() - t_start)
    res.update(wall_s=time.perf_counter() - t_start, error="")
    return res


# --- the result table -------------------------------------------------------------------


@dataclass
class SweepTable:
    """Rows of a sweep (dicts, in input order) with numpy columns: ``table["max_abs_q1"]``."""

    params: tuple[str, ...]
    rows: list[dict[str, Any]]
    total: int = 0  # points planned (len(rows) < total after an interrupt)
    interrupted: bool = False
    meta: dict[str, Any] = field(default_factory=dict)  # fmu, model, t0, t_end, step, starts

    @property
    def columns(self) -> tuple[str, ...]:
        return self.params + RESULT_COLUMNS

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows)

    def __getitem__(self, column: str) -> np.ndarray:
        if column not in self.columns:
            raise KeyError(f"no column {column!r}; columns: {', '.join(self.columns)}")
        values = [r[column] for r in self.rows]
        if column in RESULT_COLUMNS[:-1]:
            return np.array(values, dtype=float)
        return np.array(values, dtype=object if column == "error" else None)

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["error"]]

    def to_csv(self, path: str | os.PathLike) -> None:
        """One row per point: the parameters, the results; failed results are empty cells."""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for r in self.rows:
                w.writerow([_cell(r[c]) for c in self.columns])


def _cell(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))  # repr round-trips exactly
    return str(v)


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; ``table`` has the points that finished."""

    def __init__(self, table: SweepTable) -> None:
        super().__init__(f"sweep interrupted: {len(table)} of {table.total} points finished")
        self.table = table


# --- progress and the cluster ---------------------------------------------------------


class _Progress:
    """``\\r[#####     ] 12/41  1 failed  3.2 s`` on stderr (a line per 10 % if not a tty)."""

    def __init__(self, total: int, enabled: bool = True, width: int = 30) -> None:
        self.total, self.enabled, self.width = total, enabled, width
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self._last_decile = -1
        self._show()

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += bool(failed)
        self._show()

    def _show(self) -> None:
        if not self.enabled:
            return
        frac = self.done / self.total if self.total else 1.0
        decile = int(frac * 10)
        if not self.tty and decile == self._last_decile and self.done != self.total:
            return
        self._last_decile = decile
        bar = "#" * int(round(frac * self.width))
        fail = f"  {self.failed} failed" if self.failed else ""
        text = (f"[{bar:<{self.width}}] {self.done}/{self.total}{fail}  "
                f"{time.perf_counter() - self.t0:.1f} s")
        sys.stderr.write(("\r" + text) if self.tty else (text + "\n"))
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")
            sys.stderr.flush()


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


# --- the sweep ------------------------------------------------------------------------


def sweep(
    fmu: str | os.PathLike,
    params: Mapping[str, Sequence[Any]],
    t_end: float,
    step: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    rig: bool = False,
    progress: bool = True,
    client: Any = None,
) -> SweepTable:
    """Run every point of the product of ``params`` (name -> values) through the FMU.

    ``step``: communication step (default the FMU's DefaultExperiment stepSize). ``workers``:
    processes of a LocalCluster (default min(cores, points)); ``scheduler``: the address of a
    running dask scheduler instead; ``client``: an existing dask Client (neither is started).
    ``rig``: each point through the drive-coupled rig, UnbalanceForcing.fmu (next to ``fmu``,
    on a file system the workers share) -> ``fmu`` (:func:`georotor.cosim.sweep_point`).
    Returns the rows in input order; raises :class:`SweepInterrupted` on Ctrl-C.
    """
    info = fmu_info(fmu)
    typed = check_params(info, params)
    points = grid(typed)
    step = info.step if step is None else step
    if step is None or not (math.isfinite(step) and step > 0.0):
        raise GeorotorError("step", f"must be finite and > 0 (the FMU has no DefaultExperiment "
                            f"stepSize to default to), got {step}")
    if not (math.isfinite(t_end) and t_end > info.start_time):
        raise GeorotorError("t_end", f"must be finite and > the start time "
                            f"{info.start_time:g}, got {t_end}")
    forcing = Path(info.path).with_name("UnbalanceForcing.fmu")
    if rig and not forcing.is_file():  # fail before starting a cluster
        raise GeorotorError("rig", f"the rig needs {forcing} next to the rotor FMU")
    with open(info.path, "rb") as fh:
        data = fh.read()
    digest = hashlib.sha256(data).hexdigest()
    meta = {"fmu": info.path, "model": info.model_name, "t0": info.start_time,
            "t_end": float(t_end), "step": float(step), "rig": rig,
            "starts": {n: v.start for n, v in info.variables.items()},
            "types": {n: info.variables[n].type for n in typed}}
    results: list[dict[str, Any] | None] = [None] * len(points)

    def table(interrupted: bool = False) -> SweepTable:
        rows = [{**p, **r} for p, r in zip(points, results) if r is not None]
        return SweepTable(tuple(typed), rows, len(points), interrupted, meta)

    if not points:
        return table()
    futures: list[Any] = []
    with _client_scope(client, workers, scheduler, len(points)) as cl:
        bar = _Progress(len(points), progress)
        try:
            from distributed import as_completed

            if not rig:
                cl.register_plugin(InstanceCachePlugin(), name=InstanceCachePlugin.name)
            # the FMU goes to every worker once (no shared file system needed)
            shipped = cl.scatter(data, broadcast=True, hash=False)
            token = uuid.uuid4().hex[:12]
            futures = cl.map(run_point, points,
                             key=[f"georotor-point-{token}-{i}" for i in range(len(points))],
                             fmu=info.path, digest=digest, t_end=float(t_end),
                             step=float(step), data=shipped, rig=rig, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                i = index[fut.key]
                results[i] = _result(fut)
                bar.update(bool(results[i]["error"]))
        except KeyboardInterrupt:
            bar.close()
            if futures:
                cl.cancel(futures)
            for i, fut in enumerate(futures):  # finished but not yet collected: keep them
                if results[i] is None and fut.status == "finished":
                    results[i] = _result(fut)
            raise SweepInterrupted(table(interrupted=True)) from None
        bar.close()
        cl.cancel([shipped])
    return table()


def _result(fut: Any) -> dict[str, Any]:
    try:
        return fut.result()
    except Exception as e:  # a lost worker or the like: that point failed, not the sweep
        return _error_row(f"{type(e).__name__}: {e}")


@contextmanager
def _client_scope(client: Any, workers: int | None, scheduler: str | None,
                  n: int) -> Iterator[Any]:
    if client is not None:
        yield client
    else:
        with dask_client(workers, scheduler, n) as c:
            yield c


# --- the picture ----------------------------------------------------------------------


def jeffcott_exact_peak(values: Mapping[str, Any], t: np.ndarray) -> float | None:
    """max |q1| of the exact solution on the grid t for a JeffcottRotor point (None when the
    run is driven by inputs: then the FMU's forcing is not the internal unbalance)."""
    from .exact import exact_solution
    from .forcing import unbalance
    from .systems import jeffcott

    if values.get("drive") or any(values.get(n) for n in ("F1", "F2")):
        return None
    try:
        r = jeffcott(values["m"], values["k"], values["c"])
    except GeorotorError:
        return None
    f = unbalance(4, (2, 3), values["epsilon"], values["Omega"])
    x0 = np.array([values[n] for n in ("q1", "q2", "p1", "p2")], float)
    return float(np.abs(exact_solution(r, f, x0, t)[:, 0]).max())


# model name -> (the variables the exact peak depends on, the function of their values and
# the output grid giving the exact peak |q1| or None); the names key a cache, so the exact
# run of a point is done once for all methods
EXACT_PEAKS: dict[str, tuple[tuple[str, ...], Callable[[Mapping[str, Any], np.ndarray],
                                                        float | None]]] = {
    "JeffcottRotor": (("m", "k", "c", "Omega", "epsilon", "q1", "q2", "p1", "p2", "drive",
                       "F1", "F2"), jeffcott_exact_peak),
}


def output_grid(t0: float, t_end: float, step: float) -> np.ndarray:
    """The communication points of a run, accumulated as the FMU's clock is."""
    n, last = communication_steps(t0, t_end, step)
    t = t0 + np.cumsum(np.concatenate([[0.0], np.full(n, step)]))
    return np.append(t, t[-1] + last) if last > 0 else t


def plot_sweep(table: SweepTable, out_png: str | os.PathLike, exact: bool = True) -> None:
    """Peak |q1| against the first swept parameter, one curve per combination of the other
    swept parameters (e.g. per method), with the exact curve where the model has one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    meta = table.meta
    params = list(table.params)
    varying = [p for p in params if len({_key(r[p]) for r in table.rows}) > 1] or params[:1]
    xname, others = varying[0], varying[1:]
    xs_all = list(dict.fromkeys(_key(r[xname]) for r in table.rows))
    numeric = meta.get("types", {}).get(xname) in ("Real", "Integer")
    pos = {x: (float(x) if numeric else i) for i, x in enumerate(xs_all)}
    groups: dict[tuple, list[dict]] = {}
    for r in table.rows:
        groups.setdefault(tuple(_key(r[p]) for p in others), []).append(r)
    fig, ax = plt.subplots(figsize=(10, 6))
    entry = EXACT_PEAKS.get(meta.get("model", "")) if exact and not meta.get("rig") else None
    depends, exact_fn = entry if entry is not None else ((), None)
    t = output_grid(meta["t0"], meta["t_end"], meta["step"]) if exact_fn else None
    exact_cache: dict[tuple, float | None] = {}
    exact_curves: dict[tuple, tuple[list, list]] = {}
    for gkey, rows in groups.items():
        rows = sorted(rows, key=lambda r: pos[_key(r[xname])])
        x = [pos[_key(r[xname])] for r in rows]
        y = [r["max_abs_q1"] for r in rows]
        label = ", ".join(f"{p}={v}" for p, v in zip(others, gkey)) or "FMU"
        if all(r["error"] for r in rows):
            continue  # nothing to draw (every point of the curve failed)
        ax.plot(x, y, marker="o", ms=3, lw=1.2, label=label)
        if exact_fn is not None:
            ey = []
            for r in rows:
                values = {**meta["starts"], **{p: r[p] for p in params}}
                k = tuple(_key(values.get(n)) for n in depends)
                if k not in exact_cache:
                    exact_cache[k] = exact_fn(values, t)
                ey.append(math.nan if exact_cache[k] is None else exact_cache[k])
            if not all(math.isnan(v) for v in ey):
                exact_curves.setdefault((tuple(x), tuple(ey)), (x, ey))
    for j, (x, ey) in enumerate(exact_curves.values()):
        ax.plot(x, ey, color="k", lw=2.0, zorder=0, alpha=0.8,
                label="exact" if j == 0 else None)
    y_all = np.array([r["max_abs_q1"] for r in table.rows], float)
    good = y_all[np.isfinite(y_all) & (y_all > 0)]
    if good.size and good.max() > 20 * good.min():
        ax.set_yscale("log")
    if not numeric:
        ax.set_xticks(range(len(xs_all)), [str(x) for x in xs_all])
    ax.set_xlabel(xname)
    ax.set_ylabel("peak |q1| over the run")
    nfail = len(table.failed)
    title = (f"{meta.get('model', 'FMU')}: sweep of {len(table)} points, "
             f"t_end = {meta['t_end']:g}, step = {meta['step']:g}")
    if nfail:
        title += f" ({nfail} failed, not drawn)"
    if table.interrupted:
        title += f" (interrupted: {len(table)} of {table.total})"
    fixed = [p for p in params if p not in varying and table.rows]
    if fixed:
        title += "\n" + ", ".join(f"{p} = {table.rows[0][p]}" for p in fixed)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)


def _key(v: Any) -> Any:
    """A hashable, plain form of a value (numpy scalars to Python)."""
    return v.item() if isinstance(v, np.generic) else v
