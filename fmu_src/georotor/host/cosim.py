"""A small co-simulation master for systems of FMI 2.0 co-simulation FMUs, on fmpy's FMU2Slave.

    system = System()
    system.add("forcing", "UnbalanceForcing.fmu", {"epsilon": 0.1})
    system.add("rotor", "JeffcottRotor.fmu", {"drive": True, "h": 1e-3})
    system.connect("forcing.phi", "rotor.phi")
    system.connect("forcing.phi_dot", "rotor.phi_dot")
    result = simulate(system, stop_time=2000.0, step=0.2)      # numpy structured array
    write_csv(result, "rig.csv")

What it does, and nothing else (no model numerics here):

* Fixed communication step H (a shorter last step if the span is not a multiple of H). The
  communication points t_k = start + k H are computed exactly and rounded once (no drift over
  long runs), and the FMUs step by h_k = t_k+1 - t_k, so an FMU's own clock t + h stays on the
  grid: libcosim's convention (integer-nanosecond clock), which this master matches bit for
  bit (see georotor.core.grid.Grid).
* Initialization as libcosim does it: start values are set in the instantiated state, then
  (unless ``init_exchange`` is off) as many Jacobi sweeps "get all connected outputs, set all
  inputs" in initialization mode as there are instances, which settles any feed-forward chain
  and feedthrough elements; then exitInitializationMode and one more sweep. So the first step
  already sees the sources' values at the start time. ``init_exchange=False`` runs the first
  step on the inputs' start values and exchanges only after it, as fmpy.ssp does.
* Orderings: ``"jacobi"`` steps all FMUs from the values exchanged at t_k (outputs are
  gathered after all steps, then all inputs set); ``"gauss-seidel"`` steps them one after the
  other in ``order`` (default: the order they were added), each with its inputs set from its
  sources' current outputs, so an FMU later in the order sees the t_k+1 values of those before
  it. For a feed-forward source -> consumer chain, Gauss-Seidel with the consumer first is the
  same as Jacobi.
* Optional rollback (``accept``): the FMU states are saved (fmi2GetFMUstate) before each
  communication step; after the step ``accept(t, H, before, after)`` sees the recorded values
  at both ends. If it returns False, every FMU is restored (fmi2SetFMUstate) and the step is
  retried as 2, 4, ... equal sub-steps (at most 2**max_refinements), recorded at the
  communication point only. The counts are in :attr:`Master.stats`.
* Results: a numpy structured array with ``time`` and one field per recorded variable
  (``"instance.variable"``; default: every output of every instance), rows at the start time
  and at every communication point, read right after the step (as libcosim's observers do:
  an input shows the value the FMU stepped with, the exchange comes before the next step).
  :func:`write_csv` writes it in the FMI cross-check format.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.grid import Grid
from .fmu import KIND, CosimError, FMUInstance, read_model

JACOBI, GAUSS_SEIDEL = "jacobi", "gauss-seidel"
# The most communication steps of a run (Master's max_steps goes past it): the result keeps a
# row per communication point in memory (1e7 rows of ten doubles are 800 MB), and every step
# is at least one fmi2DoStep per FMU.
MAX_STEPS = 10_000_000
ORDERINGS = (JACOBI, GAUSS_SEIDEL)

Accept = Callable[[float, float, Mapping[str, float], Mapping[str, float]], bool]
Progress = Callable[[float, float], None]


@dataclass
class Instance:
    """One FMU instance of a system: its name, FMU file and start values."""

    name: str
    fmu: Path
    start_values: dict[str, Any] = field(default_factory=dict)
    variables: dict[str, Any] = field(default_factory=dict, repr=False)  # fmpy ScalarVariable
    model_description: Any = field(default=None, repr=False)


def _split(ref: str) -> tuple[str, str]:
    inst, dot, var = ref.partition(".")
    if not dot or not inst or not var:
        raise CosimError(f"{ref!r}: a variable is named 'instance.variable'")
    return inst, var


class System:
    """FMU instances and named connections ``"source.output" -> "target.input"``."""

    def __init__(self) -> None:
        self.instances: dict[str, Instance] = {}
        self.connections: list[tuple[str, str]] = []

    def add(self, name: str, fmu: str | Path,
            start_values: Mapping[str, Any] | None = None) -> System:
        if not name or "." in name or name in self.instances:
            raise CosimError(f"instance name {name!r} must be new, non-empty and without '.'")
        path = Path(fmu)
        md = read_model(path)  # (bounded: a device or a zip bomb is refused, not read)
        if md.coSimulation is None:
            raise CosimError(f"{path.name} has no co-simulation interface")
        inst = Instance(name, path, dict(start_values or {}),
                        {v.name: v for v in md.modelVariables}, md)
        for var in inst.start_values:
            self._check(inst, var, f"start value of {name}.{var}")
        self.instances[name] = inst
        return self

    def connect(self, source: str, target: str) -> System:
        src, dst = self.variable(source), self.variable(target)
        if src.causality != "output":
            raise CosimError(f"{source}: a connection starts at an output, not a "
                             f"{src.causality}")
        if dst.causality != "input":
            raise CosimError(f"{target}: a connection ends at an input, not a {dst.causality}")
        if src.type != dst.type:
            raise CosimError(f"{source} ({src.type}) -> {target} ({dst.type}): types differ")
        if any(t == target for _, t in self.connections):
            raise CosimError(f"{target} is already connected (one source per input)")
        self.connections.append((source, target))
        return self

    def connect_all(self, connections: Mapping[str, str] | Iterable[tuple[str, str]]) -> System:
        pairs = connections.items() if isinstance(connections, Mapping) else connections
        for source, target in pairs:
            self.connect(source, target)
        return self

    def variable(self, ref: str) -> Any:
        inst, var = _split(ref)
        if inst not in self.instances:
            raise CosimError(f"{ref}: no instance {inst!r} (have {sorted(self.instances)})")
        return self._check(self.instances[inst], var, ref)

    @staticmethod
    def _check(inst: Instance, var: str, what: str) -> Any:
        if var not in inst.variables:
            raise CosimError(f"{what}: {inst.fmu.name} has no variable {var!r}")
        return inst.variables[var]

    def outputs(self) -> list[str]:
        """Every output of every instance, in the order added."""
        return [f"{i.name}.{v.name}" for i in self.instances.values()
                for v in i.model_description.modelVariables if v.causality == "output"]


class Master:
    """Runs a :class:`System` at a fixed communication step (see the module docstring)."""

    def __init__(
        self,
        system: System,
        step: float,
        ordering: str = JACOBI,
        order: Sequence[str] | None = None,
        init_exchange: bool = True,
        accept: Accept | None = None,
        max_refinements: int = 6,  # up to 2**6 = 64 sub-steps per communication step
        max_steps: int = MAX_STEPS,
    ) -> None:
        if not (step > 0.0 and math.isfinite(step)):
            raise CosimError(f"step must be finite and > 0, got {step}")
        if ordering not in ORDERINGS:
            raise CosimError(f"ordering must be one of {ORDERINGS}, got {ordering!r}")
        if not system.instances:
            raise CosimError("the system has no instances")
        order = list(system.instances) if order is None else list(order)
        if sorted(order) != sorted(system.instances):
            raise CosimError(f"order {order} must name every instance once: "
                             f"{sorted(system.instances)}")
        if max_refinements < 0:
            raise CosimError("max_refinements must be >= 0")
        self.system, self.step, self.ordering, self.order = system, float(step), ordering, order
        self.init_exchange, self.accept = init_exchange, accept
        self.max_refinements, self.max_steps = max_refinements, max_steps
        self.stats: dict[str, int] = {}

    def run(self, stop_time: float, start_time: float = 0.0,
            outputs: Sequence[str] | None = None, progress: Progress | None = None) -> np.ndarray:
        """Simulate from start_time to stop_time; returns the recorded values."""
        if not (math.isfinite(start_time) and math.isfinite(stop_time)
                and stop_time > start_time):
            raise CosimError(f"need finite start_time < stop_time, got {start_time}, "
                             f"{stop_time}")
        names = self.system.outputs() if outputs is None else list(outputs)
        if len(set(names)) != len(names):
            raise CosimError("outputs must not repeat a variable")
        n = (stop_time - start_time) / self.step
        if not n <= self.max_steps:  # (an overflow to inf too: 10 s / 5e-324 s)
            raise CosimError(f"step = {self.step:g} s: ({stop_time:g} - {start_time:g}) s / step "
                             f"is {n:.3g} communication steps, more than max_steps = "
                             f"{self.max_steps} (a row of results is kept for each): take a "
                             "longer step, or give max_steps")
        grid = Grid(start_time, stop_time, self.step)
        n_steps = grid.n
        rows = np.empty(n_steps + 1, dtype=[("time", np.float64)] + [
            (n, _dtype(self.system.variable(n).type)) for n in names])
        self.stats = {"steps": 0, "rejected": 0, "substeps": 0}
        run = _Run(self, names)
        try:
            run.open()
            run.initialize(start_time, stop_time)
            values = run.recorded()
            rows[0] = (start_time, *values)
            for k in range(n_steps):
                values = run.communication_step(grid, k, dict(zip(names, values)))
                t_next = grid.point(k + 1)
                rows[k + 1] = (t_next, *values)
                self.stats["steps"] += 1
                if progress is not None:
                    progress(t_next, stop_time)
        finally:
            run.close()
        return rows


class _Run:
    """One run of a Master: the instantiated FMUs and the batched connection transfers."""

    def __init__(self, master: Master, names: list[str]) -> None:
        self.m = master
        system = master.system
        conns = system.connections
        self.names = names
        self.rec = _Transfer(system, names)
        # all connections at once (Jacobi), and per target instance (Gauss-Seidel)
        self.conn = _Transfer(system, [s for s, _ in conns], [d for _, d in conns])
        self.into = {name: _Transfer(system, [s for s, d in conns if _split(d)[0] == name],
                                     [d for _, d in conns if _split(d)[0] == name])
                     for name in master.order}
        self.slaves: dict[str, FMUInstance] = {}
        self.exchanged: list[Any] | None = None  # None: no exchange before this step

    def open(self) -> None:
        for name in self.m.order:  # one by one, so that close() frees those opened
            inst = self.m.system.instances[name]
            self.slaves[name] = FMUInstance(inst.fmu, inst.name, inst.model_description)

    def close(self) -> None:
        for s in self.slaves.values():
            s.close()

    def recorded(self) -> list[Any]:
        return self.rec.read(self.slaves)

    def initialize(self, t0: float, t1: float) -> None:
        system = self.m.system
        for name, s in self.slaves.items():
            s.set_start_values(system.instances[name].start_values)
            s.call("setupExperiment", startTime=t0, stopTime=t1)
        for s in self.slaves.values():
            s.call("enterInitializationMode")
            s.initialized = True
        if self.m.init_exchange:
            for _ in range(len(self.slaves)):  # enough sweeps for any feed-forward chain
                self.conn.write(self.slaves, self.conn.read(self.slaves))
        for s in self.slaves.values():
            s.call("exitInitializationMode")
        if self.m.init_exchange:
            self.conn.write(self.slaves, self.conn.read(self.slaves))
            self.exchanged = self.conn.read(self.slaves)
        else:  # the first step runs on the inputs' start values
            self.exchanged = None

    def communication_step(self, grid: Grid, k: int, before: dict[str, Any]) -> list[Any]:
        m = self.m
        t, h = grid.point(k), grid.point(k + 1) - grid.point(k)
        n_sub = 1
        states = None
        if m.accept is not None:
            states = {n: s.call("getFMUstate") for n, s in self.slaves.items()}
        start = self.exchanged
        try:
            while True:
                for j in range(n_sub):
                    a, b = grid.point(k, j, n_sub), grid.point(k, j + 1, n_sub)
                    self.step_all(a, b - a)
                values = self.recorded()
                m.stats["substeps"] += n_sub
                if m.accept is None or m.accept(t, h, before, dict(zip(self.names, values))):
                    return values
                m.stats["rejected"] += 1
                if n_sub >= 2 ** m.max_refinements:
                    raise CosimError(f"step at t = {t} rejected even with {n_sub} sub-steps "
                                     f"(max_refinements = {m.max_refinements})")
                n_sub *= 2
                for n, s in self.slaves.items():
                    s.call("setFMUstate", states[n])
                self.exchanged = start  # the values exchanged at t, for Jacobi
        finally:
            if states is not None:
                for n, s in self.slaves.items():
                    s.call("freeFMUstate", states[n])

    def step_all(self, t: float, h: float) -> None:
        """One (sub-)step of every FMU, in the master's ordering."""
        slaves = self.slaves
        exchange = self.exchanged is not None
        if self.m.ordering == JACOBI:
            if exchange:
                self.conn.write(slaves, self.exchanged)
            for name in self.m.order:
                slaves[name].call("doStep", currentCommunicationPoint=t, communicationStepSize=h)
            self.exchanged = self.conn.read(slaves)  # all at t + h, before any input changes
            return
        for name in self.m.order:  # Gauss-Seidel: each FMU sees its sources' current outputs
            tr = self.into[name]
            if tr.n and exchange:
                tr.write(slaves, tr.read(slaves))
            slaves[name].call("doStep", currentCommunicationPoint=t, communicationStepSize=h)
        self.exchanged = self.conn.read(slaves)


