"""A host without Python, FMI 3.0: a small C master (tests/c_host/fmi3_host.c) dlopens the FMI
3.0 FMUs' binaries (RTLD_NOW | RTLD_LOCAL) under ``env -i``, as test_fmu_c_host.py does the FMI
2.0 ones with fmi2_host.c. The FMU starts the Python that built it; a wrong instantiation token
is refused before any Python; misused pointers are answered with fmi3Error and a message; every
FMU runs in one process; exiting with an instance open is clean. The outputs equal those of the
FMI 2.0 build through fmi2_host.c bit for bit (the same environment, so the same kernels)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import fmpy
import pytest
from test_fmu_c_host import MODELS, blas_env, run

HERE = Path(__file__).resolve().parent


def _compile(tmp: Path, name: str) -> Path:
    exe = tmp / name
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-O1", "-Wall", f"-I{headers}", str(HERE / "c_host" / f"{name}.c"),
                    "-o", str(exe), "-ldl", "-lpthread"], check=True)
    return exe


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> tuple[Path, Path]:
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    tmp = tmp_path_factory.mktemp("c_host3")
    return _compile(tmp, "fmi2_host"), _compile(tmp, "fmi3_host")


@pytest.fixture(scope="module")
def x(fmu_dir: Path, fmu3_dir: Path, tmp_path_factory) -> Path:
    """Every FMU extracted: x/2/<Model>/ (FMI 2.0), x/3/<Model>/ (FMI 3.0)."""
    where = tmp_path_factory.mktemp("x3")
    for m in MODELS:
        fmpy.extract(str(fmu_dir / f"{m}.fmu"), unzipdir=str(where / "2" / m))
        fmpy.extract(str(fmu3_dir / f"{m}.fmu"), unzipdir=str(where / "3" / m))
    return where


def test_an_empty_environment_runs_fmi3_as_fmi2(hosts: tuple[Path, Path], x: Path) -> None:
    host2, host3 = hosts
    env = blas_env()
    rc2, lines2, err2 = run(host2, "basic", str(x / "2" / "JeffcottRotor"), "50", "0.1", env=env)
    rc3, lines3, err3 = run(host3, "basic", str(x / "3" / "JeffcottRotor"), "50", "0.1", env=env)
    assert rc2 == 0 and rc3 == 0, "\n".join(lines3) + err3
    out2 = [line for line in lines2 if line.startswith("OUT ")]
    out3 = [line for line in lines3 if line.startswith("OUT ")]
    assert len(out3) == 50 and out3 == out2  # printed with 17 digits: bit for bit
    assert "version 3.0" in lines3 and "setFloat64 m=-1 -> 3" in lines3
    assert any(line.startswith("LOG 3") and "fmi3SetFloat64: m: must be > 0" in line
               for line in lines3), lines3
    assert "doStep H=0 -> 3" in lines3 and any(
        "fmi3DoStep: communicationStepSize must be finite and > 0" in line for line in lines3)
    assert "terminate -> 0" in lines3 and lines3[-1] == "DONE"
    assert not any("fmi2" in line for line in lines3)


def test_a_wrong_token_is_refused_before_python(hosts: tuple[Path, Path], x: Path) -> None:
    rc, lines, _ = run(hosts[1], "guid", str(x / "3" / "JeffcottRotor"))
    assert rc == 0 and "instantiate with a wrong token -> NULL" in lines
    assert any("wrong instantiationToken {00000000-0000-0000-0000-000000000000}" in line
               for line in lines), lines


def test_misused_pointers_give_fmi3error(hosts: tuple[Path, Path], x: Path) -> None:
    rc, lines, err = run(hosts[1], "pointers", str(x / "3" / "JeffcottRotor"))
    assert rc == 0, "\n".join(lines) + err
    for call in ("setFMUState foreign", "getFMUState garbage *state", "freeFMUState foreign",
                 "setFMUState freed state", "doStep foreign instance",
                 "getFloat64 NULL instance", "doStep after free", "getFloat64 after free"):
        assert f"{call} -> 3" in lines, call
    for call in ("getFMUState new", "doStep", "setFMUState own", "freeFMUState own"):
        assert f"{call} -> 0" in lines, call
    assert "q1 restored yes" in lines and "freed twice: no crash" in lines
    assert sum("is not an FMU state of this FMU (never made by its fmi3GetFMUState/"
               "fmi3DeserializeFMUState" in line for line in lines) == 4
    assert "was already freed with fmi3FreeInstance (fmi3Error" in err
    assert "the instance is NULL (fmi3Error)" in err
    assert lines[-1] == "DONE"


def test_every_fmu_in_one_process_and_exit_open(hosts: tuple[Path, Path], x: Path) -> None:
    rc, lines, err = run(hosts[1], "all", *[str(x / "3" / m) for m in MODELS])
    assert rc == 0, "\n".join(lines) + err
    assert [f"{m}: 10 steps ok" for m in MODELS] == lines[-len(MODELS) - 1:-1]
    rc, lines, err = run(hosts[1], "exitopen", str(x / "3" / "JeffcottRotor"))
    assert rc == 0 and lines[-1] == "exiting with the instance open", err
