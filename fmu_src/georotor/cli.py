"""The ``georotor`` command line (console script ``georotor = georotor.cli:main``).

``georotor sweep --fmu models/JeffcottRotor.fmu --param Omega=0.9:1.1:41
--param method=verlet,midpoint,heun,exp-strang --t-end 2000 --out DIR
[--output NAME,...] [--stat rms|amplitude] [--step H] [--workers N | --scheduler ADDRESS]
[--rig]``: the product of the ``--param`` values through the FMU on dask
(:func:`georotor.sweeps.sweep`), ``DIR/sweep.csv`` and ``DIR/sweep.png``.

``georotor campbell --model NAME|PATH.npz --speeds a:b:n [--modes k] [--method M --h H]
--out DIR``: ``DIR/campbell.csv`` and ``DIR/campbell.png`` (:func:`georotor.analysis.campbell`).

``georotor unbalance --model NAME|PATH.npz --node N --me ME [--phase P] --probe P
--speeds a:b:n --out DIR``: ``DIR/unbalance.csv`` and ``DIR/unbalance.png``
(:func:`georotor.analysis.unbalance_response`).

``georotor export-ross MODULE:OBJECT [--speeds a:b:n] [--speed W] [--probe N] [--unbalance N]
--out FILE.npz``: a ROSS rotor as a model file (:func:`georotor.host.ross.from_ross`).

``georotor build-fmu --out DIR [--no-ssp] [--fmi-version 2|3]``: every FMU and the systems' SSPs
(:mod:`georotor.build`); ``georotor build-fmu --model NAME|PATH.npz --ports bearings|N[,N...]
[--name NAME] --out DIR``: one model's FERotor with ports (:mod:`georotor.build.variants`).

A value spec is a range ``a:b:n`` (n points from a to b inclusive) or a list ``x,y,z``.
``georotor --version`` prints the version; ``georotor`` alone lists the commands (status 2).

sweep, campbell and unbalance show a progress bar on stderr when it is a terminal (none in a
pipe or with ``--no-progress``) and compute with ``--blas-threads N`` BLAS threads (default
georotor.host.console.BLAS_THREADS, 1; 0 keeps the library's own). A missing optional extra
(dask.distributed for sweep, ROSS for export-ross) is bad input: status 2, naming the extra
and its pip command.

What every command guarantees: bad input is one line on stderr and exit status 2 (a usage
error) before any work starts, including an output directory that cannot be written; a
failure while working is one line and status 1; never a traceback. Rows are appended to the
CSV as they finish, so a crash or a kill keeps them; the finished CSV is then rewritten in
input order. Grids are capped, ranges and lists alike (``--max-points``, ``--max-speeds`` go
past the cap); so are the steps of a sweep's point, its workers and its scheduler timeout, and
every number is checked against what a double and the model allow (campbell's --h, the
speeds, the unbalance). Ctrl-C keeps what finished (exit status 130) and says so in one line;
a second Ctrl-C is ignored while that is written.

Each subcommand is a pair of functions, ``_<name>_parser`` and ``_<name>_command``, listed in
COMMANDS: adding one is adding a pair and a row.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .errors import GeorotorError
from .host.console import (
    MissingExtra,
    add_run_options,
    blas_threads,
    progress,
    require_extra,
    whole_number,
)
from .host.interrupt import fired as interrupt_fired
from .host.interrupt import first_interrupt_only

# A Campbell diagram or a Bode plot reads well with a few hundred speeds; each speed is an
# eigen-decomposition (or a solve) of the whole model, so 10 000 keeps a mistyped n (1e6)
# from running for days on a large model. --max-speeds goes past it.
MAX_SPEEDS = 10_000


# A value that starts with '-' is taken for an option unless it looks like a negative number;
# argparse's own pattern misses the exponent and the special values (--phase -1e-3, --speeds
# -5e-324 were "expected one argument").
_NEGATIVE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.I)


class _Parser(argparse.ArgumentParser):
    """argparse under the command line's contract: a usage error is one line on stderr (the
    usage itself is in --help), exit status 2; negative numbers in any notation are values."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _fail(command: str, message: str, status: int = 1) -> int:
    """One line on stderr; the exit status."""
    print(f"georotor {command}: {'error: ' if status == 2 else ''}{message}", file=sys.stderr)
    return status


