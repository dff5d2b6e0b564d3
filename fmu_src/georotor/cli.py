"""The ``georotor`` command line (console script ``georotor = georotor.cli:main``).

``georotor sweep --fmu models/JeffcottRotor.fmu --param Omega=0.9:1.1:41
--param method=verlet,midpoint,heun,exp-strang --t-end 2000 --out DIR
[--step H] [--workers N | --scheduler ADDRESS] [--rig]``

runs the product of the ``--param`` values through the FMU on dask (:func:`georotor.sweeps.sweep`)
and writes ``DIR/sweep.csv`` and ``DIR/sweep.png``. A value spec is a range ``a:b:n`` (n
points from a to b inclusive) or a list ``x,y,z``, typed by the FMU's modelDescription
(Real, Integer, Boolean true/false, String). Ctrl-C keeps what finished: the partial CSV and
PNG are written and the exit status is 130.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .errors import GeorotorError


def _parsers() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The top-level parser and its subcommands' parsers (usage errors name the command)."""
    ap = argparse.ArgumentParser(prog="georotor", description="georotor command line tools")
    sub = ap.add_subparsers(dest="command", required=True)
    sp = sub.add_parser(
        "sweep", help="sweep FMU parameters on dask (sweep.csv and sweep.png)",
        description="Run the product of the --param values, one fmpy run of the FMU per "
        "point, on a local cluster of worker processes or a running dask scheduler.")
    sp.add_argument("--fmu", required=True, help="the FMU (e.g. models/JeffcottRotor.fmu)")
    sp.add_argument("--param", action="append", default=[], metavar="NAME=SPEC",
                    help="a swept parameter: a:b:n (n points, ends included) or x,y,z; "
                    "repeat for more (their product is swept)")
    sp.add_argument("--t-end", type=float, default=None,
                    help="stop time [s] (default: the FMU's DefaultExperiment stopTime)")
    sp.add_argument("--step", type=float, default=None,
                    help="communication (output) step [s] (default: DefaultExperiment step)")
    where = sp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="worker processes of the local cluster (default: cores)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a running dask scheduler, e.g. tcp://10.0.0.5:8786")
    sp.add_argument("--rig", action="store_true",
                    help="run each point through the co-simulated rig (georotor.host.cosim)")
    sp.add_argument("--out", required=True, help="output directory")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap, {"sweep": sp}


def _sweep_command(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``georotor sweep``; ``ap`` is its subparser (usage errors name the subcommand)."""
    from .sweeps import SweepInterrupted, fmu_info, parse_params, plot_sweep, sweep

    try:
        info = fmu_info(args.fmu)
        params = parse_params(args.param, info.variables)
    except GeorotorError as e:
        ap.error(str(e))
    if not params:
        ap.error("give at least one --param NAME=SPEC; settable: " + ", ".join(info.variables))
    t_end = args.t_end if args.t_end is not None else info.stop_time
    if t_end is None:
        ap.error("--t-end is needed (the FMU has no DefaultExperiment stopTime)")
    if args.workers is not None and args.workers < 1:
        ap.error("--workers must be >= 1")
    os.makedirs(args.out, exist_ok=True)
    csv_path = os.path.join(args.out, "sweep.csv")
    png_path = os.path.join(args.out, "sweep.png")
    status = 0
    try:
        table = sweep(info.path, params, t_end, step=args.step, workers=args.workers,
                      scheduler=args.scheduler, rig=args.rig, progress=not args.no_progress)
    except SweepInterrupted as e:
        table, status = e.table, 130
    except KeyboardInterrupt:  # before the first point was submitted: nothing to keep
        print("interrupted before the sweep started; nothing written", file=sys.stderr)
        return 130
    except GeorotorError as e:
        print(f"georotor sweep: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # dask's comm errors (no scheduler at the address, ...) are OSErrors
        where = f"the scheduler {args.scheduler}" if args.scheduler else "the local cluster"
        print(f"georotor sweep: cannot use {where}: {e}", file=sys.stderr)
        return 1
    table.to_csv(csv_path)  # the CSV first: a second Ctrl-C while plotting loses only the PNG
    wrote = csv_path
    if len(table):
        try:
            plot_sweep(table, png_path)
            wrote = f"{csv_path} and {png_path}"
        except KeyboardInterrupt:
            print("interrupted while plotting: sweep.png not written", file=sys.stderr)
            status = 130
    nfail = len(table.failed)
    if status:
        print(f"interrupted: {len(table)} of {table.total} points finished; wrote {wrote}",
              file=sys.stderr)
    else:
        print(f"{len(table)} points, {nfail} failed (see the error column); wrote {wrote}"
              if nfail else f"{len(table)} points; wrote {wrote}")
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    ap, commands = _parsers()
    args = ap.parse_args(argv)
    if args.command == "sweep":
        return _sweep_command(commands["sweep"], args)
    ap.error(f"unknown command {args.command}")  # pragma: no cover - argparse refuses first
    return 2  # pragma: no cover


if __name__ == "__main__":
    raise SystemExit(main())
