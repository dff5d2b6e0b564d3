"""georotor.host.cosim, the co-simulation master, on the project's FMUs, against reference runs.

References are never co-simulations: the core's exact solution (georotor.core.exact) for constant
speed, a tight-tolerance scipy DOP853 run of the monolithic equations for a run-up, and the
exact solution of the equivalent single rotor for the bearing loop. The integrator inside the
rotor is exp-strang with h = 1e-3 (its own error ~1e-9 .. 3e-7 relative here), so the
co-simulation's coupling error is what the tests see.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_csv
from fmpy.util import read_ref_opt_file, validate_result
from scipy.integrate import solve_ivp

from georotor.core.exact import exact_solution
from georotor.core.forcing import unbalance
from georotor.core.systems import jeffcott
from georotor.host import crosscheck, fmulog
from georotor.host.cosim import CosimError, Master, System, simulate, write_csv

ROOT = Path(__file__).resolve().parent.parent
RIG_DIR = ROOT / "models" / "RotorRig"
H_INT = 1e-3  # the rotor's internal step (exp-strang), see the module docstring
DRIVE = {"forcing.phi": "rotor.phi", "forcing.phi_dot": "rotor.phi_dot"}
FORCE = {"forcing.F1": "rotor.F1", "forcing.F2": "rotor.F2"}
Q = ("rotor.q1", "rotor.q2")


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def rig(fmu_dir: Path, forcing: dict, rotor: dict, connections: dict,
        bearing: dict | None = None) -> System:
    s = System()
    s.add("forcing", fmu_dir / "UnbalanceForcing.fmu", forcing)
    s.add("rotor", fmu_dir / "JeffcottRotor.fmu", {"h": H_INT, **rotor})
    if bearing is not None:
        s.add("bearing", fmu_dir / "LinearBearing.fmu", bearing)
    return s.connect_all(connections)


def q_of(res: np.ndarray) -> np.ndarray:
    return np.column_stack([res[n] for n in Q])


def exact_q(t: np.ndarray, m: float, k: float, c: float, eps: float, Om: float,
            phi0: float = 0.0) -> np.ndarray:
    """The monolithic rotor at constant speed from rest: the core's exact solution."""
    return exact_solution(jeffcott(m, k, c), unbalance(4, (2, 3), eps, Om, phi0), np.zeros(4),
                          t)[:, :2]


def rel_max_error(res: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(q_of(res) - ref).max() / np.abs(ref).max())


# --- the system description ---------------------------------------------------------------
def test_system_checks(fmu_dir: Path) -> None:
    s = System().add("forcing", fmu_dir / "UnbalanceForcing.fmu")
    s.add("rotor", fmu_dir / "JeffcottRotor.fmu")
    with pytest.raises(CosimError, match="must be new"):
        s.add("rotor", fmu_dir / "JeffcottRotor.fmu")
    with pytest.raises(CosimError, match="no variable 'nope'"):
        s.add("other", fmu_dir / "JeffcottRotor.fmu", {"nope": 1.0})
    with pytest.raises(CosimError, match="starts at an output"):
        s.connect("rotor.F1", "rotor.F2")
    with pytest.raises(CosimError, match="ends at an input"):
        s.connect("forcing.F1", "rotor.q1")
    with pytest.raises(CosimError, match="no instance 'motor'"):
        s.connect("motor.phi", "rotor.phi")
    with pytest.raises(CosimError, match="instance.variable"):
        s.connect("phi", "rotor.phi")
    s.connect("forcing.F1", "rotor.F1")
    with pytest.raises(CosimError, match="already connected"):
        s.connect("forcing.F2", "rotor.F1")
    with pytest.raises(CosimError, match="ordering"):
        Master(s, 0.1, ordering="newton")
    with pytest.raises(CosimError, match="every instance"):
        Master(s, 0.1, ordering="gauss-seidel", order=["rotor"])
    with pytest.raises(CosimError, match="step"):
        Master(s, 0.0)