def _warn(command: str, message: str) -> None:
    print(f"georotor {command}: warning: {message}", file=sys.stderr)


_positive_int = whole_number(1)


def _real(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def _names(values: Sequence[str]) -> list[str]:
    """``a,b`` given once or repeated, as one list."""
    return [n.strip() for v in values for n in v.split(",") if n.strip()]


# --- sweep ---------------------------------------------------------------------------------
def _sweep_parser(sub: Any) -> argparse.ArgumentParser:
    sp = sub.add_parser(
        "sweep", help="sweep FMU parameters on dask (sweep.csv and sweep.png)",
        description="Run the product of the --param values, one fmpy run of the FMU per "
        "point, on a local cluster of worker processes or a running dask scheduler.")
    sp.add_argument("--fmu", required=True, help="the FMU (e.g. models/JeffcottRotor.fmu)")
    sp.add_argument("--param", action="append", default=[], metavar="NAME=SPEC",
                    help="a swept parameter: a:b:n (n points, ends included) or x,y,z; "
                    "repeat for more (their product is swept)")
    sp.add_argument("--output", action="append", default=[], metavar="NAME[,NAME...]",
                    help="FMU outputs to record as max_abs_NAME (default: q1, q2, energy where "
                    "the FMU has them, else all its outputs); the plot shows the first")
    sp.add_argument("--stat", action="append", default=[], metavar="rms|amplitude",
                    help="also record rms_NAME (root mean square over the run) or amp_NAME "
                    "(the harmonic at the forcing frequency Omega, fitted over the steady "
                    "window)")
    sp.add_argument("--steady-from", type=_real, default=None, metavar="T",
                    help="start of the steady window of --stat amplitude [s] (default: the "
                    "second half of the run)")
    sp.add_argument("--t-end", type=_real, default=None,
                    help="stop time [s] (default: the FMU's DefaultExperiment stopTime)")
    sp.add_argument("--step", type=_real, default=None,
                    help="communication (output) step [s] (default: DefaultExperiment step)")
    where = sp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="worker processes of the local cluster (default: cores)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a running dask scheduler, e.g. tcp://10.0.0.5:8786")
    sp.add_argument("--scheduler-timeout", type=_real, default=None, metavar="S",
                    help="the longest wait for any answer of the scheduler [s] (default 30)")
    sp.add_argument("--rig", action="store_true",
                    help="run each point through the co-simulated rig (georotor.host.cosim)")
    sp.add_argument("--no-refine", action="store_true",
                    help="no extra points near each method's omega_h (FMUs declaring omega_h, "
                    "Omega swept)")
    sp.add_argument("--max-points", type=_positive_int, default=None, metavar="N",
                    help="run sweeps of more points than the cap (default 100000)")
    sp.add_argument("--out", required=True, help="output directory")
    add_run_options(sp)
    return sp


