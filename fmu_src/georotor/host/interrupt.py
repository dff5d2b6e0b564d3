"""Ctrl-C once: the first SIGINT raises KeyboardInterrupt, the ones after it are ignored.

A terminal's Ctrl-C pressed twice (or sent to the whole process group, as a shell does) used
to land its second KeyboardInterrupt anywhere in the clean-up of the first: in a weakref
callback while dask closed its cluster ("Exception ignored in: <function WeakSet...>"), or
after the rows were collected, so that what finished was reported as nothing. The clean-up
after an interrupt is bounded (every scheduler call has its deadline, the local cluster is
closed with dask's timeouts), so later interrupts are not needed to stop it and are dropped.

:func:`first_interrupt_only` installs this in the main thread, only over Python's default
handler (a process started with SIGINT ignored, e.g. in the background, stays so);
:func:`fired` tells whether the first came: a loop that polls it raises KeyboardInterrupt
itself, so even a first one swallowed by a callback ("Exception ignored") stops it.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_FIRED = threading.Event()


def fired() -> bool:
    """Whether a SIGINT came under :func:`first_interrupt_only`."""
    return _FIRED.is_set()


def _handler(signum: int, frame: object) -> None:
    if _FIRED.is_set():
        return  # cleaning up after the first: bounded, not to be broken half way
    _FIRED.set()
    raise KeyboardInterrupt


@contextmanager
def first_interrupt_only(keep: bool = False) -> Iterator[None]:
    """The first SIGINT in the block raises KeyboardInterrupt, later ones are ignored.
    ``keep``: after an interrupt, SIGINT stays ignored when the block exits (a command line
    that is only writing what finished before it exits); else the old handler is back."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield  # not ours to change (or already installed by an outer block)
        return
    _FIRED.clear()
    signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        if keep and _FIRED.is_set():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        else:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            _FIRED.clear()