def test_fmu_errors_carry_the_fmu_message(fmu_dir: Path) -> None:
    s = System().add("rotor", fmu_dir / "JeffcottRotor.fmu", {"h": -1.0})
    with pytest.raises(CosimError, match=r"rotor: fmi2SetReal.*h: must be > 0"):
        simulate(s, 1.0, 0.1)
    assert not fmulog.registered("rotor")  # the failed run closed its instance


# --- force coupling: the coupling error's order -----------------------------------------
@pytest.mark.parametrize("mode, order", [("hold", 1), ("extrapolate", 2)])
def test_force_coupling_error_order(fmu_dir: Path, mode: str, order: int) -> None:
    """Forcing F1, F2 -> rotor F1, F2 (rotor epsilon = 0), paper's rotor, T = 100 s (the
    resonant beat builds up to |q| ~ 3.5 m). Held forces: a first-order coupling error,
    extrapolated ones: second order. H = 0.2, 0.1, 0.05 s: the coupling error (>= 5e-3 m)
    dominates the integrator's (2e-8 m).

    A first-order error halves exactly only asymptotically, and the next term may have either
    sign: the measured ratios are 1.9993, 2.0009 (hold; errors 0.445, 0.222, 0.111 m) and
    3.9945, 3.9902 (extrapolate; 7.4e-2, 1.8e-2, 4.6e-3 m). So the test asks for 2 and 4
    within 1 % and 2 %, and that the order is not higher."""
    T, errs = 100.0, []
    for H in (0.2, 0.1, 0.05):
        s = rig(fmu_dir, {"epsilon": 0.1, "Omega": 1.02},
                {"epsilon": 0.0, "input_mode": mode}, FORCE)
        res = simulate(s, T, H, outputs=list(Q))
        coarse = res[:: int(round(0.2 / H))]  # compare on the common 0.2 s grid
        errs.append(float(np.abs(q_of(coarse) - exact_q(coarse["time"], 1, 1, 0, 0.1,
                                                         1.02)).max()))
    ratios = [a / b for a, b in zip(errs, errs[1:])]
    want, slack = 2.0**order, {1: 0.01, 2: 0.02}[order]
    assert all(r >= want * (1 - slack) for r in ratios), (errs, ratios)
    assert all(r <= want * 1.05 for r in ratios), (errs, ratios)
    assert errs[-1] > 100 * 2e-8  # the coupling error dominates the integrator's


# --- drive coupling: exact up to the integrator, independent of H ---------------------------
DRIVE_CASES = {  # m [kg], k [N/m], c [N.s/m], Omega [rad/s], epsilon [kg.m], phi0 [rad]
    "paper": (1.0, 1.0, 0.0, 1.02, 0.1, 0.0),  # Table 1: near resonance, beats
    "damped-fast": (2.0, 5.0, 0.3, 3.0, 0.05, 0.7),  # above resonance (omega_n = 1.58)
    "near-resonance": (0.5, 2.0, 0.0, 1.9, 0.02, -1.0),  # omega_n = 2, undamped
    "supercritical": (1.0, 1.0, 0.01, 2.5, 0.1, 0.0),
}


@pytest.mark.parametrize("case", sorted(DRIVE_CASES))
@pytest.mark.parametrize("H", [0.2, 1.0])
def test_drive_coupling_matches_the_exact_solution(fmu_dir: Path, case: str, H: float) -> None:
    """Forcing phi, phi_dot -> rotor (drive = true): the unbalance over each step stays in the
    paper's finite sub-algebra, so the run equals the monolithic one up to the integrator's
    error whatever H: relative max error <= 1e-5 at H = 0.2 s (seen 1.7e-9 .. 2.9e-7) and the
    same at H = 1 s, where Omega H is up to 3 rad (seen: the same figures)."""
    m, k, c, Om, eps, phi0 = DRIVE_CASES[case]
    s = rig(fmu_dir, {"epsilon": eps, "Omega": Om, "phi0": phi0},
            {"m": m, "k": k, "c": c, "epsilon": eps, "drive": True}, DRIVE)
    res = simulate(s, 400.0, H, outputs=list(Q))
    assert rel_max_error(res, exact_q(res["time"], m, k, c, eps, Om, phi0)) <= 1e-5


