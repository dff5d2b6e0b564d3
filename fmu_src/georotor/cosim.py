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
  bit (see _Grid).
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
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from . import fmulog
from .errors import GeorotorError

JACOBI, GAUSS_SEIDEL = "jacobi", "gauss-seidel"
ORDERINGS = (JACOBI, GAUSS_SEIDEL)

Accept = Callable[[float, float, Mapping[str, float], Mapping[str, float]], bool]
Progress = Callable[[float, float], None]


class CosimError(RuntimeError):
    """A bad system description or an FMU call that failed (with the FMU's last messages)."""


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
        from fmpy import read_model_description

        if not name or "." in name or name in self.instances:
            raise CosimError(f"instance name {name!r} must be new, non-empty and without '.'")
        path = Path(fmu)
        md = read_model_description(str(path))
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


# --- running FMUs (their log messages: georotor.fmulog) --------------------------------------
_LOG_LIMIT = 20  # messages kept per instance, for the error text


class _Slave:
    """An instantiated FMU with batched, typed get/set by value reference; its log messages
    are kept in ``messages`` (routed by instance name: names must be unique per process)."""

    def __init__(self, inst: Instance, unzipdir: str | None = None) -> None:
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        self.name = inst.name
        self.inst = inst
        self.log = fmulog.register(inst.name, _LOG_LIMIT)
        self._callbacks = fmulog.callbacks()  # kept: the FMU holds a pointer to it
        md = inst.model_description
        self.instantiated = self.initialized = False
        self.unzipdir = extract(str(inst.fmu), unzipdir=unzipdir)
        try:
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                                 modelIdentifier=md.coSimulation.modelIdentifier,
                                 instanceName=inst.name)
            self.call("instantiate", callbacks=self._callbacks)
        except Exception:
            self._cleanup()
            raise
        self.instantiated = True

    def call(self, fn: str, *args: Any, **kwargs: Any) -> Any:
        from fmpy.fmi1 import FMICallException

        try:
            return getattr(self.fmu, fn)(*args, **kwargs)
        except FMICallException as e:
            msg = "; ".join(self.messages[-3:]) or "no message from the FMU"
            raise CosimError(f"{self.name}: {e} ({msg})") from None
        except Exception as e:  # instantiate raises a plain Exception
            raise CosimError(f"{self.name}: {fn} failed: {e}") from None

    @property
    def messages(self) -> list[str]:
        return [text for _, _, text in self.log]

    def get(self, kind: str, vrs: list[int]) -> list[Any]:
        return list(self.call("get" + kind, vrs))

    def set(self, kind: str, vrs: list[int], values: list[Any]) -> None:
        self.call("set" + kind, vrs, values)

    def close(self) -> None:
        # closing after a failure too: the first error is the one to report, so errors of
        # terminate and freeInstance are not raised over it
        for fn, needed in (("terminate", self.initialized), ("freeInstance", self.instantiated)):
            if needed:
                try:
                    getattr(self.fmu, fn)()
                except Exception:
                    pass
        self.initialized = self.instantiated = False
        self._cleanup()

    def _cleanup(self) -> None:
        shutil.rmtree(self.unzipdir, ignore_errors=True)
        fmulog.unregister(self.name, self.log)


_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")


def convert_value(typ: str, value: Any, name: str) -> Any:
    """A value (native or text) as the Python value of FMI type ``typ`` (Enumeration counts as
    Integer); GeorotorError naming the variable if it is not one."""
    try:
        if typ == "Real":
            return float(value)
        if typ in ("Integer", "Enumeration"):
            if isinstance(value, str):
                value = float(value) if any(c in value for c in ".eE") else int(value)
            if isinstance(value, (float, np.floating)) and not float(value).is_integer():
                raise ValueError(f"{value!r} is not an integer")
            return int(value)
        if typ == "Boolean":
            if isinstance(value, str):
                low = value.strip().lower()
                if low in _TRUE or low in _FALSE:
                    return low in _TRUE
                raise ValueError(f"{value!r} is not a Boolean (true/false)")
            return bool(value)
        return str(value)
    except (TypeError, ValueError) as e:
        raise GeorotorError(name, f"{typ} value expected: {e}") from None


_KIND = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
         "String": "String"}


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
        self.max_refinements = max_refinements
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
        H = self.step
        # the relative slack makes a span of k H in floating point exactly k steps, as in
        # georotor.simulate.substeps
        n_steps = max(1, math.ceil((stop_time - start_time) / H * (1.0 - 1e-12)))
        rows = np.empty(n_steps + 1, dtype=[("time", np.float64)] + [
            (n, _dtype(self.system.variable(n).type)) for n in names])
        self.stats = {"steps": 0, "rejected": 0, "substeps": 0}
        grid = _Grid(start_time, stop_time, H, n_steps)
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


