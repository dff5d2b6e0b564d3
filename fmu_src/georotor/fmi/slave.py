"""The FMI 2.0 co-simulation slave shared by every georotor FMU.

One place for what every model needs, in the manner of the Reference-FMUs' shared layer: the
call sequence (:mod:`.sequence`: one table says which call is legal when), variable
declarations with units and ranges (:mod:`.variables`, which also writes the
modelDescription.xml), checks that answer fmi2Error with a message naming the variable and
its allowed range, and FMU state blobs that are plain data (:mod:`.state`).

Each ``_fmi_*`` method is called by the FMU's C layer (``fmi/c/georotor_core.c``) and returns an
fmi2Status; nothing may raise through it. A rejected call has no effect: the instance keeps
the state it had, so a master may correct the call and go on.

No output is ever a non-finite number with fmi2OK: after every step, every set that changes
an output (direct feedthrough) and every build of the core, :meth:`Slave._check_outputs`
checks every output and calculated parameter (the cheap way where the core certifies a group
of outputs, :meth:`Slave.certify`); a non-finite one makes the call an fmi2Error naming the
outputs and the parameters and inputs most likely to have caused them, and the call is taken
back (the core's ``undo()`` reverts its last step).

A model subclasses :class:`Slave`, declares its variables in :meth:`Slave.declare` and
implements :meth:`Slave.build` (make the core object from the parameters), :meth:`Slave.step`
(advance it) and :meth:`Slave.read` (copy the core's outputs into the variables); the numerics
stay in the core (georotor.core, georotor.rotor).
"""

from __future__ import annotations

import copy
import math
from array import array
from collections.abc import Callable, Sequence
from operator import attrgetter, itemgetter
from pathlib import Path
from typing import Any, NamedTuple
from xml.etree.ElementTree import Element

import numpy as np

from ..errors import GeorotorError, NonFiniteError, Range, shown
from . import state as blobs
from .sequence import (
    INITIALIZATION,
    INSTANTIATED,
    STEP_COMPLETE,
    TERMINATED,
    fmi3_text,
    illegal_message,
    legal,
    state_name,
)
from .variables import Description, Var, model_description

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status.",
    "logStatusFatal": "Log messages with fmi2Fatal status.",
    "logAll": "Log all messages.",
}
_CATEGORY = {WARNING: "logStatusWarning", DISCARD: "logStatusDiscard", ERROR: "logStatusError",
             FATAL: "logStatusFatal"}
# The value buffers shared with the C layer (c/georotor_core.c, bind_buffers): per-variable flags
F_FRESH = 1  # the buffer holds the current value and a get of it is legal now
F_DIRECT_SET = 2  # the C layer may store a set of this variable into the buffer itself
CTL_INPUTS_DIRTY = 0  # control byte: the C layer stored a set (it writes it into self.values)
CTL_EARLY_RETURN_ALLOWED = 1  # control byte: the FMI 3.0 master allows early return (the C layer)
CTL_RETURNED_EARLY = 2  # control byte: the last step ended before t + H (self.time)
_KIND = {"Real": b"R", "Integer": b"I", "Boolean": b"B", "String": b"S"}

# The master's currentCommunicationPoint is taken as the FMU's time when it is within TIME_ULPS
# ulps of |t| + |t_start| of it. Derivation: the FMU's time is fl(t_k + H_k) (one rounding,
# 1/2 ulp); a master's next point is its own clock, rounded at most twice more: t0 + k H (the
# product and the sum, 1/2 ulp of |t0| + |k H| <= |t| + |t0| each; fmpy, the C host),
# a running sum t + H (1/2 ulp), georotor.core.grid.Grid (exact, rounded once) or libcosim's
# integer nanoseconds converted to seconds (int -> double and the division: 1/2 ulp each).
# Together at most 2 ulps; 4 leaves a factor 2 (t and t + H in different binades).
TIME_ULPS = 4.0
# The ulp of |t| + |t_start| where that sum overflows (both near the largest double): the exact
# sum is below 2^1025 (each term is below 2^1024), whose ulp, were the exponent range wider,
# is 2^(1024 - 52). Never math.ulp(inf) = inf: that tolerance would accept any point.
ULP_PAST_MAX = 2.0 ** 972
# A step must advance the time by more than twice that tolerance, or a master one step off
# would be accepted: H > 2 TIME_ULPS ulp(x), and ulp(x) <= x 2^-52 + 2^-1074 for
# x = |t| + |t_start| (2^-1074: the ulp of the subnormals, where x 2^-52 underflows; without
# it a repeated step at t = 5e-324 was taken). MIN_STEP_REL is a power of two (2^-49), so
# MIN_STEP_REL |t| + MIN_STEP_REL |t_start| is the scaled sum rounded once and cannot overflow.
MIN_STEP_REL = 2.0 * TIME_ULPS * 2.0 ** -52
MIN_STEP_ABS = 2.0 * TIME_ULPS * 2.0 ** -1074
# How many parameters and inputs a non-finite result's message names as its likely causes.
SUSPECTS = 4
_INF = math.inf


def _finite(v: Any) -> bool:
    return isinstance(v, int) or math.isfinite(v)  # (an int is exact; bool is an int)


class Message(NamedTuple):
    """A log message for the C layer, which forwards it to the host's logger."""

    status: int
    category: str
    msg: str