def _sweep_command(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``georotor sweep``; ``ap`` is its subparser (usage errors name the subcommand)."""
    from .host.table import RowJournal, writable_dir
    from .sweeps import (
        MAX_POINTS,
        SweepInterrupted,
        SweepLost,
        choose_outputs,
        fmu_info,
        parse_params,
        plot_sweep,
        result_columns,
        sweep,
    )
    from .sweeps.cluster import SCHEDULER_TIMEOUT, check_address, check_timeout, check_workers
    from .sweeps.run import check_stat_names, check_steps

    cmd = "sweep"
    try:
        require_extra("sweep", "georotor sweep")
    except MissingExtra as e:
        return _fail(cmd, str(e), 2)
    max_points = args.max_points or MAX_POINTS
    timeout = SCHEDULER_TIMEOUT if args.scheduler_timeout is None else args.scheduler_timeout
    try:
        info = fmu_info(args.fmu)
        params = parse_params(args.param, info.variables, max_points)
        if not params:
            raise GeorotorError("--param", "give at least one NAME=SPEC; settable: "
                                + ", ".join(info.variables))
        t_end = args.t_end if args.t_end is not None else info.stop_time
        if t_end is None:
            raise GeorotorError("--t-end", "is needed (the FMU has no DefaultExperiment "
                                "stopTime)")
        if args.workers is not None:
            check_workers(args.workers, "--workers")
        check_timeout(timeout, "--scheduler-timeout")
        step = args.step if args.step is not None else info.step
        if step is not None and step > 0 and t_end > info.start_time:  # (else sweep() says)
            check_steps(info.start_time, t_end, step, ("--t-end", "--step"))
        if args.scheduler is not None:
            check_address(args.scheduler)
        outputs = choose_outputs(info, _names(args.output))
        stats = check_stat_names(dict.fromkeys(_names(args.stat)))
        columns = tuple(params) + result_columns(outputs, stats)
        out = writable_dir(args.out)
    except GeorotorError as e:
        return _fail(cmd, str(e), 2)
    csv_path, png_path = out / "sweep.csv", out / "sweep.png"
    journal = RowJournal(csv_path, columns)
    status = 0
    try:
        table = sweep(info.path, params, t_end, step=args.step, workers=args.workers,
                      scheduler=args.scheduler, rig=args.rig, progress=not args.no_progress,
                      outputs=outputs, stats=stats, t_steady=args.steady_from,
                      refine=not args.no_refine, max_points=max_points,
                      on_row=lambda i, row: journal.append(row), timeout=timeout,
                      blas_threads=args.blas_threads)
    except SweepInterrupted as e:
        table, status = e.table, 130
    except KeyboardInterrupt:  # before the first point was submitted: nothing to keep
        journal.close()
        print(f"interrupted: {journal.count} rows kept in {csv_path} (as they finished); no "
              "picture" if journal.count else "interrupted before the sweep started; nothing "
              "computed", file=sys.stderr)
        return 130
    except SweepLost as e:
        table, status = e.table, 1
        _fail(cmd, str(e))
    except GeorotorError as e:  # bad input (2), or a scheduler that failed (1)
        journal.close()
        return _fail(cmd, str(e), 1 if journal.count or e.variable == "scheduler" else 2)
    except OSError as e:  # dask's comm errors (a local cluster that cannot start, ...)
        journal.close()
        where = f"the scheduler {args.scheduler}" if args.scheduler else "the local cluster"
        return _fail(cmd, f"cannot use {where}: {e}")
    journal.close()
    table.to_csv(csv_path)  # input order; the CSV first: a second Ctrl-C loses only the PNG
    wrote = str(csv_path)
    try:
        table.check()
    except GeorotorError as e:
        _fail(cmd, f"{e}; wrote {csv_path}")
        status = status or 1
    if len(table) > len(table.failed):
        try:
            plot_sweep(table, png_path)
            wrote = f"{csv_path} and {png_path}"
        except KeyboardInterrupt:
            print("interrupted while plotting: sweep.png not written", file=sys.stderr)
            status = 130
        except GeorotorError as e:
            _fail(cmd, f"{e}: sweep.png not written")
            status = status or 1
    nfail = len(table.failed)
    extra = table.meta.get("refined", 0)
    near = f" ({extra} near omega_h)" if extra else ""
    if status == 130:
        print(f"interrupted: {len(table)} of {table.total} points finished; wrote {wrote}",
              file=sys.stderr)
    elif status == 0:
        print(f"{len(table)} points{near}, {nfail} failed (see the error column); wrote {wrote}"
              if nfail else f"{len(table)} points{near}; wrote {wrote}")
    return status


# --- campbell and unbalance ----------------------------------------------------------------
def _model_parser(sub: Any, name: str, summary: str, description: str
                  ) -> argparse.ArgumentParser:
    """A subcommand on an FE model over speed: --model, --speeds, --max-speeds, --out."""
    p = sub.add_parser(name, help=summary, description=description)
    p.add_argument("--model", required=True, metavar="NAME|PATH.npz",
                   help="a bundled model (rotor_example, rotor_example_with_damping, "
                   "compressor_example) or an .npz with M, K, C, G, dofs_per_node, "
                   "node_positions")
    p.add_argument("--speeds", required=True, metavar="a:b:n",
                   help="shaft speeds [rad/s]: a:b:n (n speeds from a to b) or x,y,z")
    p.add_argument("--max-speeds", type=_positive_int, default=MAX_SPEEDS, metavar="N",
                   help=f"allow more speeds than the cap ({MAX_SPEEDS})")
    p.add_argument("--out", required=True, help="output directory")
    add_run_options(p)
    return p


# (name, help, description) of the subcommands on an FE model over speed
CAMPBELL = ("campbell", "Campbell diagram of an FE rotor (campbell.csv and campbell.png)",
            "Damped natural frequencies of M q'' + (C(W) + W G) q' + K(W) q = 0 over the shaft "
            "speed W, whirl and log dec per mode, and with --method the frequency of each mode "
            "under the method's one-step map at step h (its omega_h).")
UNBALANCE = ("unbalance", "steady unbalance response of an FE rotor (unbalance.csv, .png)",
             "The steady response at the probe node to an unbalance me at a node, Fx = me W^2 "
             "cos(W t + phase), Fy = me W^2 sin(W t + phase), from the harmonic solution with "
             "K(W), C(W): amplitude, phase and orbit semi-major axis over speed.")


def _campbell_parser(sub: Any) -> argparse.ArgumentParser:
    p = _model_parser(sub, *CAMPBELL)
    p.add_argument("--modes", type=_positive_int, default=6, help="modes shown (default 6)")
    p.add_argument("--method", default=None, help="a method name (e.g. midpoint, verlet)")
    p.add_argument("--h", type=_real, default=None, help="its step [s]")
    return p


def _unbalance_parser(sub: Any) -> argparse.ArgumentParser:
    p = _model_parser(sub, *UNBALANCE)
    for opt, what in (("node", "unbalance"), ("probe", "probe")):
        p.add_argument(f"--{opt}", type=int, default=None,
                       help=f"{what} node (ROSS numbering; default: the model file's own)")
    p.add_argument("--me", type=_real, required=True, help="unbalance m e [kg m]")
    p.add_argument("--phase", type=_real, default=0.0, help="unbalance phase [rad]")
    return p


def _tabulate(cmd: str, out: Path, stem: str, columns: Sequence[str],
              compute: Callable[[Callable[[list[dict]], None]], Any],
              plot: Callable[[Any, Path], None], describe: Callable[[Any], str],
              args: argparse.Namespace, speeds: int) -> int:
    """Run ``compute(on_rows)`` (``on_rows`` called once a speed) with every row appended to
    DIR/<stem>.csv as it comes, a bar over the speeds on a terminal, then write the table in
    order and its picture DIR/<stem>.png."""
    from .host.table import RowJournal

    csv_path, png_path = out / f"{stem}.csv", out / f"{stem}.png"
    journal = RowJournal(csv_path, columns)
    bar = progress(speeds, cmd, not args.no_progress, "speed")

    def on_rows(rows: list[dict]) -> None:
        journal.extend(rows)
        bar.update()
        if interrupt_fired():  # a first Ctrl-C that a callback swallowed: stop here
            raise KeyboardInterrupt

    try:
        with blas_threads(args.blas_threads):
            table = compute(on_rows)
    except KeyboardInterrupt:
        print(f"interrupted: {journal.count} rows kept in {csv_path}; no picture",
              file=sys.stderr)
        return 130
    except GeorotorError as e:
        kept = f" ({journal.count} rows kept in {csv_path})" if journal.count else ""
        return _fail(cmd, f"{e}{kept}", 1 if journal.count else 2)
    finally:
        bar.close()
        journal.close()
    table.to_csv(csv_path)
    for w in table.meta.get("warnings", []):
        _warn(cmd, w)
    try:
        plot(table, png_path)
    except KeyboardInterrupt:
        print(f"interrupted while plotting: wrote {csv_path}, not {png_path.name}",
              file=sys.stderr)
        return 130
    print(f"{describe(table)}; wrote {csv_path} and {png_path}")
    return 0


def _speeds_and_out(args: argparse.Namespace, fe: Any) -> tuple[list[float], Path]:
    from .analysis.speed import check_speeds
    from .host.table import writable_dir
    from .sweeps.spec import parse_values

    speeds = parse_values(args.speeds, "Real", "--speeds", args.max_speeds, "--max-speeds")
    check_speeds(speeds, "--speeds", fe)
    return speeds, writable_dir(args.out)


def _campbell_command(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from .analysis.campbell import COLUMNS, campbell
    from .analysis.plot import plot_campbell
    from .rotor.fedata import load

    cmd = "campbell"
    try:
        fe = load(args.model)
        if (args.method is None) != (args.h is None):
            raise GeorotorError("--method" if args.method is None else "--h",
                                "give both --method and --h, or neither")
        if args.method is not None:
            from .core.methods import get_method

            get_method(args.method)
            if not args.h > 0:
                raise GeorotorError("--h", f"must be > 0, got {args.h:g}")
        speeds, out = _speeds_and_out(args, fe)
        if args.method is not None:
            from .analysis.campbell import check_h

            check_h(fe, speeds, args.h, "--h")
    except GeorotorError as e:
        return _fail(cmd, str(e), 2)

    def describe(t: Any) -> str:
        crit = ", ".join(f"{c['speed_rad_s']:.5g} (mode {c['mode']}, {c['whirl']})"
                         for c in t.critical_speeds())
        return (f"{len(speeds)} speeds x {args.modes} modes of {fe.name}; critical speeds "
                f"[rad/s]: {crit or 'none in the range'}")

    return _tabulate(cmd, out, "campbell", COLUMNS,
                     lambda on_rows: campbell(fe, speeds, args.modes, args.method, args.h,
                                              on_rows=on_rows),
                     plot_campbell, describe, args, len(speeds))


def _unbalance_command(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from .analysis.plot import plot_unbalance
    from .analysis.unbalance import COLUMNS, check_unbalance, unbalance_response
    from .rotor.fedata import load

    cmd = "unbalance"
    try:
        fe = load(args.model)
        nodes = {}
        for opt, key in (("node", "unbalance_node"), ("probe", "probe_node")):
            v = getattr(args, opt)
            if v is None:
                if key not in fe.defaults:
                    raise GeorotorError(f"--{opt}", f"is needed: {fe.name!r} has no default "
                                        f"{key} (its nodes are 0..{fe.n_nodes - 1})")
                v = fe.defaults[key]
            nodes[opt] = fe.check_node(f"--{opt}", v)
        if not args.me > 0:
            raise GeorotorError("--me", f"must be > 0 [kg m], got {args.me:g}")
        speeds, out = _speeds_and_out(args, fe)
    except GeorotorError as e:
        return _fail(cmd, str(e), 2)
    grid = (float(fe.speed_grid[0]), float(fe.speed_grid[-1])) if fe.has_speed_grid else None

    def compute(on_rows: Callable[[list[dict]], None]) -> Any:
        t = unbalance_response(fe, nodes["node"], args.me, speeds, nodes["probe"],
                               args.phase, on_rows=on_rows)
        check_unbalance(t)
        return t

    def describe(t: Any) -> str:
        a = t["major_axis_m"]
        k = max(range(len(a)), key=lambda i: a[i] if math.isfinite(a[i]) else -1.0)
        return (f"{len(speeds)} speeds of {fe.name}; largest orbit semi-major axis "
                f"{a[k]:.4g} m at {t['speed_rad_s'][k]:.5g} rad/s")

    return _tabulate(cmd, out, "unbalance", COLUMNS, compute,
                     lambda t, png: plot_unbalance(t, png, grid), describe, args, len(speeds))


# --- export-ross ---------------------------------------------------------------------------
def _export_ross_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "export-ross", help="write a ROSS rotor's matrices as a model file (.npz)",
        description="Write the .npz of any ROSS Rotor (georotor.host.ross.from_ross): M, K(W) "
        "and C(W) on a speed grid, G, Ksdt, node positions, bearing nodes, default nodes and "
        "provenance, reduced to 4 lateral dofs per node. Needs ROSS (pip install "
        "'georotor[ross]').")
    p.add_argument("rotor", metavar="MODULE:OBJECT",
                   help="where the rotor is: a module (importable, or a path to a .py file) "
                   "and a Rotor in it, or a function returning one (e.g. ross:compressor_example)")
    p.add_argument("--speeds", default=None, metavar="a:b:n",
                   help="the coefficient grid [rad/s] of a rotor with speed-dependent bearings "
                   "or seals (default: 15 speeds inside every element's table)")
    p.add_argument("--speed", type=_real, default=None,
                   help="where K and C are evaluated [rad/s] (default: the grid's middle speed; 0 "
                   "without speed dependence)")
    p.add_argument("--probe", type=int, default=None, help="the file's default probe node "
                   "(default: midway between the first two bearings)")
    p.add_argument("--unbalance", type=int, default=None, help="the file's default unbalance "
                   "node (default: the heaviest disk's)")
    p.add_argument("--out", required=True, metavar="FILE.npz", help="the model file to write")
    return p


def _load_object(spec: str) -> Any:
    """MODULE:OBJECT: the object (a function is called without arguments)."""
    import importlib
    import importlib.util

    module, sep, name = spec.rpartition(":")
    if not sep or not module or not name:
        raise GeorotorError("MODULE:OBJECT", f"expected MODULE:OBJECT (e.g. "
                            f"ross:rotor_example), got {spec!r}")
    try:
        if module.endswith(".py") or "/" in module:
            path = Path(module)
            if not path.is_file():
                raise GeorotorError("MODULE:OBJECT", f"no file {module!r}")
            mspec = importlib.util.spec_from_file_location(path.stem, path)
            mod = importlib.util.module_from_spec(mspec)
            sys.modules[path.stem] = mod
            mspec.loader.exec_module(mod)
        else:
            if "" not in sys.path and os.getcwd() not in sys.path:
                sys.path.insert(0, os.getcwd())  # a module of the working directory, as python -m
            mod = importlib.import_module(module)
    except GeorotorError:
        raise
    except ImportError as e:
        raise GeorotorError("MODULE:OBJECT", f"cannot import {module!r}: {e}") from None
    except Exception as e:  # the user's module failed while it ran
        raise GeorotorError("MODULE:OBJECT", f"{module!r} failed while importing: "
                            f"{type(e).__name__}: {e}") from None
    obj: Any = mod
    for part in name.split("."):
        if not hasattr(obj, part):
            raise GeorotorError("MODULE:OBJECT", f"{module!r} has no {name!r}")
        obj = getattr(obj, part)
    return obj


def _export_ross_command(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from .host.ross import quiet

    cmd = "export-ross"
    try:
        with quiet():  # (ROSS prints a REFPROP banner while it is imported)
            ross = require_extra("ross", "georotor export-ross")
    except MissingExtra as e:
        return _fail(cmd, str(e), 2)
    from .host.ross import from_ross
    from .host.table import writable_dir
    from .sweeps.spec import parse_values

    try:
        out = Path(args.out)
        if out.suffix != ".npz":
            raise GeorotorError("--out", f"must be a .npz file, got {args.out!r}")
        writable_dir(out.parent if str(out.parent) else ".")
        speeds = None if args.speeds is None else parse_values(
            args.speeds, "Real", "--speeds", MAX_SPEEDS, "--speeds")
        with quiet():
            obj = _load_object(args.rotor)
            if not isinstance(obj, ross.Rotor) and callable(obj):
                obj = obj()
        if not isinstance(obj, ross.Rotor):
            raise GeorotorError("MODULE:OBJECT", f"{args.rotor!r} is a {type(obj).__name__}, "
                                "not a ross.Rotor (or a function returning one)")
        with quiet():
            notes = from_ross(obj, out, speeds, args.speed, args.probe, args.unbalance,
                              source=args.rotor)
    except GeorotorError as e:
        return _fail(cmd, str(e), 2)
    for n in notes:
        _warn(cmd, n)
    from .rotor.fedata import load

    fe = load(out)
    grid = f", coefficient grid {fe.grid_text()}" if fe.has_speed_grid else ""
    print(f"wrote {out}: {fe.ndof} dofs ({fe.n_nodes} nodes){grid}, default probe node "
          f"{fe.defaults['probe_node']}, unbalance node {fe.defaults['unbalance_node']}")
    return 0


# --- build-fmu -----------------------------------------------------------------------------
def _build_fmu_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "build-fmu", help="build the FMUs and SSPs, or an FERotor with ports for one model",
        description="Build georotor's FMUs (FMI 2.0 co-simulation, linux64, or with "
        "--fmi-version 3 FMI 3.0, x86_64-linux; each validated with "
        "fmpy.validation.validate_fmu) and the systems' SSP files into --out "
        "(georotor.build). With --model: one FERotor FMU carrying that model (FMI 3.0: its "
        "array q sized by the model's dofs); with --ports also a port (displacement and "
        "velocity out; force and its linearization in) at each of the nodes. Needs gcc and "
        "this Python's headers.")
    p.add_argument("--out", required=True, metavar="DIR", help="where the FMUs go")
    p.add_argument("--model", default=None, metavar="NAME|PATH.npz",
                   help="a bundled model (rotor_example, rotor_example_with_damping, "
                   "compressor_example) or a model file: build its FERotor (with --ports: "
                   "with ports)")
    p.add_argument("--ports", default=None, metavar="bearings|N[,N...]",
                   help="'bearings': a port at each of the model's bearings, whose bearing "
                   "and seal coefficients are taken out of K and C (the port's component "
                   "supplies them); or node numbers: ports that add to K and C")
    p.add_argument("--name", default=None, help="the FMU's name (default FERotor_<model>)")
    p.add_argument("--no-ssp", action="store_true", help="the FMUs only, no SSP files")
    p.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                   help="FMI 2.0 (default) or FMI 3.0 co-simulation FMUs; FMI 3.0 ones go "
                   "into DIR/fmi3/ (the same names), without SSP files")
    return p


def _build_fmu_command(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from .build import fmu
    from .build.systems import variants
    from .build.variants import variant
    from .host.table import writable_dir

    cmd = "build-fmu"
    if args.ports is not None and args.model is None:
        return _fail(cmd, "--ports needs --model (the model whose nodes they are); without "
                     "--model every standard FMU is built", 2)
    if args.name is not None and args.model is None:
        return _fail(cmd, "--name names a --model's FMU", 2)
    try:
        out = writable_dir(args.out).resolve()
        if args.model is not None:
            v = variant(args.model, args.ports, args.name, tuple(fmu.all_models()))
    except GeorotorError as e:
        return _fail(cmd, str(e), 2)
    version = args.fmi_version
    where = out / fmu.FMI3_DIR if version == 3 else out
    try:
        if args.model is not None:
            fmu.build(where, models=[], variants=(v,), fmi_version=version)
        elif args.no_ssp or version == 3:
            fmu.build(where, variants=tuple(variants()), fmi_version=version)
        else:
            fmu.build_all(out)
    except fmu.BuildError as e:
        return _fail(cmd, str(e))
    return 0


# --- the command table ---------------------------------------------------------------------
Command = tuple[str, Callable[[Any], argparse.ArgumentParser],
                Callable[[argparse.ArgumentParser, argparse.Namespace], int]]
COMMANDS: tuple[Command, ...] = (
    ("sweep", _sweep_parser, _sweep_command),
    ("campbell", _campbell_parser, _campbell_command),
    ("unbalance", _unbalance_parser, _unbalance_command),
    ("export-ross", _export_ross_parser, _export_ross_command),
    ("build-fmu", _build_fmu_parser, _build_fmu_command),
)


def _parsers() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The top-level parser and its subcommands' parsers (usage errors name the command)."""
    from . import __version__

    ap = _Parser(prog="georotor", description="georotor command line tools")
    ap.add_argument("--version", action="version", version=f"georotor {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    return ap, {name: add(sub) for name, add, _ in COMMANDS}


def command_list(ap: argparse.ArgumentParser) -> str:
    """The commands, one line each with its summary (what ``georotor`` alone prints)."""
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    rows = [(c.dest, c.help or "") for c in sub._choices_actions]
    width = max(len(name) for name, _ in rows)
    return "\n".join(["usage: georotor COMMAND [options]   (georotor COMMAND --help: its "
                      "options; georotor --version)", "", "commands:"]
                     + [f"  {name:<{width}}  {text}" for name, text in rows])


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status. An unexpected error is
    one line too (GEOROTOR_TRACEBACK=1 shows the traceback, for a bug report)."""
    ap, parsers = _parsers()
    args = ap.parse_args(argv)
    if args.command is None:  # a usage error whose message is what there is to run
        print(command_list(ap), file=sys.stderr)
        return 2
    run = {name: fn for name, _, fn in COMMANDS}[args.command]
    try:
        # the first Ctrl-C stops the work, later ones cannot break the writing of what
        # finished (georotor.host.interrupt); SIGINT stays ignored until the process exits
        with first_interrupt_only(keep=True):
            return run(parsers[args.command], args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if os.environ.get("GEOROTOR_TRACEBACK"):
            raise
        return _fail(args.command, f"internal error: {type(e).__name__}: {e} (please report "
                     "it; GEOROTOR_TRACEBACK=1 shows where)")


if __name__ == "__main__":
    raise SystemExit(main())
