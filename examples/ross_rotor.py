"""Bring your own ROSS rotor: build one, write its model file, run it in FERotor.fmu.

A small rotor in ROSS 2.3.0 (a 1.5 m steel shaft of six elements, one disk, two bearings whose
stiffness and damping grow with speed), written with ``georotor.host.ross.from_ross`` (what
``georotor export-ross examples/ross_rotor.py:rotor --speeds 0:1000:11 --out my.npz`` does),
then run in FERotor.fmu through fmpy: a run-up from rest, 0 -> 600 rad/s in 0.5 s through the
first critical speeds, against ROSS's own run-up of the same rotor (``run_time_response`` with
a speed array). Printed: the model file's facts and the largest difference of the two probe
responses, relative to the peak (the two schemes' discretization errors, plus ROSS's spline of
the bearing tables against georotor's linear interpolation on the 11-speed grid).

    python examples/ross_rotor.py [--fmu-dir models] [--out DIR]

Without --out the model file, and without --fmu-dir the FMUs built for the run, go to
temporary folders removed at the end. Needs ROSS (``pip install -e '.[ross]'``); without it
the example says so and stops.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.host.console import add_run_options, set_blas_threads  # noqa: E402

DT, T, W_END, ME = 1e-4, 0.5, 600.0, 1e-3


def rotor():
    """The rotor, built with ROSS's own elements."""
    import ross as rs

    steel = rs.materials.steel
    shaft = [rs.ShaftElement(0.25, idl=0.0, odl=0.05, material=steel) for _ in range(6)]
    disk = rs.DiskElement.from_geometry(n=3, material=steel, width=0.07, i_d=0.05, o_d=0.28)
    speeds = [0.0, 1000.0]
    bearings = [rs.BearingElement(n=n, kxx=[1e6, 2e6], kyy=[8e5, 1.6e6], cxx=[200.0, 300.0],
                                  frequency=speeds) for n in (0, 6)]
    with contextlib.redirect_stdout(io.StringIO()):
        return rs.Rotor(shaft, [disk], bearings)


def main(argv: list[str] | None = None) -> int:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--fmu-dir", type=Path, default=None, help="built FMUs (default: build now)")
    ap.add_argument("--out", type=Path, default=None, help="where the .npz goes (default: a "
                    "temporary folder, removed at the end)")
    add_run_options(ap)
    args = ap.parse_args(argv)
    set_blas_threads(args.blas_threads)
    from georotor.host.ross import quiet

    try:
        with quiet():
            import ross  # noqa: F401
    except ImportError:
        print("this example needs ROSS: pip install -e '.[ross]' (ross-rotordynamics 2.3.0)")
        return 0
    with contextlib.ExitStack() as temporary:  # the temporary folders, removed at the end
        return run(args, temporary)


def run(args: argparse.Namespace, temporary: contextlib.ExitStack) -> int:
    from fmpy import simulate_fmu

    from georotor.host.progress import Progress
    from georotor.host.ross import from_ross, quiet
    from georotor.rotor.fedata import load

    def folder(given: Path | None, prefix: str) -> Path:
        if given is not None:
            given.mkdir(parents=True, exist_ok=True)
            return given
        return Path(temporary.enter_context(tempfile.TemporaryDirectory(prefix=prefix)))

    show = not args.no_progress
    out = folder(args.out, "ross_rotor_")
    path = out / "my_rotor.npz"
    with quiet():
        r = rotor()
        notes = from_ross(r, path, speeds=np.linspace(0.0, 1000.0, 11),
                          source="examples/ross_rotor.py:rotor")
    fe = load(path)
    print(f"wrote {path}: {fe.ndof} dofs, bearings at nodes "
          f"{', '.join(str(int(n)) for n in fe.bearing_nodes)}, "
          f"coefficient grid {fe.grid_text()}, default probe node {fe.defaults['probe_node']},"
          f" unbalance node {fe.defaults['unbalance_node']}" + "".join(f"; {n}" for n in notes))

    fmu_dir = args.fmu_dir
    if fmu_dir is None:
        import build_fmu  # noqa: F401  (the repository root is on sys.path when run as a script)

        fmu_dir = folder(None, "ross_rotor_fmus_")
        stage = Progress(1, "building the FMUs", show, unit="build")
        with contextlib.redirect_stdout(io.StringIO()):
            build_fmu.build_all(fmu_dir)
        stage.close()
    # the run-up: the shaft inputs a SpeedProfile.fmu would give, as an input table
    n = int(round(T / DT))
    t = np.arange(n + 1) * DT
    a = W_END / T
    # (every input of the FMU, the torque shaft's at 0: fmpy warns of an input left out)
    rows = np.array([(tk, 0.5 * a * tk * tk, a * tk, a, 0.0, 0.0, 0.0, 0.0) for tk in t],
                    dtype=[(c, float) for c in ("time", "phi", "phi_dot", "phi_ddot", "Fx",
                                                "Fy", "torque", "torque_inertia")])
    runup = Progress(T, "FERotor.fmu's run-up", show, unit="s")
    res = simulate_fmu(str(fmu_dir / "FERotor.fmu"), stop_time=T, output_interval=DT,
                       start_values={"model": str(path), "drive": True, "h": DT,
                                     "unbalance_me": ME},
                       input=rows, output=["probe_x", "probe_y"],
                       step_finished=lambda time, recorder: runup.update(time) or True)
    runup.close()
    y_fmu = np.column_stack([res["probe_x"], res["probe_y"]])

    stage = Progress(1, "ROSS's run-up", show, unit="run")
    with quiet():
        from ross.utils import convert_6dof_to_4dof

        r4 = convert_6dof_to_4dof(r)
        speed = a * t
        F = r4.unbalance_force_over_time([fe.defaults["unbalance_node"]], [ME], [0.0], speed, t).T
        yr = np.asarray(r4.run_time_response(speed, F, t).yout)
    stage.close()
    p = 4 * fe.defaults["probe_node"]
    y_ross = yr[:, p:p + 2]
    m = min(len(y_fmu), len(y_ross))
    diff = float(np.abs(y_fmu[:m] - y_ross[:m]).max() / np.abs(y_ross[:m]).max())
    print(f"run-up 0 -> {W_END:g} rad/s in {T:g} s: peak probe response {np.abs(y_fmu).max():.4g}"
          f" m (FERotor.fmu), {np.abs(y_ross).max():.4g} m (ROSS); largest difference "
          f"{diff:.2e} of the peak")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
