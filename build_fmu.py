"""Build every georotor FMU and SSP from this source tree: ``python build_fmu.py [--out DIR]
[--fmi-version 2|3] [--demo]``.

The same as ``georotor build-fmu --out DIR`` (:mod:`georotor.build.fmu`: what an FMU carries,
how it is named, compiled, documented and validated); built here, the FMUs also carry the
cross-check references of models/<Model>/ under extra/. ``--fmi-version 3`` builds the same FMUs as
FMI 3.0 co-simulation FMUs into DIR/fmi3/ (FMI 2.0, into DIR, is the default; no SSP for FMI 3.0).
``--demo`` then runs the main demo (examples/demo.py).
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT / "fmu_src"))

from georotor.build.fmu import (  # noqa: E402, F401  (the tests and benchmarks use these)
    PKG,
    BuildError,
    build_all,
    build_one,
    compile_c,
    python_facts,
)


def main(argv: list[str] | None = None) -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--out", type=Path, default=ROOT / "models", help="where the FMUs go")
    ap.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                    help="FMI 2.0 (default) or FMI 3.0 co-simulation FMUs (into OUT/fmi3/)")
    ap.add_argument("--demo", action="store_true", help="then run the main demo")
    args = ap.parse_args(argv)
    try:
        build_all(args.out.resolve(), fmi_version=args.fmi_version)
    except BuildError as e:
        sys.exit(f"build_fmu.py: {e}")
    if args.demo:
        sys.argv = ["examples/demo.py", "--fmu-dir", str(args.out.resolve())]
        runpy.run_path(str(ROOT / "examples" / "demo.py"), run_name="__main__")


if __name__ == "__main__":
    main()