class _Transfer:
    """Reads the variables ``sources`` (and writes them to ``targets``), batched per instance
    and FMI type: one fmi2Get/fmi2Set call per instance and type."""

    def __init__(self, system: System, sources: Sequence[str],
                 targets: Sequence[str] | None = None) -> None:
        self.n = len(sources)
        self.src = self._group(system, sources)
        self.dst = self._group(system, targets) if targets is not None else []

    @staticmethod
    def _group(system: System, refs: Sequence[str]) -> list[tuple[str, str, list[int],
                                                                  list[int]]]:
        groups: dict[tuple[str, str], tuple[list[int], list[int]]] = {}
        for pos, ref in enumerate(refs):
            var = system.variable(ref)
            vrs, slots = groups.setdefault((_split(ref)[0], KIND[var.type]), ([], []))
            vrs.append(var.valueReference)
            slots.append(pos)
        return [(inst, kind, vrs, slots) for (inst, kind), (vrs, slots) in groups.items()]

    def read(self, slaves: Mapping[str, FMUInstance]) -> list[Any]:
        out: list[Any] = [None] * self.n
        for inst, kind, vrs, slots in self.src:
            for pos, value in zip(slots, slaves[inst].get(kind, vrs)):
                out[pos] = value
        return out

    def write(self, slaves: Mapping[str, FMUInstance], values: Sequence[Any]) -> None:
        for inst, kind, vrs, slots in self.dst:
            slaves[inst].set(kind, vrs, [values[pos] for pos in slots])


def _dtype(fmi_type: str) -> Any:
    return {"Real": np.float64, "Integer": np.int64, "Enumeration": np.int64,
            "Boolean": np.bool_}.get(fmi_type, object)


def simulate(system: System, stop_time: float, step: float, start_time: float = 0.0,
             outputs: Sequence[str] | None = None, progress: Progress | None = None,
             **options: Any) -> np.ndarray:
    """``Master(system, step, **options).run(stop_time, start_time, outputs, progress)``."""
    return Master(system, step, **options).run(stop_time, start_time, outputs, progress)


def write_csv(result: np.ndarray, path: str | Path) -> Path:
    """The FMI cross-check CSV (fmpy.util.write_csv: quoted header names, comma separated,
    shortest round-trip values), Booleans as 0/1 so that fmpy.util.read_csv reads it back."""
    from fmpy.util import write_csv as fmpy_write_csv

    names = result.dtype.names or ()
    out = result
    if any(result.dtype[n] == np.bool_ for n in names):
        out = result.astype([(n, np.int64 if result.dtype[n] == np.bool_ else result.dtype[n])
                             for n in names])
    fmpy_write_csv(str(path), out)
    return Path(path)