def test_drive_coupling_beats_force_coupling_at_large_steps(fmu_dir: Path) -> None:
    """At H = 1 s (6 steps per revolution) force coupling is useless, drive coupling exact."""
    T, H = 200.0, 1.0
    ref = None
    errs = {}
    for name, rotor, conns in (("drive", {"epsilon": 0.1, "drive": True}, DRIVE),
                               ("force", {"epsilon": 0.0, "input_mode": "extrapolate"}, FORCE)):
        res = simulate(rig(fmu_dir, {"epsilon": 0.1, "Omega": 1.02}, rotor, conns), T, H,
                       outputs=list(Q))
        ref = exact_q(res["time"], 1, 1, 0, 0.1, 1.02) if ref is None else ref
        errs[name] = rel_max_error(res, ref)
    assert errs["drive"] < 1e-8 and errs["force"] > 0.1, errs


# --- run-up: against scipy on the monolithic equations --------------------------------------
RUN_UP = {"m": 1.0, "k": 1.0, "c": 0.0, "epsilon": 0.1, "Omega": 0.8, "alpha": 0.002,
          "phi0": 0.3}  # 0.8 -> 1.2 rad/s in 200 s: through the critical speed 1 rad/s


@pytest.fixture(scope="module")
def run_up_reference() -> tuple[np.ndarray, np.ndarray]:
    """m q'' + c q' + k q = F(phi(t)), phi = phi0 + Omega t + alpha t^2/2, with the phi''
    terms; DOP853 at rtol 1e-11 (atol 1e-13 on |q| ~ 3), on a 0.05 s grid over 200 s."""
    p = RUN_UP
    m, k, c, eps, Om, al, phi0 = (p[n] for n in ("m", "k", "c", "epsilon", "Omega", "alpha",
                                                  "phi0"))

    def rhs(t: float, x: np.ndarray) -> list[float]:
        ph, w = phi0 + Om * t + 0.5 * al * t * t, Om + al * t
        F1 = -eps * (w * w * math.cos(ph) + al * math.sin(ph))
        F2 = eps * (w * w * math.sin(ph) - al * math.cos(ph))
        return [x[2] / m, x[3] / m, -k * x[0] - c * x[2] / m + F1, -k * x[1] - c * x[3] / m + F2]

    t = 0.05 * np.arange(4001)
    sol = solve_ivp(rhs, (0.0, 200.0), np.zeros(4), method="DOP853", rtol=1e-11, atol=1e-13,
                    t_eval=t)
    assert sol.success
    return t, sol.y[:2].T


@pytest.mark.parametrize("variant", ["force-extrapolate", "drive+tangential", "drive+phi_ddot"])
def test_run_up_against_scipy(fmu_dir: Path, run_up_reference, variant: str) -> None:
    """alpha > 0. Force coupling with extrapolation: second order in H (seen 1.7e-2, 4.3e-3
    relative at H = 0.2, 0.1). Drive coupling plus the tangential force Ft -> rotor F: first
    order, as the speed changes within a step (seen 5.9e-4, 3.0e-4), and 30 times smaller at
    H = 0.2 s. Without the tangential force the drive coupling misses eps phi'' and stalls at
    2e-3 (see test_run_up_needs_the_tangential_force)."""
    t_ref, q_ref = run_up_reference
    p = RUN_UP
    forcing = {n: p[n] for n in ("epsilon", "Omega", "alpha", "phi0")}
    base = {n: p[n] for n in ("m", "k", "c")}
    if variant == "force-extrapolate":
        rotor, conns = {**base, "epsilon": 0.0, "input_mode": "extrapolate"}, FORCE
        bound, order = (2.5e-2, 6e-3), 2
    elif variant == "drive+tangential":
        rotor = {**base, "epsilon": p["epsilon"], "drive": True}
        conns = {**DRIVE, "forcing.Ft1": "rotor.F1", "forcing.Ft2": "rotor.F2"}
        bound, order = (8e-4, 4e-4), 1
    else:  # the rotor makes the tangential force itself from phi_ddot (harmonic over a step)
        rotor = {**base, "epsilon": p["epsilon"], "drive": True}
        conns = {**DRIVE, "forcing.phi_ddot": "rotor.phi_ddot"}
        bound, order = (8e-4, 4e-4), 1
    errs = []
    for H in (0.2, 0.1):
        res = simulate(rig(fmu_dir, forcing, rotor, conns), 200.0, H, outputs=list(Q))
        idx = np.round(res["time"] / 0.05).astype(int)
        errs.append(rel_max_error(res, q_ref[idx]))
    assert errs[0] <= bound[0] and errs[1] <= bound[1], errs
    assert errs[0] / errs[1] >= 2.0**order * 0.95, errs