class Slave:
    """Base class of the georotor FMUs: the FMI call sequence around a core object."""

    description_text = ""
    default_start, default_stop, default_step = 0.0, 1.0, 0.01
    log_categories = CATEGORIES
    # FMI 3.0: step() may end a step early when the master allows it (mightReturnEarlyFromDoStep)
    might_return_early = False
    _hidden: frozenset[int] = frozenset()  # FMI 2.0: the FMI 3.0-only variables' references

    def early_return_allowed(self) -> bool:
        """The FMI 3.0 master allowed early return at instantiation (the C layer's flag)."""
        return bool(self._ctl[CTL_EARLY_RETURN_ALLOWED])

    def __init__(self, instance_name: str = "", resources: str | None = None,
                 visible: bool = False, guid: str = "") -> None:
        self.instance_name = instance_name
        self.resources = resources
        self.visible = visible
        self.fmi_guid = guid
        self.modelName = type(self).__name__
        self.fmi_version = 2  # the FMI version whose names the messages use (_fmi_use_version)
        self.log_queue: list[Message] = []
        self.fmi_vars: list[Var] = []
        self.by_name: dict[str, Var] = {}
        self.values: dict[str, Any] = {}
        self.mode = INSTANTIATED
        self.time = 0.0
        self.start_time = 0.0
        self.core: Any = None
        self._dirty = True  # parameters changed since the core was built
        self._lazy: dict[str, Callable[[], Any]] = {}
        self._all_lazy: frozenset[str] = frozenset()
        self._feedthrough: frozenset[str] = frozenset()
        self._stale: frozenset[str] = frozenset()
        self._certificates: list[tuple[Callable[[Any], bool], tuple[str, ...]]] = []
        self._timed = False  # the core has a time t that follows the master's clock
        # FMI 3.0's array outputs (declare3): not in fmi_vars, so the FMI 2.0 FMU, the value
        # buffers and the state blobs never see them; computed from the core when read
        self.fmi3_arrays: list[Var] = []
        self._array_fns: dict[int, Callable[[], Any]] = {}
        # their value buffers for the C layer (_fmi_arrays): elements and a freshness byte each
        self._abufs: dict[int, tuple[array, array]] = {}
        # FMI 3.0 array views (array_view): vr -> the scalar variables it holds, row-major
        self._views: dict[int, tuple[str, ...]] = {}
        self._array_inputs: frozenset[int] = frozenset()
        self.declare()
        self._starts = dict(self.values)
        self._plan_output_checks()
        self._init_buffers()
        self._expose()

    def _expose(self) -> None:
        """The variables the FMU's version has: FMI 2.0 has no get, set or buffer of the FMI
        3.0-only ones (FMI 2.0 is the default, until _fmi_use_version(3))."""
        self._hidden = frozenset(v.vr for v in self.fmi_vars
                                 if v.fmi3_only and self.fmi_version == 2)
        self._names = {kind: {v.vr: v.name for v in self.fmi_vars
                              if v.type == kind and v.vr not in self._hidden}
                       for kind in ("Real", "Integer", "Boolean", "String")}
        self._buffered = [v for v in self.fmi_vars
                          if v.type != "String" and v.vr not in self._hidden]

    # --- value buffers read by the C layer ------------------------------------------------
    def _init_buffers(self) -> None:
        """The C layer serves fmi2GetReal/Integer/Boolean from these without calling Python
        and stores fmi2SetReal/... of plain inputs into them (c/georotor_core.c)."""
        n = len(self.fmi_vars)
        self._kinds = b"".join(_KIND[v.type] for v in self.fmi_vars)
        self._rbuf = array("d", bytes(8 * n))
        self._ibuf = array("i", bytes(4 * n))
        self._flags = array("B", bytes(n))
        self._ctl = array("B", bytes(4))
        # inputs the C layer may store itself: no check beyond finiteness, and no output
        # depends on an input directly (a set must make such outputs stale: Python does that)
        self._direct = () if self._feedthrough else tuple(
            (v.name, v.vr, v.type) for v in self.fmi_vars
            if v.causality == "input" and v.type != "String" and v.check is None
            and v.range is None)
        self._direct_vrs = frozenset(vr for _, vr, _ in self._direct)
        # after an OK step the C layer copies these from self.values into the buffer (the
        # outputs read() writes) and marks the lazy ones not fresh (the next get asks Python)
        self._step_outputs = tuple((v.vr, v.name) for v in self.fmi_vars
                                   if v.causality == "output" and v.type == "Real"
                                   and v.name not in self._lazy)
        self._lazy_vrs = tuple(self.by_name[name].vr for name in self._lazy)

    def _fmi_buffers(self) -> tuple:
        """For the C layer, once per instance: (kinds, reals, ints, flags, ctl, step_outputs,
        lazy_vrs, direct_inputs). Contract: after _fmi_do_step only the step outputs and the
        lazy outputs have changed; any other change of a value goes through _publish."""
        return (self._kinds, self._rbuf, self._ibuf, self._flags, self._ctl,
                self._step_outputs, self._lazy_vrs, self._direct)

    def _publish(self) -> None:
        """Every Real, Integer and Boolean value into the buffers, flagged as the mode allows:
        fresh (served by C) in stepComplete and terminated unless a lazy output is stale;
        direct sets of plain inputs where an input may be set; and the array outputs."""
        if self._abufs:
            self._publish_arrays()
        v, rb, ib, fl = self.values, self._rbuf, self._ibuf, self._flags
        readable = self.mode in (STEP_COMPLETE, TERMINATED)
        direct = self.mode in (INSTANTIATED, INITIALIZATION, STEP_COMPLETE)
        stale, direct_vrs = self._stale, self._direct_vrs
        for var in self._buffered:
            x = v[var.name]
            if var.type == "Real":
                rb[var.vr] = x
            else:
                ib[var.vr] = int(x)
            f = F_FRESH if readable and var.name not in stale else 0
            if direct and var.vr in direct_vrs:
                f |= F_DIRECT_SET
            fl[var.vr] = f

    def _publish_values(self, names) -> None:
        """These values (just set or computed) into the buffers, fresh where the mode allows."""
        readable = self.mode in (STEP_COMPLETE, TERMINATED)
        for name in names:
            var = self.by_name[name]
            if var.type == "String":
                continue
            if var.type == "Real":
                self._rbuf[var.vr] = self.values[name]
            else:
                self._ibuf[var.vr] = int(self.values[name])
            if readable and name not in self._stale:
                self._flags[var.vr] |= F_FRESH

    # --- declarations (subclasses) -----------------------------------------------------
    def declare(self) -> None:
        raise NotImplementedError

    def declare3(self) -> None:
        """FMI 3.0's extra variables (:meth:`array_output`), declared when an FMU says it is
        FMI 3.0 (:meth:`_fmi_use_version`); none by default."""

    def array_output(self, name: str, size: int, description: str,
                     value: Callable[[], Any]) -> Var:
        """An FMI 3.0 array output of ``size`` Float64 elements (a Dimension of that start),
        ``value()``: its elements from the core (a sequence of that length). Its value
        reference follows the FMI 3.0 time's (:attr:`time_vr`)."""
        vr = self.time_vr + 1 + len(self.fmi3_arrays)
        var = Var(name, "Real", "output", "continuous", 0.0, description, None, "calculated",
                  None, None, vr)
        var.size = size
        self.fmi3_arrays.append(var)
        self._array_fns[vr] = value
        self._abufs[vr] = (array("d", bytes(8 * size)), array("B", bytes(1)))
        return var

    def array_view(self, name: str, shape: tuple[int, ...], elements: Sequence[str],
                   description: str) -> Var:
        """An FMI 3.0 array of the scalar variables ``elements`` (in row-major order of
        ``shape``), all inputs or all outputs of one unit: the same storage seen whole, so a
        get gives the scalars' values and a set of an input array sets the scalars (each
        element with the scalar's checks; of two sets of one scalar the later wins, in call
        order). Its value reference follows the FMI 3.0 time's (:attr:`time_vr`)."""
        elements = tuple(elements)
        vars_ = [self.by_name[n] for n in elements]
        (causality,) = {v.causality for v in vars_}
        (unit,) = {v.unit for v in vars_}
        if math.prod(shape) != len(elements) or causality not in ("input", "output"):
            raise ValueError(f"{name}: {len(elements)} {causality}s for the shape {shape}")
        if causality == "output":
            var = self.array_output(name, len(elements), description,
                                    lambda: [self.values[n] for n in elements])
        else:
            vr = self.time_vr + 1 + len(self.fmi3_arrays)
            var = Var(name, "Real", "input", "continuous", 0.0, description, None, None,
                      None, None, vr)
            var.size = len(elements)
            self.fmi3_arrays.append(var)
            self._array_fns[vr] = lambda: [self.values[n] for n in elements]
            self._array_inputs = self._array_inputs | {vr}
        var.unit, var.shape, var.start = unit, tuple(shape), [v.start for v in vars_]
        self._views[var.vr] = elements
        return var

    def _expand_views(self, kind: str, vrs: list[int], values: list
                      ) -> tuple[list[int], list] | str:
        """An FMI 3.0 set that references input arrays (:meth:`array_view`) as a set of their
        scalars, (vrs, values) one an element; or the message refusing it (a count of values
        that is not the referenced variables' elements, a non-finite element: nothing is set)."""
        sizes = [len(self._views[vr]) if vr in self._views else 1 for vr in vrs]
        if len(values) != sum(sizes):
            named = ", ".join(f"{self._array_name(vr)!r} {n}" for vr, n in zip(vrs, sizes)
                              if vr in self._views)
            return (f"fmi2Set{kind}: nValues is {len(values)}, but the {len(vrs)} variables "
                    f"referenced have {sum(sizes)} values (elements: {named})")
        out_vrs: list[int] = []
        out_values: list = []
        it = iter(values)
        for vr in vrs:
            if vr not in self._views:
                out_vrs.append(vr)
                out_values.append(next(it))
                continue
            for i, scalar in enumerate(self._views[vr]):
                x = next(it)
                if not _finite(x):
                    var = next(a for a in self.fmi3_arrays if a.vr == vr)
                    return (f"fmi2Set{kind}: {var.name}[{i}] (element {i} of {var.size}, "
                            f"row-major from 0, shape {' x '.join(map(str, var.shape))}: "
                            f"{scalar}) must be a finite number, got {x!r}")
                out_vrs.append(self.by_name[scalar].vr)
                out_values.append(x)
        return out_vrs, out_values

    def _array_name(self, vr: int) -> str:
        """The name of the FMI 3.0 array of this value reference."""
        return next(a.name for a in self.fmi3_arrays if a.vr == vr)

    def _fmi_arrays(self) -> tuple:
        """For the C layer, once per instance: (vr, elements, fresh) of each array output;
        the C layer serves a get from ``elements`` while ``fresh[0]`` is 1 (after a step, or
        once a get computed them), else asks Python."""
        return tuple((vr, *bufs) for vr, bufs in self._abufs.items())

    def _publish_arrays(self) -> None:
        """Each array output into its buffer, fresh if the mode lets a get read it and every
        element is finite (else a get asks Python, which names what is wrong)."""
        readable = self.mode in (STEP_COMPLETE, TERMINATED)
        for var in self.fmi3_arrays:
            if var.vr not in self._abufs:  # an input view: served by Python (no buffer)
                continue
            elements, fresh = self._abufs[var.vr]
            fresh[0] = 0
            if readable and self.core is not None:
                got = np.asarray(self._array_fns[var.vr](), dtype=float)
                if got.shape == (var.size,) and np.isfinite(got).all():
                    np.frombuffer(elements, dtype=float)[:] = got
                    fresh[0] = 1

    def _array_values(self, var: Var) -> list[float]:
        """An array output's elements, checked: as many as declared, finite."""
        got = [float(x) for x in self._array_fns[var.vr]()]
        if len(got) != var.size:
            raise GeorotorError(var.name, f"this FMU declares {var.size} elements (its FMI 3.0 "
                                f"Dimension), the model gives {len(got)}: choose a model of "
                                f"{var.size} or build the FMU for this one")
        if not all(math.isfinite(x) for x in got):
            raise NonFiniteError(var.name, "an element is not a finite number")
        return got

    def build(self) -> Any:
        """The core object from the current parameters (raise GeorotorError if bad)."""
        raise NotImplementedError

    def step(self, t: float, H: float) -> float | None:
        """Advance the core from t over H with the current inputs. None: the step reached
        t + H; or (FMI 3.0, might_return_early, the master allowing it) the time in (t, t + H)
        where it ended early."""
        raise NotImplementedError

    def read(self) -> None:
        """Copy the core's outputs into self.values."""
        raise NotImplementedError

    def core_state(self) -> dict:
        return self.core.get_state() if self.core is not None else {}

    def set_core_state(self, state: dict) -> None:
        if self.core is not None and state:
            self.core.set_state(state)

    def add(self, name: str, type: str, causality: str, variability: str, start: Any,
            description: str = "", unit: str | None = None, initial: str | None = None,
            check: Range | Callable[[Any], Any] | None = None) -> Var:
        rng = check if isinstance(check, Range) else None
        fn = None if isinstance(check, Range) else check
        var = Var(name, type, causality, variability, start, description, unit, initial, rng,
                  fn, len(self.fmi_vars))
        self.fmi_vars.append(var)
        self.by_name[name] = var
        self.values[name] = start
        return var

    def parameter(self, name: str, start: Any, description: str, unit: str | None = None,
                  check: Range | Callable[[Any], Any] | None = None, type: str = "Real",
                  max_length: int | None = None) -> Var:
        """A fixed parameter; ``check``: its accepted Range (also its min/max in the model
        description) or a function raising GeorotorError; ``max_length``: of a String (default
        variables.MAX_STRING)."""
        var = self.add(name, type, "parameter", "fixed", start, description, unit, None, check)
        if max_length is not None:
            var.max_length = max_length
        return var

    def input(self, name: str, description: str, unit: str | None = None,
              start: float = 0.0) -> Var:
        return self.add(name, "Real", "input", "continuous", start, description, unit)

    def drive_inputs(self) -> None:
        """The parameter ``drive`` and the shaft inputs of a rotor driven by a shaft source
        (UnbalanceForcing, SpeedProfile): phi extrapolated as phi + phi_dot (t - t_k) over a
        step, phi_ddot held (the tangential part of the unbalance force in a run-up)."""
        self.parameter("drive", False, "unbalance from the shaft angle inputs phi, phi_dot "
                       "instead of Omega t", None, None, type="Boolean")
        self.input("phi", "shaft angle (used when drive = true)", "rad")
        self.input("phi_dot", "shaft speed (used when drive = true)", "rad/s")
        self.input("phi_ddot", "shaft angular acceleration (used when drive = true; held over "
                   "a step: the tangential part of the unbalance force in a run-up)", "rad/s2")

    def state_output(self, name: str, description: str, unit: str | None = None) -> Var:
        """A state as an output with initial="exact": settable before initialization."""
        return self.add(name, "Real", "output", "continuous", 0.0, description, unit, "exact")

    def output(self, name: str, description: str, unit: str | None = None) -> Var:
        return self.add(name, "Real", "output", "continuous", 0.0, description, unit,
                        "calculated")

    def calculated_parameter(self, name: str, description: str, unit: str | None = None,
                             type: str = "Real") -> Var:
        return self.add(name, type, "calculatedParameter", "fixed",
                        "" if type == "String" else 0, description, unit, "calculated")

    def package_path(self, *parts: str) -> Path | None:
        """A path inside this instance's own copy of the package (resources/<package>/...;
        None in-process, where the package's own files are used): a master may delete the
        folder of an FMU's first instance while later ones run."""
        if not self.resources:
            return None
        return Path(self.resources, type(self).__module__.split(".")[0], *parts)

    def v(self, name: str) -> Any:
        return self.values[name]

    def lazy(self, name: str, fn: Callable[[], Any], depends_on: tuple[str, ...] = (),
             kind: str = "dependent") -> None:
        """Compute output ``name`` only when a master asks for it (after each read()).

        ``depends_on``: the inputs it depends on directly (an algebraic element such as a
        bearing): setting one of them makes it stale too, and the model description declares
        the dependency (``kind``: its FMI dependenciesKind)."""
        self._lazy[name] = fn
        self._all_lazy = frozenset(self._lazy)
        if depends_on:
            var = self.by_name[name]
            var.depends_on, var.depends_kind = tuple(depends_on), kind
            self._feedthrough = self._feedthrough | {name}

    def certify(self, attribute: str, names: tuple[str, ...]) -> None:
        """Outputs ``names`` are certainly finite whenever the core's ``attribute`` is True (a
        cheap bound the core keeps, e.g. on the state's norm): the output check after a step
        then neither reads nor computes them. When it is False they are computed and checked."""
        self._certificates.append((attrgetter(f"core.{attribute}"), tuple(names)))

    def _plan_output_checks(self) -> None:
        """What :meth:`_check_outputs` looks at: the numeric outputs read() writes (eager) and
        the lazy ones, minus those a certificate covers."""
        covered = {n for _, names in self._certificates for n in names}
        numeric = [v for v in self.fmi_vars if v.type in ("Real", "Integer")]
        outputs = [v.name for v in numeric if v.causality == "output" and v.name not in covered]
        eager = self._eager = tuple(n for n in outputs if n not in self._lazy)
        self._eager_get = itemgetter(*eager, eager[0]) if eager else None  # always a tuple
        self._lazy_checked = tuple(n for n in outputs if n in self._lazy)
        self._calculated = tuple(v.name for v in numeric if v.causality == "calculatedParameter")
        # the hot path's shortcut: one certificate covering every output, nothing else to check
        only = len(self._certificates) == 1 and not eager and not self._lazy_checked
        self._sole_certificate = self._certificates[0][0] if only else None

    def _check_outputs(self, calculated: bool = False) -> None:
        """NonFiniteError naming every output (and, with ``calculated``, calculated parameter)
        that is not a finite number; lazy outputs a certificate does not cover are computed
        here (and kept: a master reading them pays nothing more)."""
        values = self.values
        get = self._eager_get
        # hypot: inf if a value is inf, nan if one is nan (one C call for the common case of
        # all finite); inf too if the norm itself exceeds the double range: then each value
        # is checked below, so no finite output is refused
        suspect = get is not None and not math.isfinite(math.hypot(*get(values)))
        todo = self._lazy_checked
        for certificate, names in self._certificates:
            if not certificate(self):
                todo += names
        if not (suspect or todo or calculated):
            return
        names = list(self._calculated) if calculated else []
        if suspect:
            names += self._eager
        stale = self._stale
        for name in todo:
            if name in stale:
                values[name] = self._lazy[name]()
                stale = stale - {name}
            names.append(name)
        self._stale = stale
        bad = [n for n in names if not _finite(values[n])]
        if bad:
            listed = ", ".join(f"{n} = {values[n]!r}" for n in bad)
            raise NonFiniteError("output" if len(bad) == 1 else "outputs",
                                 f"{listed}: not a finite number")

    def _read(self) -> None:
        self.read()
        self._stale = self._all_lazy

    # --- logging ------------------------------------------------------------------------
    def log(self, msg: str, status: int = OK, category: str | None = None) -> None:
        if self.fmi_version == 3:
            msg = fmi3_text(msg)
        self.log_queue.append(Message(status, category or _CATEGORY.get(status, "logAll"), msg))

    def _error(self, message: str) -> int:
        self.log(message, ERROR)
        return ERROR

    def _guard(self, fn: Callable[[], int | None], where: str) -> int:
        """Run fn; GeorotorError and any other exception become fmi2Error plus a message."""
        try:
            r = fn()
            return OK if r is None else r
        except Exception as e:  # never let Python errors escape into the host
            return self._refuse(where, e)

    def _refuse(self, where: str, e: Exception) -> int:
        """fmi2Error with the message of ``e``: a GeorotorError as it is (a non-finite result
        with its likely causes), anything else as an internal error."""
        if isinstance(e, NonFiniteError):
            return self._error(f"{where}: {e}; refused, the instance is unchanged. "
                               f"{self._suspects()}")
        if isinstance(e, GeorotorError):
            return self._error(f"{where}: {e}")
        return self._error(f"{where}: internal error {type(e).__name__}: {e}")

    def _suspects(self) -> str:
        """The numeric parameters and inputs (and, before the end of initialization, the start
        values of the states) whose magnitude is farthest from 1, most extreme first: an
        overflow comes from a value far too large (or a divisor far too small)."""
        starts = self.mode in (INSTANTIATED, INITIALIZATION)
        ranked = []
        for var in self.fmi_vars:
            if var.type not in ("Real", "Integer") or not (
                    var.causality in ("parameter", "input")
                    or (starts and var.initial == "exact")):
                continue
            v = self.values[var.name]
            if v and _finite(v):
                ranked.append((abs(math.log10(abs(float(v)))), var.name, v))
        ranked.sort(key=lambda r: -r[0])
        # String parameters set (a speed table, a model file) may hold the extreme value
        strings = ", ".join(f"{v.name} = {shown(self.values[v.name])}" for v in self.fmi_vars
                            if v.type == "String" and self.values[v.name] != self._starts[v.name])
        strings = f"; set: {strings}" if strings else ""
        if not ranked:
            return f"No parameter or input is nonzero{strings}: an unstable method (h too large)?"
        listed = ", ".join(f"{name} = {v:.6g}" for _, name, v in ranked[:SUSPECTS])
        return (f"Parameters and inputs, most extreme first: {listed}{strings} (or an unstable "
                "method at its step h)")

    def _illegal(self, fn: str, name: str | None = None) -> int:
        return self._error(illegal_message(fn, self.mode, name, self.fmi_version))

    def _ensure_core(self) -> None:
        """Build the core from the parameters if needed, its outputs checked; on failure the
        instance keeps its previous core and values."""
        if self._dirty or self.core is None:
            saved = (self.core, self._dirty, self._timed, self._stale, dict(self.values))
            try:
                self._install(self.build())
            except BaseException:
                self.core, self._dirty, self._timed, self._stale, self.values = saved
                raise

    def _install(self, core: Any, state: dict | None = None) -> None:
        """Make ``core`` this instance's core (restored to ``state`` if given), read and check
        its outputs."""
        self.core = core
        self._timed = hasattr(core, "t")
        if state:
            self.set_core_state(state)
        self._dirty = False
        self._read()
        self._check_outputs(calculated=True)
        for var in self.fmi3_arrays:  # as many elements as the FMU declares, finite
            self._array_values(var)

    def undo_step(self) -> None:
        """Take back the last step of the core (it keeps one step to undo)."""
        self.core.undo()

    # --- FMI functions --------------------------------------------------------------------
    def _fmi_use_version(self, version: int) -> int:
        """The C layer of an FMI ``version`` FMU (2 or 3) says which it is, once, after
        instantiation: the calls (the same table, sequence.py) and the FMU states (the same
        blobs) do not change; the messages name that version's calls, types and states."""
        if version not in (2, 3):
            return self._error(f"_fmi_use_version: FMI version {version!r} is not 2 or 3")
        if version == 3 and self.fmi_version != 3:
            self.declare3()
        self.fmi_version = version
        self._expose()
        return OK

    def _fmi_setup_experiment(self, tol_defined: int, tol: float, start: float,
                              stop_defined: int, stop: float) -> int:
        if not legal("fmi2SetupExperiment", self.mode):
            return self._illegal("fmi2SetupExperiment")
        if not math.isfinite(start) or (stop_defined and not (stop >= start)):
            return self._error(f"fmi2SetupExperiment: need a finite startTime <= stopTime, "
                               f"got start {start}, stop {stop}")
        self.start_time = float(start)
        return OK

    def _fmi_enter_initialization_mode(self) -> int:
        if not legal("fmi2EnterInitializationMode", self.mode):
            return self._illegal("fmi2EnterInitializationMode")
        self.mode = INITIALIZATION
        self.time = self.start_time
        self._dirty = True
        self._publish()
        return OK

    def _fmi_exit_initialization_mode(self) -> int:
        if not legal("fmi2ExitInitializationMode", self.mode):
            return self._illegal("fmi2ExitInitializationMode")

        def go() -> None:
            self._ensure_core()
            self.mode = STEP_COMPLETE
            self._publish()

        return self._guard(go, "fmi2ExitInitializationMode")

    def _fmi_do_step(self, t: float, H: float, no_set_prior: int) -> int:
        # The hot path of every co-simulation: kept flat (no closures, few calls).
        if self.mode != STEP_COMPLETE:  # = legal("fmi2DoStep", ...), inlined
            return self._illegal("fmi2DoStep")
        time = self.time
        start = abs(self.start_time)
        if t != time:
            scale = abs(time) + start
            tol = TIME_ULPS * (math.ulp(scale) if scale < _INF else ULP_PAST_MAX)
            if not abs(t - time) <= tol:  # (NaN too)
                if not (H > 0.0 and math.isfinite(H)):
                    return self._bad_step(H)
                return self._error(f"fmi2DoStep: currentCommunicationPoint {t!r} differs from "
                                   f"the FMU's time {time!r} (by more than {tol:.3g} s, "
                                   f"{TIME_ULPS:g} ulps)")
        end = t + H
        # (one comparison for the common case; NaN, inf, 0 and negative H fail it too)
        if not (H > MIN_STEP_REL * abs(t) + MIN_STEP_REL * start + MIN_STEP_ABS
                and end < _INF):
            if not (H > 0.0 and math.isfinite(H)):
                return self._bad_step(H)
            return self._error(f"fmi2DoStep: communicationStepSize {H!r} at time {t!r}: the "
                               "end time t + H must be finite and the step above the time "
                               f"resolution there, {MIN_STEP_REL:.3g} (|t| + |startTime|) + "
                               f"{MIN_STEP_ABS:.3g}")
        core = self.core
        timed = self._timed and t != time
        if timed:
            core.t = t  # the master's clock (the core's own sum may differ by rounding)
        try:
            # the core's step is atomic: a refused step has no effect; a step returning early
            # (FMI 3.0, step_until) gives the time it reached
            reached = self.step(t, H)
        except Exception as e:  # never let Python errors escape into the host
            if timed:
                core.t = time
            return self._refuse("fmi2DoStep", e)
        try:
            self.read()
            self._stale = self._all_lazy
            sole = self._sole_certificate
            if sole is None or not sole(self):
                self._check_outputs()
        except Exception as e:  # the outputs: take the step back
            self.undo_step()
            if self._timed:
                core.t = time
            self.read()
            self._stale = self._all_lazy
            return self._refuse("fmi2DoStep", e)
        # the master's clock, not a sum of H: a master computing t = t0 + n H would otherwise
        # drift away from the FMU's sum by ~n eps t and be refused
        if reached is None:
            self.time = end
            if self._ctl[CTL_RETURNED_EARLY]:
                self._ctl[CTL_RETURNED_EARLY] = 0
        else:
            self.time = reached
            self._ctl[CTL_RETURNED_EARLY] = 1
        if self._abufs:  # (FMI 3.0 array outputs)
            self._publish_arrays()
        return OK  # the C layer copies the step outputs into its buffer (_fmi_buffers)

    def _bad_step(self, H: float) -> int:
        return self._error(f"fmi2DoStep: communicationStepSize must be finite and > 0, got {H}")

    def _fmi_terminate(self) -> int:
        if not legal("fmi2Terminate", self.mode):
            return self._illegal("fmi2Terminate")
        self.mode = TERMINATED
        self._publish()
        return OK

    def _fmi_reset(self) -> int:
        self._ctl[CTL_INPUTS_DIRTY] = 0
        self.values = dict(self._starts)
        self.mode = INSTANTIATED
        self.time = self.start_time = 0.0
        self.core = None
        self._dirty = True
        self._timed = False
        self._stale = frozenset()  # lazy outputs need a core: none until the next build
        self._publish()
        return OK

    def _fmi_free(self) -> int:
        self.core = None
        return OK

    def _fmi_get(self, kind: str, vrs: list[int]) -> tuple[int, list]:
        if self.mode == INSTANTIATED:  # = not legal("fmi2Get", ...), inlined: a hot path
            return self._illegal("fmi2Get", f"fmi2Get{kind}"), []
        table = self._names.get(kind, {})
        try:
            names = [table[vr] for vr in vrs]
        except KeyError as e:
            if kind == "Real" and self.fmi_version == 3 and (
                    e.args[0] == self.time_vr or e.args[0] in self._array_fns):
                return self._get_with_time(vrs)
            return self._error(f"fmi2Get{kind}: no {kind} variable has valueReference {e}"), []
        if self.mode == INITIALIZATION:
            status = self._guard(self._ensure_core, f"fmi2Get{kind}")
            if status != OK:
                return status, []
        stale = self._stale
        if stale and not stale.isdisjoint(names):  # isdisjoint: no new set in the common case
            todo = stale.intersection(names)
            for name in todo:
                self.values[name] = self._lazy[name]()
            self._stale = stale - todo
            self._publish_values(todo)  # computed: served from the buffer until the next step
        values = self.values
        return OK, [values[name] for name in names]

    @property
    def time_vr(self) -> int:
        """The value reference of FMI 3.0's independent variable, time (after the model's)."""
        return len(self.fmi_vars)

    def _get_with_time(self, vrs: list[int]) -> tuple[int, list]:
        """An FMI 3.0 get of Float64 values that include the independent variable or array
        outputs: the scalars as any get (the same checks, the core built in initialization
        mode), time where it was asked for, each array's elements in its place (the values
        flattened, as FMI 3.0 passes them)."""
        tvr, fns = self.time_vr, self._array_fns
        status, others = self._fmi_get("Real", [vr for vr in vrs if vr != tvr and vr not in fns])
        if status > WARNING:
            return status, []
        rest = iter(others)
        arrays = {a.vr: a for a in self.fmi3_arrays}
        out: list = []
        try:
            for vr in vrs:
                if vr == tvr:
                    out.append(self.time)
                elif vr in fns:
                    out.extend(self._array_values(arrays[vr]))
                else:
                    out.append(next(rest))
        except Exception as e:
            return self._refuse("fmi2GetReal", e), []
        return status, out

    def _fmi_set(self, kind: str, vrs: list[int], values: list) -> int:
        if not legal("fmi2Set", self.mode):
            return self._illegal("fmi2Set", f"fmi2Set{kind}")
        for vr in vrs:
            if ((vr in self._array_fns and vr not in self._array_inputs)
                    or (vr == self.time_vr and self.fmi_version == 3)):
                name = "time" if vr == self.time_vr else self._array_name(vr)
                return self._error(f"fmi2Set{kind}: {name!r} cannot be set (an output)")
        if kind == "Real" and not self._array_inputs.isdisjoint(vrs):
            got = self._expand_views(kind, vrs, values)
            if isinstance(got, str):
                return self._error(got)
            vrs, values = got
        if len(vrs) != len(values):
            return self._error(f"fmi2Set{kind}: {len(vrs)} references but {len(values)} values")
        staged: dict[str, Any] = {}
        for vr, value in zip(vrs, values):
            if (not 0 <= vr < len(self.fmi_vars) or self.fmi_vars[vr].type != kind
                    or vr in self._hidden):
                return self._error(f"fmi2Set{kind}: no {kind} variable has valueReference {vr}")
            var = self.fmi_vars[vr]
            allowed = var.settable_states
            if self.mode not in allowed:
                what = f"{var.causality} {var.name!r} (variability {var.variability})"
                if not allowed:
                    return self._error(f"fmi2Set{kind}: {what} cannot be set")
                v = self.fmi_version
                return self._error(f"fmi2Set{kind}: {what} cannot be set in state "
                                   f"{state_name(self.mode, v)!r} (allowed in: "
                                   f"{', '.join(state_name(a, v) for a in allowed)})")
            try:
                staged[var.name] = var.accept(value)
            except GeorotorError as e:
                return self._error(f"fmi2Set{kind}: {e}")
        if self._feedthrough and self.core is not None and any(
            self.by_name[n].causality == "input" for n in staged
        ):  # outputs with direct feedthrough change now: checked now
            before = {n: self.values[n] for n in staged}, self._stale
            self.values.update(staged)
            self._stale = self._stale | self._feedthrough
            try:
                self._check_outputs()
            except Exception as e:
                self.values.update(before[0])
                self._stale = before[1] | self._feedthrough
                return self._refuse(f"fmi2Set{kind}", e)
            for name in self._feedthrough:  # not served by C until computed again
                self._flags[self.by_name[name].vr] &= ~F_FRESH & 0xFF
            self._publish_values(self._feedthrough - self._stale)  # (the check computed them)
        else:
            self.values.update(staged)  # all or nothing
        self._publish_values(staged)
        if self.mode in (INSTANTIATED, INITIALIZATION) and any(
            self.by_name[n].causality == "parameter" or self.by_name[n].initial == "exact"
            for n in staged
        ):
            self._dirty = True
        return OK

    def _fmi_status(self, kind: str, which: int) -> tuple[int, Any]:
        if kind == "Real" and which == 2:  # fmi2LastSuccessfulTime
            return OK, self.time
        if kind == "Boolean" and which == 3:  # fmi2Terminated
            return OK, False
        if kind == "Status" and which == 0:  # fmi2DoStepStatus: steps are synchronous
            return OK, OK
        self.log("fmi2Get*Status: status not available (doStep is synchronous)", DISCARD)
        return DISCARD, None

    # --- FMU state: plain data only ---------------------------------------------------
    def _fmi_get_state(self) -> dict:
        computed = self._stale
        for name in computed:  # a state holds current values only
            self.values[name] = self._lazy[name]()
        self._stale = frozenset()
        self._publish_values(computed)
        # a core built before a parameter was set is not the instance's state: the core is
        # rebuilt from the values when the state is restored (at exitInitializationMode)
        fresh = self.core is not None and not self._dirty
        return blobs.make(self.modelName, self.mode, self.time, self.start_time,
                          copy.deepcopy(self.values),
                          copy.deepcopy(self.core_state()) if fresh else None)

    def _fmi_set_state(self, state: Any) -> int:
        def go() -> None:
            s = blobs.validate(state, self.modelName, self.by_name)
            previous = (self.values, self.mode, self.time, self.start_time, self.core, self._dirty,
                        self._stale, self._timed)
            try:
                self.values = copy.deepcopy(s["values"])
                self.mode, self.time, self.start_time = s["mode"], s["time"], s["start_time"]
                if s["core"] is not None:
                    self._install(self.build(), copy.deepcopy(s["core"]))
                    if self._timed and self.core.t != self.time:
                        raise GeorotorError("FMUstate", f"the core's time {self.core.t!r} is "
                                            f"not the FMU's time {self.time!r}")
                else:
                    self.core, self._dirty, self._stale = None, True, frozenset()
            except Exception:
                (self.values, self.mode, self.time, self.start_time, self.core,
                 self._dirty, self._stale, self._timed) = previous
                raise
            self._publish()

        return self._guard(go, "fmi2SetFMUstate")

    def _fmi_serialize(self, state: Any) -> bytes:
        return blobs.to_bytes(state)

    def _fmi_deserialize(self, blob: bytes) -> dict | None:
        try:
            return blobs.from_bytes(blob, self.modelName, self.by_name, self.state_bytes_limit())
        except Exception as e:
            self._refuse("fmi2DeSerializeFMUstate", e)
            return None

    def state_bytes_limit(self) -> int:
        """The largest state blob this model can make (:func:`.state.bytes_limit`)."""
        return blobs.bytes_limit(self.fmi_vars)

    # --- modelDescription.xml ------------------------------------------------------
    def description(self, guid: str, generation_date: str = "") -> Description:
        return Description(self.modelName, guid, self.description_text,
                           generation_date=generation_date,
                           default_experiment=(self.default_start, self.default_stop,
                                               self.default_step),
                           log_categories=dict(self.log_categories),
                           might_return_early=self.might_return_early)

    def to_xml(self, guid: str, generation_date: str = "", fmi_version: int = 2) -> Element:
        if fmi_version == 3:
            self._fmi_use_version(3)  # its extra variables (declare3)
        return model_description(self.description(guid, generation_date), self.fmi_vars,
                                 fmi_version, self.fmi3_arrays)
