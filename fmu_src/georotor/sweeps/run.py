"""Parameter sweeps of an FMU on dask.distributed: one fmpy run of the FMU per point.

``sweep(fmu, {"Omega": [...], "method": [...]}, t_end)`` runs every point of the product of the
value lists (:mod:`.spec`) on worker processes (:mod:`.worker`, :mod:`.cluster`) and returns a
:class:`~.table.SweepTable`, one row per point in input order: the point's parameters,
``max_abs_q1``, ``max_abs_q2``, ``max_energy`` (maxima over every communication point, the
start included), ``wall_s`` (the point's run, reset to terminate) and ``error`` (empty, or why
the point failed).

The FMU's bytes are scattered to the workers, so remote workers need no shared file system,
only georotor installed (the task function is :func:`georotor.sweeps.worker.run_point`).
Ctrl-C (KeyboardInterrupt) cancels what has not finished, closes the cluster and raises
:class:`~.table.SweepInterrupted`, whose ``table`` holds the rows that finished.
"""

from __future__ import annotations

import hashlib
import math
import os
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import GeorotorError
from ..host.progress import Progress
from .cluster import client_scope
from .spec import check_params, fmu_info, grid
from .table import SweepInterrupted, SweepTable, error_row
from .worker import InstanceCachePlugin, run_point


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
    with client_scope(client, workers, scheduler, len(points)) as cl:
        bar = Progress(len(points), enabled=progress)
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
                             step=float(step), data=shipped, rig_run=rig, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                i = index[fut.key]
                results[i] = _result(fut)
                bar.step(bool(results[i]["error"]))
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
        return error_row(f"{type(e).__name__}: {e}")
