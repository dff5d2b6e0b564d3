"""Parameter sweeps of an FMU on dask.distributed: one fmpy run of the FMU per point.

``sweep(fmu, {"Omega": [...], "method": [...]}, t_end)`` runs every point of the product of the
value lists (:mod:`.spec`; with ``refine``, also points near each method's omega_h,
:mod:`.refine`) on worker processes (:mod:`.worker`, :mod:`.cluster`) and returns a
:class:`~.table.SweepTable`, one row per point in input order: the point's parameters,
``max_abs_<output>`` for each recorded output (by default q1, q2 and energy where the FMU has
them, otherwise all its Real outputs), ``rms_<output>`` / ``amp_<output>`` for the chosen
statistics, ``wall_s`` (the point's run, reset to terminate) and ``error`` (empty, or why the
point failed).

The FMU's bytes are scattered to the workers, so remote workers need no shared file system,
only georotor installed (the task function is :func:`georotor.sweeps.worker.run_point`).
``on_row(index, row)`` sees each row as soon as it is in (the command line appends it to the
CSV, so a crash keeps it). Ctrl-C (KeyboardInterrupt) cancels what has not finished, closes
the cluster and raises :class:`~.table.SweepInterrupted`, whose ``table`` holds the rows that
finished; a scheduler that stops answering (a heartbeat every HEARTBEAT s, each call bounded
by ``timeout``) raises :class:`SweepLost` with the same.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import GeorotorError
from ..host.console import BLAS_THREADS
from ..host.interrupt import fired as interrupt_fired
from ..host.interrupt import first_interrupt_only
from ..host.progress import Progress
from .cluster import SCHEDULER_TIMEOUT, alive, bounded, check_timeout, client_scope
from .refine import resonance_points
from .spec import MAX_POINTS, check_params, check_size, choose_outputs, fmu_info, grid, grid_size
from .table import STATS, SweepInterrupted, SweepTable, error_row, result_columns
from .worker import InstanceCachePlugin, run_point

HEARTBEAT = 10.0  # s between checks that the scheduler still answers while points run
POLL = 0.05  # s between looks for finished points
# The most communication steps a point takes: a point keeps every communication point's
# outputs in memory for its statistics ((n + 1) x outputs doubles in every worker at once:
# 80 MB an output at 1e7 steps), and each step is at least one fmi2DoStep and one fmi2Get.
MAX_STEPS = 10_000_000


class SweepLost(GeorotorError):
    """The scheduler stopped answering during a sweep; ``table`` has the rows that finished."""

    def __init__(self, message: str, table: SweepTable) -> None:
        super().__init__("scheduler", message)
        self.table = table


def check_steps(t0: float, t_end: float, step: float,
                names: tuple[str, str] = ("t_end", "step")) -> int:
    """The number of communication steps from t0 to t_end, at most MAX_STEPS (else
    GeorotorError naming both ``names``: the stop time and the step)."""
    n = (t_end - t0) / step
    if not n <= MAX_STEPS:
        raise GeorotorError(f"{names[0]} / {names[1]}", f"({t_end:g} - {t0:g}) s / {step:g} s "
                            f"is {n:.3g} communication steps a point, more than {MAX_STEPS} "
                            "(each keeps the outputs in the worker's memory): give a longer "
                            f"{names[1]} or a shorter {names[0]}")
    return max(1, math.ceil(n))


def check_stat_names(stats: Sequence[str]) -> tuple[str, ...]:
    """The statistics as a tuple, each a known one (else GeorotorError naming --stat)."""
    bad = [s for s in stats if s not in STATS]
    if bad:
        raise GeorotorError("--stat", f"unknown statistic {bad[0]!r}; known: {', '.join(STATS)}")
    return tuple(stats)


def check_stats(stats: Sequence[str], info: Any, points: list[dict[str, Any]], t0: float,
                t_end: float, step: float, t_steady: float | None) -> float | None:
    """Validate the statistics; for ``amplitude`` return the default forcing frequency (the
    FMU's Omega start value) after checking every point's Omega against the step (below
    Nyquist, pi/step) and the steady window (at least one period)."""
    check_stat_names(stats)
    if "amplitude" not in stats:
        return None
    var = info.variables.get("Omega")
    if var is None or var.type != "Real":
        raise GeorotorError("--stat", "amplitude is the harmonic at the forcing frequency, "
                            f"the parameter Omega, which {info.model_name} does not have")
    ts = 0.5 * (t0 + t_end) if t_steady is None else float(t_steady)
    if not (math.isfinite(ts) and t0 <= ts < t_end):
        raise GeorotorError("--steady-from", f"must be in [{t0:g}, {t_end:g}), got {ts:g}")
    for p in points:
        w = float(p.get("Omega", var.start))
        if not (math.isfinite(w) and w > 0):
            raise GeorotorError("--stat", f"amplitude needs Omega > 0, got {w:g}")
        if step * w >= math.pi:
            raise GeorotorError("--stat", f"amplitude at Omega = {w:g} rad/s needs a step "
                                f"below pi/Omega = {math.pi / w:.4g} s (Nyquist), got {step:g}")
        if (t_end - ts) * w < 2 * math.pi:
            raise GeorotorError("--stat", f"amplitude at Omega = {w:g} rad/s needs a steady "
                                f"window of at least one period, {2 * math.pi / w:.4g} s; "
                                f"it is {t_end - ts:.4g} s")
    return float(var.start)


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
    outputs: Sequence[str] | None = None,
    stats: Sequence[str] = (),
    t_steady: float | None = None,
    refine: bool = False,
    max_points: int = MAX_POINTS,
    on_row: Callable[[int, dict[str, Any]], None] | None = None,
    timeout: float = SCHEDULER_TIMEOUT,
    blas_threads: int | None = BLAS_THREADS,
) -> SweepTable:
    """Run every point of the product of ``params`` (name -> values) through the FMU.

    ``step``: communication step (default the FMU's DefaultExperiment stepSize). ``workers``:
    processes of a LocalCluster (default min(cores, points)); ``scheduler``: the address of a
    running dask scheduler instead; ``client``: an existing dask Client (neither is started).
    ``rig``: each point through the drive-coupled rig, UnbalanceForcing.fmu (next to ``fmu``,
    on a file system the workers share) -> ``fmu`` (:func:`georotor.host.rig.sweep_point`).
    ``outputs``: the FMU outputs recorded (module doc); ``stats``: "rms" and/or "amplitude"
    (over t >= ``t_steady``, default the run's second half); ``refine``: add points near each
    method's omega_h (:mod:`.refine`); at most ``max_points`` points (MAX_POINTS' reason);
    ``blas_threads``: each worker's BLAS threads (georotor.host.console.BLAS_THREADS' reason;
    None or 0 leaves the workers' own).
    Returns the rows in input order; raises :class:`SweepInterrupted` on Ctrl-C.
    """
    timeout = check_timeout(timeout, "timeout")
    info = fmu_info(fmu)
    typed = check_params(info, params)
    check_size(grid_size(typed), max_points)  # before the points exist
    outs = choose_outputs(info, outputs)
    stats = tuple(dict.fromkeys(stats))
    step = info.step if step is None else step
    if step is None or not (math.isfinite(step) and step > 0.0):
        raise GeorotorError("step", f"must be finite and > 0 (the FMU has no DefaultExperiment "
                            f"stepSize to default to), got {step}")
    if not (math.isfinite(t_end) and t_end > info.start_time):
        raise GeorotorError("t_end", f"must be finite and > the start time "
                            f"{info.start_time:g}, got {t_end}")
    check_steps(info.start_time, t_end, step)
    points = grid(typed)
    if refine:
        points += resonance_points(info, typed, t_end)
        check_size(len(points), max_points)
    omega = check_stats(stats, info, points, info.start_time, t_end, step, t_steady)
    forcing = Path(info.path).with_name("UnbalanceForcing.fmu")
    if rig and not forcing.is_file():  # fail before starting a cluster
        raise GeorotorError("rig", f"the rig needs {forcing} next to the rotor FMU")
    with open(info.path, "rb") as fh:
        data = fh.read()
    digest = hashlib.sha256(data).hexdigest()
    results_cols = result_columns(outs, stats)
    meta = {"fmu": info.path, "model": info.model_name, "t0": info.start_time,
            "t_end": float(t_end), "step": float(step), "rig": rig,
            "starts": {n: v.start for n, v in info.variables.items()},
            "types": {n: info.variables[n].type for n in typed},
            "units": info.units, "outputs": outs, "stats": stats,
            "refined": len(points) - grid_size(typed)}
    results: list[dict[str, Any] | None] = [None] * len(points)

    def table(interrupted: bool = False) -> SweepTable:
        rows = [{**p, **r} for p, r in zip(points, results) if r is not None]
        return SweepTable.of(tuple(typed), rows, len(points), interrupted, meta, results_cols)

    if not points:
        return table()

    def collect(i: int, row: dict[str, Any]) -> None:
        results[i] = row
        if on_row is not None:
            on_row(i, {**points[i], **row})

    futures: list[Any] = []
    # a second Ctrl-C cannot break the clean-up of the first; one while the cluster closes
    # keeps the rows too
    with first_interrupt_only(), _kept_on_interrupt(lambda: bool(futures), table), \
            client_scope(client, workers, scheduler, len(points), timeout) as cl:
        bar = Progress(len(points), enabled=progress)
        try:
            from distributed import as_completed

            if not rig:
                bounded("registering the worker plugin", lambda: cl.register_plugin(
                    InstanceCachePlugin(), name=InstanceCachePlugin.name), timeout)
            # the FMU goes to every worker once (no shared file system needed)
            shipped = bounded("sending the FMU to the workers (has the scheduler any?)",
                              lambda: cl.scatter(data, broadcast=True, hash=False,
                                                 timeout=timeout), timeout + 1.0)
            token = uuid.uuid4().hex[:12]
            futures = cl.map(run_point, points,
                             key=[f"georotor-point-{token}-{i}" for i in range(len(points))],
                             fmu=info.path, digest=digest, t_end=float(t_end),
                             step=float(step), data=shipped, rig_run=rig, outputs=outs,
                             stats=stats, omega=omega, t_steady=t_steady,
                             blas_threads=blas_threads, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            done = as_completed(futures)
            beat = time.monotonic()
            while not done.is_empty():
                batch = done.next_batch(block=False)
                if not batch:
                    if interrupt_fired():  # a first Ctrl-C that a callback swallowed
                        raise KeyboardInterrupt
                    if time.monotonic() - beat > HEARTBEAT:
                        alive(cl, timeout)
                        beat = time.monotonic()
                    time.sleep(POLL)
                    continue
                for fut in batch:
                    i = index[fut.key]
                    collect(i, _result(fut, results_cols, timeout))
                    bar.step(bool(results[i]["error"]))
                beat = time.monotonic()
        except KeyboardInterrupt:
            bar.close()
            _keep_finished(cl, futures, results, collect, results_cols, timeout)
            raise SweepInterrupted(table(interrupted=True)) from None
        except GeorotorError as e:
            bar.close()
            if e.variable != "scheduler":
                raise
            _keep_finished(cl, futures, results, collect, results_cols, timeout)
            why = str(e).removeprefix("scheduler: ")
            raise SweepLost(f"{why}; {sum(r is not None for r in results)} of {len(points)} "
                            "points finished", table(interrupted=True)) from None
        bar.close()
        try:
            bounded("releasing the FMU's bytes", lambda: cl.cancel([shipped]), timeout)
        except GeorotorError:
            pass  # every row is in; the scheduler drops the data with the client
    return table()


@contextmanager
def _kept_on_interrupt(submitted: Callable[[], bool],
                       table: Callable[[bool], SweepTable]) -> Iterator[None]:
    """A KeyboardInterrupt outside the points' loop (while the cluster starts or closes) as
    SweepInterrupted with the rows that finished, once points were submitted."""
    try:
        yield
    except SweepInterrupted:
        raise
    except KeyboardInterrupt:
        if not submitted():
            raise  # nothing was submitted: nothing finished
        raise SweepInterrupted(table(True)) from None


def _keep_finished(cl: Any, futures: list[Any], results: list[dict[str, Any] | None],
                   collect: Callable[[int, dict[str, Any]], None], cols: tuple[str, ...],
                   timeout: float) -> None:
    """After an interrupt: cancel what runs, keep what finished but was not collected."""
    if futures:
        try:
            bounded("cancelling the points", lambda: cl.cancel(futures), timeout)
        except GeorotorError:
            return  # the scheduler is gone: what finished was collected already
    for i, fut in enumerate(futures):
        if results[i] is None and fut.status == "finished":
            collect(i, _result(fut, cols, timeout))


def _result(fut: Any, cols: tuple[str, ...], timeout: float) -> dict[str, Any]:
    try:
        return fut.result(timeout=timeout)
    except Exception as e:  # a lost worker or the like: that point failed, not the sweep
        return error_row(f"{type(e).__name__}: {e}", columns=cols)
