"""The README's main demo (examples/demo.py, run by ``python build_fmu.py --demo``) runs on
freshly built FMUs and reports what the README says: drive coupling at the integrator's error,
force coupling far worse."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_demo_runs_and_reports_the_coupling_errors(fmu_dir: Path, tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, str(ROOT / "examples" / "demo.py"), "--fmu-dir",
                          str(fmu_dir), "--out", str(tmp_path), "--t-end", "400"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    png = (tmp_path / "rig.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    errors = {m.group(1).strip(): float(m.group(2)) for m in re.finditer(
        r"^\s+(drive coupling.*?|force coupling, held|force coupling, extrapolated)\s+"
        r"([0-9.e+-]+) m", res.stdout, re.M)}
    assert len(errors) == 3, res.stdout
    drive = next(v for k, v in errors.items() if k.startswith("drive"))
    # drive coupling: exp-strang's own error (8.6e-9 m over 2000 s); force coupling: O(H)
    assert drive < 1e-7
    assert errors["force coupling, held"] > 1e3 * drive
    assert drive < errors["force coupling, extrapolated"] < errors["force coupling, held"]
