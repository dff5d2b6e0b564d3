"""One progress display for the host tools: the sweeps (points done) and long co-simulations
(simulated time, as a :func:`georotor.host.cosim.simulate` progress callback).

On a terminal a bar redrawn in place, ``label [#####     ] 12/41  1 failed  3.2 s``; otherwise
(a log file, CI) one line per ``1/lines`` of the way (default: a tenth).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Progress towards ``total`` (points, or seconds of simulated time)."""

    def __init__(self, total: float, label: str = "", enabled: bool = True, width: int = 30,
                 stream: TextIO | None = None, lines: int = 10) -> None:
        self.total, self.label, self.enabled, self.width = total, label, enabled, width
        self.lines = lines
        self.stream = sys.stderr if stream is None else stream
        self.done: float = 0
        self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = self.stream.isatty()
        self._last_part = -1
        self._show()

    def step(self, failed: bool = False) -> None:
        """One more point done."""
        self.update(self.done + 1, self.failed + bool(failed))

    def update(self, done: float, failed: int | None = None) -> None:
        self.done = done
        if failed is not None:
            self.failed = failed
        self._show()

    def __call__(self, t: float, stop: float) -> None:
        """As a co-simulation progress callback: simulated time t of stop."""
        self.update(t)

    def _show(self) -> None:
        if not self.enabled:
            return
        frac = min(1.0, self.done / self.total) if self.total else 1.0
        part = int(frac * self.lines)
        if not self.tty and part == self._last_part and frac < 1.0:
            return
        self._last_part = part
        bar = "#" * int(round(frac * self.width))
        count = (f"{self.done:g}/{self.total:g}" if float(self.done).is_integer()
                 and float(self.total).is_integer() else f"{100 * frac:.0f} %")
        fail = f"  {self.failed} failed" if self.failed else ""
        label = f"{self.label} " if self.label else ""
        text = (f"{label}[{bar:<{self.width}}] {count}{fail}  "
                f"{time.perf_counter() - self.t0:.1f} s")
        self.stream.write(("\r" + text) if self.tty else (text + "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
