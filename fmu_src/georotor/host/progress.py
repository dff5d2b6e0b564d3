"""One progress display for the host tools: the sweeps (points done) and long co-simulations
(simulated time, as a :func:`georotor.host.cosim.simulate` progress callback).

A tqdm bar on stderr when it is a terminal (:func:`georotor.host.console.progress`): the
count, the failed points, the rate and the time left; nothing in a pipe or a log file.
"""

from __future__ import annotations

from typing import TextIO

from .console import progress


class Progress:
    """Progress towards ``total`` (points, or seconds of simulated time)."""

    def __init__(self, total: float, label: str = "", enabled: bool = True,
                 stream: TextIO | None = None, unit: str = "point") -> None:
        self.total, self.label = total, label
        self.done: float = 0
        self.failed = 0
        # simulated seconds as whole numbers (tqdm shows a float count with all its digits)
        fmt = ({"bar_format": "{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]"}
               if unit == "s" else {})
        self.bar = progress(total, label, enabled, unit, stream, **fmt)

    def step(self, failed: bool = False) -> None:
        """One more point done."""
        self.update(self.done + 1, self.failed + bool(failed))

    def update(self, done: float, failed: int | None = None) -> None:
        if failed is not None and failed != self.failed:
            self.failed = failed
            self.bar.set_postfix_str(f"{failed} failed", refresh=False)
        self.bar.update(done - self.done)
        self.done = done

    def __call__(self, t: float, stop: float) -> None:
        """As a co-simulation progress callback: simulated time t of stop."""
        self.update(t)

    def close(self) -> None:
        self.bar.close()