def test_run_up_needs_the_tangential_force(fmu_dir: Path, run_up_reference) -> None:
    """With phi_ddot left unconnected (0) the rotor's drive mode misses the eps alpha force
    (relative size alpha / phi'^2 ~ 2e-3): the error does not shrink with H."""
    t_ref, q_ref = run_up_reference
    p = RUN_UP
    errs = []
    for H in (0.2, 0.1):
        s = rig(fmu_dir, {n: p[n] for n in ("epsilon", "Omega", "alpha", "phi0")},
                {"m": p["m"], "k": p["k"], "c": p["c"], "epsilon": p["epsilon"], "drive": True},
                DRIVE)
        res = simulate(s, 200.0, H, outputs=list(Q))
        errs.append(rel_max_error(res, q_ref[np.round(res["time"] / 0.05).astype(int)]))
    assert 1e-3 < errs[1] and errs[0] / errs[1] < 1.1, errs


# --- the bearing loop -------------------------------------------------------------------
BEARING = {"m": 1.0, "k": 1.0, "c": 0.02, "kb": 1.0, "cb": 0.2, "epsilon": 0.1, "Omega": 1.3}
LOOP = {**DRIVE, "rotor.q1": "bearing.x", "rotor.q2": "bearing.y", "rotor.v1": "bearing.vx",
        "rotor.v2": "bearing.vy", "bearing.Fx": "rotor.F1", "bearing.Fy": "rotor.F2"}


@pytest.mark.parametrize("ordering, mode, bounds, ratio", [
    # (errors at H = 0.2, 0.1, 0.05 relative to max |q|; seen 0.49, 0.21, 0.096)
    ("gauss-seidel", "hold", (0.6, 0.25, 0.12), 1.9),
    # (seen 7.6e-2, 2.0e-2, 4.9e-3: extrapolating the bearing force gains an order)
    ("gauss-seidel", "extrapolate", (0.1, 0.025, 6e-3), 3.5),
    # Jacobi: the rotor sees the bearing force one step late (seen 1.6, 0.49, 0.21)
    ("jacobi", "extrapolate", (2.0, 0.6, 0.25), 1.9),
])
def test_bearing_loop_equals_the_stiffer_rotor(fmu_dir: Path, ordering: str, mode: str,
                                               bounds: tuple, ratio: float) -> None:
    """rotor (k, c) + LinearBearing (isotropic: Kxx = Kyy = kb, Cxx = Cyy = cb, no cross
    terms) in a feedback loop, driven at constant speed, is the rotor with k + kb and c + cb up
    to the coupling error, which shrinks with H.
    Gauss-Seidel order rotor, bearing, forcing: the rotor steps with the bearing force of its
    own current state (feedthrough), the forcing goes last so the rotor sees phi(t_k)."""
    p = BEARING
    T = 100.0
    ref_sys = (p["m"], p["k"] + p["kb"], p["c"] + p["cb"], p["epsilon"], p["Omega"])
    errs = []
    for H in (0.2, 0.1, 0.05):
        s = rig(fmu_dir, {"epsilon": p["epsilon"], "Omega": p["Omega"]},
                {"m": p["m"], "k": p["k"], "c": p["c"], "epsilon": p["epsilon"],
                 "drive": True, "input_mode": mode}, LOOP,
                {"Kxx": p["kb"], "Kyy": p["kb"], "Cxx": p["cb"], "Cyy": p["cb"]})
        res = simulate(s, T, H, outputs=list(Q), ordering=ordering,
                       order=["rotor", "bearing", "forcing"])
        errs.append(rel_max_error(res, exact_q(res["time"], *ref_sys)))
    assert all(e <= b for e, b in zip(errs, bounds)), errs
    assert all(a / b >= ratio for a, b in zip(errs, errs[1:])), errs


