"""ROSS's rotors in georotor and ROSS's run-up against FERotor's.

* georotor.host.ross on a stand-in rotor (a duck-typed object with ROSS's methods, built from a
  bundled model with axial and torsional dofs added): the 6-to-4 reduction gives the model
  back exactly, a coupled or linked rotor is refused, default nodes, the grid;
* ``georotor export-ross`` without ROSS: one line, exit 2;
* the polar moment ``Ip`` of every bundled file against its own G: the gyroscopic coupling of
  the two rigid tilts (ROSS's element G against ROSS's shaft elements' ``Im`` and disks'
  ``Ip``); with ROSS: ``Ip`` is ROSS's ``rotor.Ip`` and the torsional block of its 6-DOF M;
* the run-ups stored in models/fe/ross_reference.json (ROSS 2.3.0's own run-up and a DOP853
  reference, models/fe/export_ross.py --runup-only): FERotor's run-up scheme is at least as
  accurate as ROSS's Newmark on the same steps, and the two agree within their errors;
* with ROSS installed (skipped without): the export of ROSS's rotors equals the bundled files,
  the command on a user's module, ROSS's run-up live.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from georotor.errors import GeorotorError
from georotor.host.ross import export_arrays, from_ross
from georotor.rotor import fedata
from georotor.rotor.fe import FERotorModel

ROOT = Path(__file__).resolve().parent.parent
REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]


def _ross():
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            import ross
        return ross
    except ImportError:
        return None


ROSS = _ross()
needs_ross = pytest.mark.skipif(ROSS is None, reason="ROSS (ross-rotordynamics 2.3.0) is not "
                                "installed: pip install -e '.[ross]'")


# --- a stand-in for a ROSS rotor ------------------------------------------------------------
class _Bearing:
    def __init__(self, n, k, c, frequency=None, n_link=None, tag="b"):
        self.n, self.n_link, self.tag, self.frequency = n, n_link, tag, frequency
        self._k, self._c = k, c

    def K(self, w):
        k = self._k(w) if callable(self._k) else self._k
        out = np.zeros((3, 3))
        out[:2, :2] = k
        return out

    def C(self, w):
        c = self._c(w) if callable(self._c) else self._c
        out = np.zeros((3, 3))
        out[:2, :2] = c
        return out


class BearingElement(_Bearing):  # (the class name is what the export records)
    pass


class _Disk:
    def __init__(self, n, m):
        self.n, self.m = n, m


class _Rotor:
    """ROSS's Rotor interface on a bundled 4-dof model with z and theta added (6 per node),
    uncoupled; one bearing's stiffness rises linearly with speed over a table."""

    number_dof = 6

    def __init__(self, name: str = "rotor_example", couple: float = 0.0):
        fe = fedata.load(name)
        self.fe = fe
        n4, nn = fe.ndof, fe.n_nodes
        self.idx = np.array([6 * (i // 4) + (0, 1, 3, 4)[i % 4] for i in range(n4)])
        self.nodes_pos = fe.node_positions
        self.couple = couple
        self.nn = nn
        b = [int(x) for x in fe.bearing_nodes]
        k0, c0 = fe.bearing_K[0], fe.bearing_C[0]
        self.bearing_elements = [
            BearingElement(b[0], lambda w: k0 * (1 + w / 1000.0), c0, frequency=[0.0, 1000.0]),
            BearingElement(b[1], fe.bearing_K[1], fe.bearing_C[1])]
        self.disk_elements = [_Disk(2, 32.6), _Disk(4, 40.0)]
        with np.load(fedata.bundled_path(name), allow_pickle=False) as z:
            self.Ip = float(z["Ip"])  # ROSS's rotor.Ip of the bundled model
        self.K0 = self._six(fe.shaft_matrices()[0])
        self.C0 = self._six(fe.shaft_matrices()[1], 0.0)

    def _six(self, A4, axial=1.0):
        n6 = 6 * self.nn
        A = np.zeros((n6, n6))
        A[np.ix_(self.idx, self.idx)] = A4
        ax = [i for i in range(n6) if i % 6 in (2, 5)]
        A[ax, ax] = axial  # the axial and torsional block: uncoupled
        if self.couple:
            A[0, 2] = A[2, 0] = self.couple
        return A

    def _bearings(self, w, which):
        A4 = np.zeros((self.fe.ndof, self.fe.ndof))
        for b in self.bearing_elements:
            i = 4 * b.n
            A4[i:i + 2, i:i + 2] += getattr(b, which)(w)[:2, :2]
        return A4

    def M(self, frequency=None):
        return self._six(self.fe.M)

    def K(self, w):
        return self._six(self.fe.shaft_matrices()[0] + self._bearings(w, "K"))

    def C(self, w):
        return self._six(self.fe.shaft_matrices()[1] + self._bearings(w, "C"), 0.0)

    def G(self):
        return self._six(self.fe.G, 0.0)

    def Ksdt(self):
        return self._six(self.fe.Ksdt, 0.0)


def test_the_export_reduces_to_4_dofs_and_keeps_k_of_w(tmp_path: Path) -> None:
    r = _Rotor()
    path = tmp_path / "stand_in.npz"
    notes = from_ross(r, path, speeds=np.linspace(0.0, 1000.0, 5), probe_node=3)
    fe, ref = fedata.load(path), r.fe
    assert notes == []
    for k in ("M", "G", "Ksdt"):
        np.testing.assert_array_equal(getattr(fe, k), getattr(ref, k))
    assert fe.has_speed_grid and list(fe.speed_grid) == [0.0, 250.0, 500.0, 750.0, 1000.0]
    assert fe.speed == 500.0  # the grid's middle speed
    for W in (0.0, 300.0, 1000.0):  # K(W): the table's linear law, exactly on the grid's lines
        K, C, _ = fe.matrices_at(W)
        np.testing.assert_allclose(K, r.K(W)[np.ix_(r.idx, r.idx)], rtol=0,
                                   atol=1e-12 * np.abs(K).max())
    assert fe.defaults == {"probe_node": 3, "unbalance_node": 4}  # the heaviest disk's node
    assert "written by georotor.host.ross" in fe.provenance
    with np.load(path, allow_pickle=False) as z:  # the rotor's own Ip, as a float64 scalar
        assert z["Ip"].dtype == np.float64 and z["Ip"].shape == () and z["Ip"] == r.Ip


def test_the_export_refuses_what_the_format_cannot_hold(tmp_path: Path) -> None:
    with pytest.raises(GeorotorError, match="lateral and the axial/torsional dofs are coupled"):
        export_arrays(_Rotor(couple=1.0))
    r = _Rotor()
    r.bearing_elements[1].n_link = 7
    with pytest.raises(GeorotorError, match="linked to a support node"):
        export_arrays(r)
    with pytest.raises(GeorotorError, match="increasing speeds"):
        export_arrays(_Rotor(), speeds=[500.0, 100.0])
    with pytest.raises(GeorotorError, match="must end with .npz"):
        from_ross(_Rotor(), tmp_path / "model.txt")
    arrays, notes = export_arrays(_Rotor(), speeds=[0.0, 2000.0])
    assert "leaves the elements' tables" in notes[0]
    for bad, match in ((float("nan"), "finite and positive"), (0.0, "finite and positive"),
                       (-0.5, "finite and positive"), (float("inf"), "finite and positive"),
                       (None, "must be a number"), ("heavy", "must be a number")):
        r = _Rotor()
        r.Ip = bad
        with pytest.raises(GeorotorError, match=match):
            export_arrays(r)
    r = _Rotor()
    del r.Ip
    with pytest.raises(GeorotorError, match="rotor.Ip"):
        export_arrays(r)


def _rigid_tilts(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_alpha, R_beta): the rigid rotations about x and y of a 4-dof model ([x, y, alpha,
    beta] per node) about its mid-span: beta = 1 with x = z - z0, alpha = 1 with y = -(z - z0),
    the right-handed rotations' small displacements."""
    zz = pos - 0.5 * (pos[0] + pos[-1])
    nodes = 4 * np.arange(len(pos))
    Ra, Rb = np.zeros(4 * len(pos)), np.zeros(4 * len(pos))
    Ra[nodes + 1], Ra[nodes + 2] = -zz, 1.0
    Rb[nodes], Rb[nodes + 3] = zz, 1.0
    return Ra, Rb


@pytest.mark.parametrize("name", fedata.BUNDLED)
def test_the_bundled_ip_is_the_gyroscopic_coupling_of_the_rigid_tilts(name: str) -> None:
    """Every bundled file's Ip (ROSS's rotor.Ip: the shaft elements' Im plus the disks' Ip)
    is finite and positive and equals R_alpha^T G R_beta, the rigid tilts' gyroscopic coupling
    (the angular momentum W Ip of a rigidly tilting rotor): every element's rotation field is
    1 in a rigid tilt, so a shaft element's G adds rho times the integral of its polar area
    moment, its Im, and a disk's G block [[0, Ip], [-Ip, 0]] its Ip. G comes from ROSS's
    element matrices, Ip from other formulas of ROSS: an independent check. The tilts are
    checked rigid first (K_shaft R = 0 to rounding; the opposite sign of x or y is not), so
    the convention is the stiffness's, not fitted to Ip. Tolerance: the rounding of the
    quadratic form, 2 ndof eps sum |R_alpha| |G| |R_beta|; the wrong-sign tilt misses by
    far more."""
    with np.load(fedata.bundled_path(name), allow_pickle=False) as z:
        Ip, G, Ks, pos = z["Ip"], z["G"], z["K_shaft"], z["node_positions"]
    assert Ip.dtype == np.float64 and Ip.shape == ()
    Ip = float(Ip)
    assert np.isfinite(Ip) and Ip > 0.0
    Ra, Rb = _rigid_tilts(pos)
    for R in (Ra, Rb):
        assert np.abs(Ks @ R).max() <= 1e-12 * (np.abs(Ks) @ np.abs(R)).max()
    wrong = Rb.copy()
    wrong[::4] *= -1.0
    assert np.abs(Ks @ wrong).max() > 1e-3 * (np.abs(Ks) @ np.abs(wrong)).max()
    tol = 2 * G.shape[0] * np.finfo(float).eps * float(np.abs(Ra) @ np.abs(G) @ np.abs(Rb))
    assert abs(float(Ra @ G @ Rb) - Ip) <= tol, (Ra @ G @ Rb, Ip, tol)
    assert abs(float(Rb @ G @ Ra) + Ip) <= tol  # G skew: the other tilt's coupling is -Ip


# --- ROSS's run-up, stored ----------------------------------------------------------------
RUNS = [(name, label) for name, m in REF.items() for label in m.get("runup", {})]


def _ramp(points):
    spec = importlib.util.spec_from_file_location(
        "runup_reference", ROOT / "models" / "fe" / "runup_reference.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["runup_reference"] = mod
    spec.loader.exec_module(mod)
    return mod.Ramp(tuple(p[0] for p in points), tuple(p[1] for p in points))


@pytest.mark.parametrize("name,label", RUNS)
def test_the_runup_is_at_least_as_accurate_as_rosss(name: str, label: str) -> None:
    """On ROSS's own run-up and coast-down cases (6000 steps of 1e-4 s through the first
    critical speeds, ROSS's Newmark on the same steps), FERotor's run-up (h = dt, a step per
    dt) against the DOP853 reference: its error is at most ROSS's (measured: 1.23e-4 against
    1.27e-4, 9.9e-4 against 1.0e-3, coast-down 1.4e-3 against ROSS's), and ours and ROSS's
    differ by no more than their errors' sum."""
    r = REF[name]["runup"][label]
    ramp = _ramp(r["speed_points"])
    fe = fedata.load(name)
    m = FERotorModel(fe, 0.0, "midpoint", r["dt"], probe_node=r["probe_node"],
                     unbalance_node=r["unbalance_node"], unbalance_me=r["unbalance_magnitude"],
                     drive=True, W0=ramp.state(0.0)[1])
    y = [m.probe()]
    for k in range(r["n_steps"]):
        m.advance(r["dt"], None, *ramp.state(k * r["dt"]))
        y.append(m.probe())
    y = np.asarray(y)[:: r["decimation"]]
    ref = np.column_stack([r["reference"]["x"], r["reference"]["y"]])
    ross = np.column_stack([r["ross"]["x"], r["ross"]["y"]])
    scale = np.abs(ref).max()
    ours_err = np.abs(y - ref).max() / scale
    ross_err = np.abs(ross - ref).max() / scale
    assert ross_err == pytest.approx(r["ross_rel_error"])
    assert ours_err <= ross_err, (ours_err, ross_err)
    assert np.abs(y - ross).max() / scale <= ours_err + ross_err


# --- with ROSS --------------------------------------------------------------------------------
@needs_ross
@pytest.mark.parametrize("name", fedata.BUNDLED)
def test_rosss_rotors_export_to_the_bundled_files(name: str, tmp_path: Path) -> None:
    """export_arrays of ROSS's own rotor (as export_ross.py calls it) equals the bundled .npz:
    the matrices (and omega_max) to ROSS's assembly rounding (1e-12 of the largest entry),
    the rest exactly."""
    with contextlib.redirect_stdout(io.StringIO()):
        rotor = getattr(ROSS, name)()
    fe = fedata.load(name)
    grid = fe.speed_grid if fe.has_speed_grid else None
    arrays, _ = export_arrays(rotor, grid, fe.speed, fe.defaults["probe_node"],
                              fe.defaults["unbalance_node"], f"ross.{name}()")
    with np.load(fedata.bundled_path(name), allow_pickle=False) as z:
        assert set(z.files) == set(arrays)
        for k in z.files:
            if k == "provenance":
                continue
            a, b = np.asarray(arrays[k]), z[k]
            if a.dtype.kind == "f":
                assert np.abs(a - b).max() <= 1e-12 * max(np.abs(b).max(), 1.0), k
            else:
                assert np.array_equal(a, b), k


@needs_ross
def test_the_exported_ip_is_rosss() -> None:
    """export_arrays of ross.rotor_example() writes ROSS's rotor.Ip, which is also the
    inertia of ROSS's rigid spin: the sum of the theta-theta block of its 6-DOF M (an element's
    torsional mass block Im / 6 [[2, 1], [1, 2]], a disk's Ip on its theta), to the rounding of
    that sum (2 ndof eps of the block's absolute sum); and the three bundled files hold ROSS's
    rotor.Ip of their rotors (to 1e-14: the files were written from ROSS 2.3.0's value, and
    only the order of ROSS's summation could round otherwise)."""
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rotors = {name: getattr(ROSS, name)() for name in fedata.BUNDLED}
        arrays, _ = export_arrays(rotors["rotor_example"], speed=500.0)
    rotor = rotors["rotor_example"]
    assert arrays["Ip"].dtype == np.float64 and float(arrays["Ip"]) == float(rotor.Ip)
    for name, rotor in rotors.items():
        M6 = np.asarray(rotor.M(frequency=0.0), dtype=np.float64)
        th = np.arange(5, M6.shape[0], 6)
        block = M6[np.ix_(th, th)]
        tol = 2 * M6.shape[0] * np.finfo(float).eps * float(np.abs(block).sum())
        assert abs(float(block.sum()) - float(rotor.Ip)) <= tol, name
        with np.load(fedata.bundled_path(name), allow_pickle=False) as z:
            assert float(z["Ip"]) == pytest.approx(float(rotor.Ip), rel=1e-14, abs=0), name


@needs_ross
def test_export_ross_on_a_users_module(tmp_path: Path) -> None:
    out = tmp_path / "mine.npz"
    res = subprocess.run([sys.executable, "-m", "georotor.cli", "export-ross",
                          f"{ROOT / 'examples' / 'ross_rotor.py'}:rotor", "--speeds",
                          "0:1000:11", "--out", str(out)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    fe = fedata.load(out)
    assert fe.has_speed_grid and len(fe.speed_grid) == 11 and fe.ndof == 28
    assert fe.defaults == {"probe_node": 3, "unbalance_node": 3}
    bad = subprocess.run([sys.executable, "-m", "georotor.cli", "export-ross", "ross:nothing",
                          "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "'ross' has no 'nothing'" in bad.stderr


@needs_ross
def test_rosss_runup_live_against_ours() -> None:
    """ROSS's run_time_response with a speed array on rotor_example (0 -> 150 rad/s in 0.2 s)
    and FERotor's run-up on the same steps agree to their errors (each within 3e-4 of the
    other, relative to the peak: both second order at the same step)."""
    from ross.utils import convert_6dof_to_4dof

    with contextlib.redirect_stdout(io.StringIO()):
        r4 = convert_6dof_to_4dof(ROSS.rotor_example())
    ramp = _ramp([[0.0, 0.0], [0.2, 150.0]])
    dt, n = 1e-4, 2000
    t = np.arange(n + 1) * dt
    speed = np.array([ramp.state(tk)[1] for tk in t])
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        F = r4.unbalance_force_over_time([2], [1e-3], [0.0], speed, t).T
        yr = np.asarray(r4.run_time_response(speed, F, t).yout)[:, 12:14]
    m = FERotorModel(fedata.load("rotor_example"), 0.0, "midpoint", dt, unbalance_me=1e-3,
                     drive=True)
    y = [m.probe()]
    for k in range(n):
        m.advance(dt, None, *ramp.state(k * dt))
        y.append(m.probe())
    assert np.abs(np.asarray(y) - yr).max() <= 3e-4 * np.abs(yr).max()
