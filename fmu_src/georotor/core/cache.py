"""A least-recently-used cache of step maps, factorizations and steppers, bounded by count and
by memory; and the memory budget of a model (how much of the machine's memory it may take)."""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, Generic, TypeVar

V = TypeVar("V")

# A model may take this fraction of the memory available when it is built (MemAvailable of
# /proc/meminfo: the kernel's estimate of what new allocations get without swapping). Half:
# the host, other FMU instances and the model's own transients (a first step's set-up is
# counted in its estimate, georotor.rotor.fedata) share the rest. A parameter raises it.
MEMORY_FRACTION = 0.5
# Where MemAvailable cannot be read (not Linux): assume this much is available.
FALLBACK_AVAILABLE = 1 << 30


def available_memory() -> int:
    """Bytes of memory available to new allocations: /proc/meminfo's MemAvailable, else
    sysconf's available physical pages, else FALLBACK_AVAILABLE."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024  # the file's unit is kB
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return FALLBACK_AVAILABLE


def memory_budget(budget: float = 0.0) -> float:
    """The memory budget in bytes: ``budget`` if > 0, else MEMORY_FRACTION of the available."""
    return float(budget) if budget > 0 else MEMORY_FRACTION * available_memory()


def nbytes(value: Any) -> int:
    """Memory held by a cached value: its ``nbytes`` (numpy arrays, and objects that say
    theirs), else 0 (small objects)."""
    return int(getattr(value, "nbytes", 0))


class LRU(Generic[V]):
    """At most ``size`` entries and ``max_bytes`` bytes of them (``sizeof`` each, default
    :func:`nbytes`); putting one more evicts the least recently used until both hold. The
    entry just put is always kept, even alone beyond max_bytes (it is about to be used)."""

    def __init__(self, size: int, max_bytes: float = math.inf,
                 sizeof: Callable[[Any], int] = nbytes) -> None:
        if size < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self.size = size
        self.max_bytes = max_bytes
        self._sizeof = sizeof
        self.bytes = 0
        self._d: OrderedDict[Hashable, tuple[V, int]] = OrderedDict()

    def get(self, key: Hashable) -> V | None:
        v = self._d.get(key)
        if v is None:
            return None
        self._d.move_to_end(key)
        return v[0]

    def put(self, key: Hashable, value: V) -> V:
        old = self._d.pop(key, None)
        if old is not None:
            self.bytes -= old[1]
        size = self._sizeof(value)
        self._d[key] = (value, size)
        self.bytes += size
        while len(self._d) > 1 and (len(self._d) > self.size or self.bytes > self.max_bytes):
            _, (_, s) = self._d.popitem(last=False)
            self.bytes -= s
        return value

    def clear(self) -> None:
        self._d.clear()
        self.bytes = 0

    def __len__(self) -> int:
        return len(self._d)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._d