# --- orderings, rollback, results ------------------------------------------------------------
def test_gauss_seidel_orderings(fmu_dir: Path) -> None:
    """For forcing -> rotor, Gauss-Seidel with the rotor first is Jacobi, bit for bit; with the
    forcing first the rotor sees phi(t_k+1) at t_k, a phase lead of Omega H (error ~ 0.1)."""
    def run(**kw) -> np.ndarray:
        s = rig(fmu_dir, {"epsilon": 0.1, "Omega": 1.02}, {"epsilon": 0.1, "drive": True},
                DRIVE)
        return simulate(s, 50.0, 0.2, outputs=list(Q), **kw)

    jac = run()
    assert np.array_equal(q_of(run(ordering="gauss-seidel", order=["rotor", "forcing"])),
                          q_of(jac))
    lead = run(ordering="gauss-seidel", order=["forcing", "rotor"])
    ref = exact_q(jac["time"], 1, 1, 0, 0.1, 1.02)
    assert rel_max_error(jac, ref) < 1e-8 < 1e-2 < rel_max_error(lead, ref)


def test_rollback_retries_with_sub_steps(fmu_dir: Path) -> None:
    """A criterion that rejects every first try: each step is redone from the saved FMU states
    as 2 sub-steps, which is bit for bit the run at H/2 at every other point."""
    def system() -> System:
        return rig(fmu_dir, {"epsilon": 0.1, "Omega": 1.02, "alpha": 0.01},
                   {"epsilon": 0.0, "input_mode": "extrapolate"}, FORCE)

    tries: dict[float, int] = {}

    def accept(t: float, H: float, before: dict, after: dict) -> bool:
        assert set(before) == set(after) == set(Q)
        tries[t] = tries.get(t, 0) + 1
        return tries[t] > 1

    m = Master(system(), 0.2, accept=accept)
    res = m.run(20.0, outputs=list(Q))
    assert m.stats == {"steps": 100, "rejected": 100, "substeps": 300}
    fine = simulate(system(), 20.0, 0.1, outputs=list(Q))
    assert np.array_equal(res["time"], fine["time"][::2])
    assert np.array_equal(q_of(res), q_of(fine)[::2])
    # an accepting criterion changes nothing
    m = Master(system(), 0.2, accept=lambda *a: True)
    assert np.array_equal(q_of(m.run(20.0, outputs=list(Q))),
                          q_of(simulate(system(), 20.0, 0.2, outputs=list(Q))))
    assert m.stats["rejected"] == 0
    with pytest.raises(CosimError, match="rejected even with 8 sub-steps"):
        Master(system(), 0.2, accept=lambda *a: False, max_refinements=3).run(1.0)


def test_results_progress_and_csv(fmu_dir: Path, tmp_path: Path) -> None:
    s = rig(fmu_dir, {"epsilon": 0.1}, {"epsilon": 0.1, "drive": True}, DRIVE)
    seen: list[tuple[float, float]] = []
    res = simulate(s, 1.0, 0.3, progress=lambda t, stop: seen.append((t, stop)))
    # a span that is not a multiple of H: the last step is shorter, rows end at stop
    assert res["time"].tolist() == [0.0, 0.3, 0.6, 0.9, 1.0]
    assert seen == [(0.3, 1.0), (0.6, 1.0), (0.9, 1.0), (1.0, 1.0)]
    assert res.dtype.names == ("time", "forcing.phi", "forcing.phi_dot", "forcing.phi_ddot",
                               "forcing.F1",
                               "forcing.F2", "forcing.Ft1", "forcing.Ft2", "rotor.q1",
                               "rotor.q2", "rotor.p1", "rotor.p2", "rotor.energy", "rotor.v1",
                               "rotor.v2")
    assert res["forcing.phi"][-1] == pytest.approx(1.02)
    path = write_csv(res, tmp_path / "rig.csv")
    assert path.read_text().splitlines()[0].startswith('"time","forcing.phi",')
    back = read_csv(path)
    for n in res.dtype.names:
        assert np.array_equal(back[n], res[n]), n  # full precision round trip


