"""Parameter sweeps of an FMU on dask.distributed (host side; the ``sweep`` extra).

:mod:`.spec` (the FMU's settable variables and outputs, typed value lists, their product,
bounded), :mod:`.refine` (points near each method's omega_h), :mod:`.worker` (one instance per
FMU and worker process, a point per task), :mod:`.cluster` (a local cluster or a running
scheduler, every interaction bounded in time), :mod:`.table` (the rows and their CSV),
:mod:`.plot` (the picture) and :mod:`.run` (:func:`sweep`, which puts them together).
"""

from .cluster import dask_client
from .plot import plot_sweep
from .run import SweepLost, sweep
from .spec import (
    MAX_POINTS,
    FMUInfo,
    Variable,
    check_params,
    choose_outputs,
    fmu_info,
    grid,
    parse_params,
    parse_values,
)
from .table import RESULT_COLUMNS, SweepInterrupted, SweepTable, result_columns
from .worker import clear_instances, run_point, summarize

__all__ = ["MAX_POINTS", "RESULT_COLUMNS", "FMUInfo", "SweepInterrupted", "SweepLost",
           "SweepTable", "Variable", "check_params", "choose_outputs", "clear_instances",
           "dask_client", "fmu_info", "grid", "parse_params", "parse_values", "plot_sweep",
           "result_columns", "run_point", "summarize", "sweep"]
