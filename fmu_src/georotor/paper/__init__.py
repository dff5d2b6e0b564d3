"""The paper's rotor example reproduced (host side, needs matplotlib): its figure and table
(:mod:`.figure`, ``python -m georotor.paper --out DIR``) and the resonance picture
(:mod:`.resonance`)."""

from .figure import (
    COLUMNS,
    DEFAULT_H,
    DEFAULT_T,
    TABLE_METHODS,
    energy_drift,
    make_paper_outputs,
    measure_beat_period,
    paper_problem,
    paper_table,
    run_method,
    table_row,
)

__all__ = ["COLUMNS", "DEFAULT_H", "DEFAULT_T", "TABLE_METHODS", "energy_drift",
           "make_paper_outputs", "measure_beat_period", "paper_problem", "paper_table",
           "run_method", "table_row"]