def test_initial_exchange(fmu_dir: Path) -> None:
    """Inputs at the first step: the sources' values at the start time (libcosim's way), or
    the inputs' start values (0) with init_exchange=False (fmpy.ssp's way)."""
    def first_F(**kw) -> float:
        s = rig(fmu_dir, {"epsilon": 0.1, "Omega": 1.02}, {"epsilon": 0.0}, FORCE)
        return float(simulate(s, 0.2, 0.2, outputs=["rotor.F1"], **kw)["rotor.F1"][0])

    assert first_F() == pytest.approx(-0.1 * 1.02**2)
    assert first_F(init_exchange=False) == 0.0


# --- the rig's reference results and system structure ------------------------------------
def rig_from_description(fmu_dir: Path) -> tuple[System, dict]:
    """The System that georotor.build.systems.ROTOR_RIG describes (and RotorRig.ssp holds)."""
    from georotor.build.systems import ROTOR_RIG as desc
    s = System()
    for name, (model, params) in desc["components"].items():
        s.add(name, fmu_dir / f"{model}.fmu", params)
    return s.connect_all(desc["connections"]), desc


def test_rig_reference_results(fmu_dir: Path) -> None:
    """RotorRig_ref.csv (exact solution) is up to date, and our master's run of the rig as
    described over its whole DefaultExperiment (0 .. 2000 s at 0.2 s) matches it: fmpy's
    validate_result and max |q - q_ref| <= 1e-5 max |q_ref| (seen 1.8e-9)."""
    mod = _module(RIG_DIR / "make_ref.py")
    assert crosscheck.differing(mod.files(), RIG_DIR, **mod.OPTIONS) == []
    ref = read_csv(RIG_DIR / "RotorRig_ref.csv")
    opt = read_ref_opt_file(RIG_DIR / "RotorRig_ref.opt")
    s, desc = rig_from_description(fmu_dir)
    assert (opt["StartTime"], opt["StopTime"], opt["StepSize"]) == (desc["start"],
                                                                     desc["stop"], desc["step"])
    names = list(ref.dtype.names[1:])
    res = simulate(s, opt["StopTime"], opt["StepSize"], opt["StartTime"], outputs=names)
    every = int(round(mod.OUTPUT_STEP / opt["StepSize"]))
    res = res[::every]
    assert np.allclose(res["time"], ref["time"], rtol=0, atol=1e-9)
    assert validate_result(res, ref) == 0
    got = np.column_stack([res[n] for n in names])
    want = np.column_stack([ref[n] for n in names])
    assert np.abs(got - want).max() <= 1e-5 * np.abs(want).max()


def test_committed_ssd_is_what_the_build_writes(fmu_dir: Path, tmp_path: Path) -> None:
    from georotor.build import ssp as sspmod
    from georotor.build.systems import ROTOR_RIG

    assert (RIG_DIR / "SystemStructure.ssd").read_text(encoding="utf-8") == sspmod.ssd_text(
        fmu_dir, ROTOR_RIG)
    ssp = sspmod.build(fmu_dir, tmp_path / "RotorRig.ssp", ROTOR_RIG)
    import zipfile

    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        assert {"SystemStructure.ssd", "resources/UnbalanceForcing.fmu",
                "resources/JeffcottRotor.fmu"} <= names
        assert z.read("resources/JeffcottRotor.fmu") == (fmu_dir / "JeffcottRotor.fmu"
                                                         ).read_bytes()