class _Grid:
    """Communication points t_k = start + k H, computed exactly (rational arithmetic on the
    decimal values of start and H) and rounded once, the last one clipped to stop.

    FMUs are stepped from t_k by h_k = t_k+1 - t_k: the difference of neighbouring doubles is
    exact (Sterbenz's lemma, 0 <= t_k <= t_k+1 <= 2 t_k), so an FMU that adds up its steps
    stays on the grid. This is what libcosim
    does with its integer-nanosecond clock, so for an H that is a whole number of nanoseconds
    both masters give the FMUs the same doubles.
    """

    def __init__(self, start: float, stop: float, H: float, n: int) -> None:
        self.start, self.stop = Fraction(repr(start)), Fraction(repr(stop))
        self.H, self.n = Fraction(repr(H)), n

    def _exact(self, k: int) -> Fraction:
        return self.stop if k >= self.n else min(self.start + k * self.H, self.stop)

    def point(self, k: int, j: int = 0, n_sub: int = 1) -> float:
        """t_k, or the j-th of n_sub equal sub-points of [t_k, t_k+1]."""
        t = self._exact(k)
        if j:
            t += (self._exact(k + 1) - t) * Fraction(j, n_sub)
        return float(t)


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
        self.slaves: dict[str, _Slave] = {}
        self.exchanged: list[Any] | None = None  # None: no exchange before this step

    def open(self) -> None:
        for name in self.m.order:  # one by one, so that close() frees those opened
            self.slaves[name] = _Slave(self.m.system.instances[name])

    def close(self) -> None:
        for s in self.slaves.values():
            s.close()

    def recorded(self) -> list[Any]:
        return self.rec.read(self.slaves)

    def initialize(self, t0: float, t1: float) -> None:
        system = self.m.system
        for name, s in self.slaves.items():
            inst = system.instances[name]
            for var, value in inst.start_values.items():
                v = inst.variables[var]
                try:
                    value = convert_value(v.type, value, var)
                except GeorotorError as e:
                    raise CosimError(f"start value of {name}.{var}: {e}") from None
                s.set(_KIND[v.type], [v.valueReference], [value])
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

    def communication_step(self, grid: _Grid, k: int, before: dict[str, Any]) -> list[Any]:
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
            vrs, slots = groups.setdefault((_split(ref)[0], _KIND[var.type]), ([], []))
            vrs.append(var.valueReference)
            slots.append(pos)
        return [(inst, kind, vrs, slots) for (inst, kind), (vrs, slots) in groups.items()]

    def read(self, slaves: Mapping[str, _Slave]) -> list[Any]:
        out: list[Any] = [None] * self.n
        for inst, kind, vrs, slots in self.src:
            for pos, value in zip(slots, slaves[inst].get(kind, vrs)):
                out[pos] = value
        return out

    def write(self, slaves: Mapping[str, _Slave], values: Sequence[Any]) -> None:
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
    """The FMI cross-check CSV: quoted header names, comma separated, full precision."""
    path = Path(path)
    names = result.dtype.names or ()
    with path.open("w", encoding="utf-8") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        for row in result:
            f.write(",".join(_literal(row[n]) for n in names) + "\n")
    return path


def _literal(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # shortest string that reads back to the same double
    return str(value)


# --- the rig as one sweep point (georotor sweep --rig) -------------------------------------
RIG_DRIVE = {"forcing.phi": "rotor.phi", "forcing.phi_dot": "rotor.phi_dot",
             "forcing.phi_ddot": "rotor.phi_ddot"}


def rig_system(rotor_fmu: str | Path, point: Mapping[str, Any],
               forcing_fmu: str | Path | None = None) -> System:
    """The paper's rig, drive-coupled: UnbalanceForcing (next to the rotor FMU unless given)
    -> the rotor (drive = true). A point's parameter goes to every component that has a
    settable variable of that name (Omega, alpha, phi0 to the forcing; m, k, c, method, h to
    the rotor; epsilon to both: the rotor makes the force from it)."""
    rotor_fmu = Path(rotor_fmu)
    forcing_fmu = Path(forcing_fmu) if forcing_fmu else rotor_fmu.with_name(
        "UnbalanceForcing.fmu")
    s = System().add("forcing", forcing_fmu).add("rotor", rotor_fmu, {"drive": True})
    settable = ("parameter", "input")
    for name, value in point.items():
        targets = [inst for inst in s.instances.values() if name in inst.variables
                   and (inst.variables[name].causality in settable
                        or inst.variables[name].initial == "exact")]
        if not targets:
            raise CosimError(f"no component of the rig has a settable variable {name!r}")
        for inst in targets:
            inst.start_values[name] = value
    return s.connect_all(RIG_DRIVE)


def sweep_point(fmu: str, point: Mapping[str, Any], t_end: float,
                step: float) -> dict[str, float]:
    """One point of ``georotor sweep --rig``: the rig run to t_end at communication step
    ``step``; the peaks the sweep records."""
    res = simulate(rig_system(fmu, point), t_end, step,
                   outputs=["rotor.q1", "rotor.q2", "rotor.energy"])
    return {"max_abs_q1": float(np.abs(res["rotor.q1"]).max()),
            "max_abs_q2": float(np.abs(res["rotor.q2"]).max()),
            "max_energy": float(res["rotor.energy"].max())}
