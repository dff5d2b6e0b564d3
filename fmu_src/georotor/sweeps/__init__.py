"""Parameter sweeps of an FMU on dask.distributed (host side; the ``sweep`` extra).

:mod:`.spec` (the FMU's settable variables, typed value lists, their product), :mod:`.worker`
(one instance per FMU and worker process, a point per task), :mod:`.cluster` (a local
cluster or a running scheduler), :mod:`.table` (the rows and their CSV), :mod:`.plot` (the
picture) and :mod:`.run` (:func:`sweep`, which puts them together).
"""

from .plot import plot_sweep
from .run import sweep
from .spec import FMUInfo, Variable, check_params, fmu_info, grid, parse_params, parse_values
from .table import RESULT_COLUMNS, SweepInterrupted, SweepTable
from .worker import clear_instances, run_point

__all__ = ["RESULT_COLUMNS", "FMUInfo", "SweepInterrupted", "SweepTable", "Variable",
           "check_params", "clear_instances", "fmu_info", "grid", "parse_params",
           "parse_values", "plot_sweep", "run_point", "sweep"]
