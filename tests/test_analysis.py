"""Campbell diagrams and unbalance responses (georotor.analysis), against independent sources:

* ROSS 2.3.0's run_campbell, run_modal, run_critical_speed and run_unbalance_response on the
  same rotors, stored in models/fe/ross_reference.json by models/fe/export_ross.py (always
  run), and live ROSS where it is installed (skipped otherwise);
* closed forms: a method's one-step map on a mode is its stability function at h lambda
  (Runge-Kutta methods: R(hA) has the eigenvalues R(h lambda)), Stormer-Verlet's
  (2/h) asin(w h/2), exp-strang's exact flow; a one-node rotor's frequencies and response;
* FERotor.fmu's time-domain steady state, a harmonic fitted after the transient decayed.

ROSS conventions (see ross_reference.json's notes): ROSS's own rotors are 6-DOF per node; the
references are run on ross.utils.convert_6dof_to_4dof(rotor), the lateral DOFs our .npz hold;
frequencies in rad/s (wd = Im lambda); log dec = 2 pi zeta / sqrt(1 - zeta^2); ROSS's
run_campbell shows the modes its MAC tracking found and fills lost ones with others (also
heavily damped ones, zeta >= 1/sqrt(2), which we leave out), so the comparison is mode by mode
on the eigenvalues, not by ROSS's mode index.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from fmuhelp import unzip_session

from georotor.analysis import campbell, unbalance_response
from georotor.analysis.campbell import STILL, ZETA_MAX, circular_parts, oscillating_modes
from georotor.core.methods import stability_limit
from georotor.errors import GeorotorError
from georotor.rotor import fedata

ROOT = Path(__file__).resolve().parent.parent
REF = json.loads((ROOT / "models" / "fe" / "ross_reference.json").read_text())["models"]
MODELS = fedata.BUNDLED


@pytest.fixture(scope="module")
def models() -> dict[str, fedata.FEModel]:
    return {name: fedata.load(name) for name in MODELS}


@pytest.fixture(scope="module")
def diagrams(models) -> dict:
    """Our Campbell diagram at ROSS's reference speeds, per model."""
    return {n: campbell(models[n], REF[n]["campbell"]["speeds"], modes=6) for n in MODELS}


def _lambda(wd: float, log_dec: float) -> complex:
    """The eigenvalue from wd = Im lambda and log dec = -2 pi Re lambda / Im lambda."""
    return complex(-log_dec * wd / (2 * math.pi), wd)


def _ours(table, speed: float) -> list[dict]:
    return [r for r in table.rows if r["speed_rad_s"] == speed]


# --- exact frequencies against ROSS ------------------------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_exact_frequencies_are_rosss_eigenvalues_selected_as_documented(diagrams, name) -> None:
    """At every speed our modes are ROSS's run_modal eigenvalues (K(W), C(W) at that speed) to
    1e-7, and exactly the 6 of smallest |lambda| with Im > 0, |lambda| > 0.1 and
    zeta < 1/sqrt(2) among them."""
    ref = REF[name]["campbell"]
    for speed, pool in zip(ref["speeds"], ref["pool"]):
        ev = np.array(pool["evalues_real"]) + 1j * np.array(pool["evalues_imag"])
        ev = ev[(ev.imag > 0) & (np.abs(ev) > 0.1) & (-ev.real < ZETA_MAX * np.abs(ev))]
        want = ev[np.argsort(np.abs(ev))][:6]
        rows = _ours(diagrams[name], speed)
        got = np.array([_lambda(r["exact_rad_s"], r["log_dec"]) for r in rows])
        got = got[np.argsort(np.abs(got))]
        assert len(got) == 6
        np.testing.assert_allclose(got, want, rtol=1e-7)


@pytest.mark.parametrize("name", MODELS)
def test_rosss_run_campbell_modes_are_ours(diagrams, name) -> None:
    """Every mode ROSS's run_campbell shows that our selection includes (zeta < 1/sqrt(2),
    |lambda| within our 6 lowest) is one of our rows: frequency and log dec to 1e-7; where
    ROSS says forward or backward we say the same (or planar, a line orbit whose sense ROSS
    reads from rounding); where ROSS says mixed and we do not, the nodes that disagree barely
    move (below STILL of the largest orbit: ROSS lets them vote) or every orbit is a line."""
    ref, fe = REF[name]["campbell"], fedata.load(name)
    matched = 0
    for i, speed in enumerate(ref["speeds"]):
        rows = _ours(diagrams[name], speed)
        lam = np.array([_lambda(r["exact_rad_s"], r["log_dec"]) for r in rows])
        for wd, ld, wh in zip(ref["wd"][i], ref["log_dec"][i], ref["whirl"][i]):
            L = _lambda(wd, ld)
            if ld >= 2 * math.pi or abs(L) > np.abs(lam).max() * (1 + 1e-7):
                continue
            k = int(np.argmin(np.abs(lam - L)))
            assert abs(lam[k] - L) <= 1e-7 * abs(L), (speed, wd, lam)
            matched += 1
            ours = rows[k]["whirl"]
            if wh in ("forward", "backward"):
                assert ours in (wh, "planar"), (speed, wd, wh, ours)
            elif ours != "mixed":
                lam_all, X, _ = oscillating_modes(fe.at(speed)[0], speed)
                q = X[: fe.ndof, int(np.argmin(np.abs(lam_all - lam[k])))]
                f, b = circular_parts(fe, q)
                size = f + b
                if ours == "planar":  # every orbit a line, to rounding
                    assert np.all(np.abs(f - b) <= STILL * size), (speed, wd)
                    continue
                dissent = (f < b) if ours == "forward" else (f > b)
                assert np.all(size[dissent] <= STILL * size.max()), (speed, wd, ours)
    assert matched >= 54  # of 54 to 90 ROSS rows: not a vacuous check


@pytest.mark.parametrize("name", MODELS)
def test_critical_speeds_equal_rosss(models, name) -> None:
    """Crossings of the exact curves with the 1x line equal ROSS's run_critical_speed (wd =
    speed) to 1e-4, each found on a 21-speed grid over +-2 % around it: linear interpolation
    (error ~ (grid step)^2 times the curvature) and, for the compressor, ROSS's spline of the
    coefficient tables against our linear interpolation between the exported grid's speeds.
    The compressor's inside its coefficient grid only (ROSS extrapolates its tables)."""
    fe = models[name]
    ross = REF[name]["critical_speeds_ross_4dof"]["wd"]
    if fe.has_speed_grid:
        ross = [w for w in ross if fe.speed_grid[0] < 0.98 * w and 1.02 * w < fe.speed_grid[-1]]
    assert len(ross) >= 2
    for w in ross:
        t = campbell(fe, np.linspace(0.98 * w, 1.02 * w, 21), modes=8)
        ours = [c["speed_rad_s"] for c in t.critical_speeds()]
        assert min(abs(np.array(ours) - w)) <= 1e-4 * w, (w, ours)


# --- numerical frequencies against closed forms --------------------------------------------
STABILITY = {  # R(z) of the Runge-Kutta methods: the one-step map on an eigenvalue lambda
    "midpoint": lambda z: (1 + z / 2) / (1 - z / 2),
    "gauss4": lambda z: (1 + z / 2 + z * z / 12) / (1 - z / 2 + z * z / 12),
    "rk4": lambda z: 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24,
    "heun": lambda z: 1 + z + z * z / 2,
    "exp-strang": np.exp,  # unforced, its step is the exact flow
}


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("method", list(STABILITY))
def test_numerical_frequency_is_the_stability_function_on_each_mode(models, name,
                                                                    method) -> None:
    """For a linear method the step is R(hA): each damped gyroscopic mode lambda becomes
    R(h lambda), so its numerical frequency is |arg R(h lambda)| / h (in [0, pi/h]: a mode
    above the step's Nyquist frequency appears at its alias). eig gives each mu to an
    absolute error of rounding times its conditioning, which arg mu = w_h h inherits: the
    check is |w_h - closed| h <= 1e-9. Implicit and exact-flow methods at theta = w h from
    ~0.04 to beyond pi (compressor's 6th mode at h = 2e-3), the explicit ones at 0.5 and 0.95
    of their stability limit."""
    fe = models[name]
    speeds = [fe.speed_grid[0], fe.speed] if fe.has_speed_grid else [0.0, fe.speed]
    limit = min(stability_limit(method, fe.at(W)[0].rotor(W)) for W in speeds)
    steps = (2e-4, 2e-3) if math.isinf(limit) else (0.5 * limit, 0.95 * limit)
    for h in steps:
        t = campbell(fe, speeds, modes=6, method=method, h=h)
        lam = np.array([_lambda(r["exact_rad_s"], r["log_dec"]) for r in t.rows])
        closed = np.abs(np.angle(STABILITY[method](h * lam))) / h
        assert np.abs(t["numerical_rad_s"] - closed).max() * h <= 1e-9
        assert t.meta["warnings"] == []


def test_an_unstable_map_is_reported_with_its_accuracy(models) -> None:
    """Beyond an explicit method's limit the table says so and how far to trust it (eig on a
    map that grows by rho per step: mu to ~eps rho); rotor_example's rk4 map at h = 2e-4
    grows by ~500 per step, and its frequencies still agree with R(h lambda) (module doc)."""
    t = campbell(models["rotor_example"], [0.0, 500.0], modes=6, method="rk4", h=2e-4)
    (w,) = t.meta["warnings"]
    assert "stability limit of 'rk4'" in w and "accurate only to about" in w
    lam = np.array([_lambda(r["exact_rad_s"], r["log_dec"]) for r in t.rows])
    closed = np.abs(np.angle(STABILITY["rk4"](2e-4 * lam))) / 2e-4
    assert np.abs(t["numerical_rad_s"] - closed).max() * 2e-4 <= 1e-9


def test_verlet_frequency_is_the_closed_form_on_an_undamped_rotor_at_rest(models) -> None:
    """rotor_example at speed 0 (C = 0, no gyroscopic term): Stormer-Verlet's frequency of a
    mode w is (2/h) asin(w h / 2), to 1e-9; the midpoint rule's (2/h) atan(w h / 2)."""
    fe = models["rotor_example"]
    for h in (2e-5, 1e-3):
        for method, law in (("verlet", np.arcsin), ("midpoint", np.arctan)):
            t = campbell(fe, [0.0], modes=6, method=method, h=h)
            w = t["exact_rad_s"]
            np.testing.assert_allclose(t["numerical_rad_s"], (2 / h) * law(w * h / 2),
                                       rtol=1e-9)


# --- a user's one-node rotor: closed forms -------------------------------------------------
M1, K1, C1, G1 = 2.0, 8.0e4, 3.0, 0.5  # kg, N/m, N s/m, kg (the x-y gyroscopic coupling)


def one_node(path: Path, c: float = C1) -> Path:
    """A user's .npz: one node, x and y of mass M1 on springs K1 with damping c and a
    gyroscopic coupling G = G1 [[0, 1], [-1, 0]] between them; alpha and beta stiff (100x
    the frequency) and uncoupled. z = x + i y obeys M1 z'' + (c - i W G1) z' + K1 z = Fz."""
    J = 1e-4
    kt = J * 1e4 * K1 / M1  # (100 omega)^2 J
    M = np.diag([M1, M1, J, J])
    K = np.diag([K1, K1, kt, kt])
    C = np.diag([c, c, 0.0, 0.0])
    G = np.zeros((4, 4))
    G[0, 1], G[1, 0] = G1, -G1
    np.savez(path, M=M, K=K, C=C, G=G, dofs_per_node=np.int64(4),
             node_positions=np.array([0.0]))
    return path


def test_one_node_rotor_frequencies_whirl_and_numerical(tmp_path: Path) -> None:
    """The roots of M1 s^2 + (c - i W G1) s + K1 = 0: s with Im s > 0 is a forward whirl at
    Im s, the other a backward one at |Im s|, log dec -2 pi Re s / |Im s| (to 1e-9); at
    W = 0 the two are one repeated eigenvalue, split into the forward and the backward circle;
    the midpoint rule's frequency is (2/h) atan(w h / 2) for c = 0."""
    path = one_node(tmp_path / "disk.npz")
    speeds = [0.0, 50.0, 400.0]
    t = campbell(str(path), speeds, modes=2)
    for W in speeds:
        s = np.roots([M1, C1 - 1j * W * G1, K1])
        want = {("forward" if x.imag > 0 else "backward"): x for x in s}
        for r in _ours(t, W):
            x = want[r["whirl"]]
            assert r["exact_rad_s"] == pytest.approx(abs(x.imag), rel=1e-9)
            assert r["log_dec"] == pytest.approx(-2 * math.pi * x.real / abs(x.imag), rel=1e-9)
        assert sorted(r["whirl"] for r in _ours(t, W)) == ["backward", "forward"]
    h = 1e-3
    t = campbell(str(one_node(tmp_path / "undamped.npz", c=0.0)), speeds, 2, "midpoint", h)
    np.testing.assert_allclose(t["numerical_rad_s"],
                               (2 / h) * np.arctan(t["exact_rad_s"] * h / 2), rtol=1e-12)


def test_one_node_rotor_unbalance_is_the_closed_form(tmp_path: Path) -> None:
    """(K1 - M1 W^2 + G1 W^2 + i C1 W) Z = me W^2 e^{i phase} for z = Z e^{iWt}: x has
    amplitude |Z| and phase arg Z, y = Im z lags by pi/2, the orbit is the forward circle of
    radius |Z| (to 1e-12)."""
    me, phase = 1e-4, 0.4
    speeds = np.linspace(20.0, 400.0, 9)
    t = unbalance_response(str(one_node(tmp_path / "disk.npz")), 0, me, speeds, 0, phase)
    Z = me * speeds**2 * np.exp(1j * phase) / (K1 - M1 * speeds**2 + G1 * speeds**2
                                                + 1j * C1 * speeds)
    for col, want in (("amplitude_x_m", np.abs(Z)), ("amplitude_y_m", np.abs(Z)),
                      ("major_axis_m", np.abs(Z))):
        np.testing.assert_allclose(t[col], want, rtol=1e-12)
    np.testing.assert_allclose(np.exp(1j * t["phase_x_rad"]), np.exp(1j * np.angle(Z)),
                               atol=1e-12)
    np.testing.assert_allclose(np.exp(1j * t["phase_y_rad"]),
                               np.exp(1j * (np.angle(Z) - math.pi / 2)), atol=1e-12)


def test_undamped_resonance_leaves_an_empty_row(tmp_path: Path) -> None:
    """At an undamped natural frequency there is no steady response: the row is empty and
    the warning says why; every other row is finite."""
    path = one_node(tmp_path / "undamped.npz", c=0.0)
    w = math.sqrt(K1 / (M1 - G1))  # K1 - (M1 - G1) W^2 = 0
    t = unbalance_response(str(path), 0, 1e-4, [0.5 * w, w, 1.5 * w], 0)
    assert math.isnan(t["amplitude_x_m"][1]) and np.isfinite(t["amplitude_x_m"][[0, 2]]).all()
    assert "no steady response" in t.meta["warnings"][-1]


# --- unbalance response against ROSS ----------------------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_unbalance_response_equals_rosss(models, name) -> None:
    """ROSS's run_unbalance_response with K(W), C(W) and its orbit's major axis: to 1e-8 for
    the constant-coefficient rotors and at the compressor's grid speeds (there our linear
    K(W), C(W) are ROSS's values); between grid speeds our linear interpolation against ROSS's
    spline of the coefficient tables, to 1e-3."""
    u, fe = REF[name]["unbalance_bode"], models[name]
    t = unbalance_response(fe, u["unbalance_node"], u["unbalance_magnitude"], u["speeds"],
                           u["probe_node"], u["unbalance_phase"])
    on_grid = np.array([not fe.has_speed_grid or np.any(np.isclose(W, fe.speed_grid,
                                                                   rtol=1e-12, atol=0))
                        for W in u["speeds"]])
    X = t["amplitude_x_m"] * np.exp(1j * t["phase_x_rad"])
    Y = t["amplitude_y_m"] * np.exp(1j * t["phase_y_rad"])
    Xr = np.array(u["x_magnitude"]) * np.exp(1j * np.array(u["x_phase"]))
    Yr = np.array(u["y_magnitude"]) * np.exp(1j * np.array(u["y_phase"]))
    err = np.maximum(np.abs(X - Xr) / np.abs(Xr), np.abs(Y - Yr) / np.abs(Yr))
    err_major = np.abs(t["major_axis_m"] / np.array(u["major_axis"]) - 1)
    assert on_grid.sum() >= 12
    assert err[on_grid].max() <= 1e-8 and err_major[on_grid].max() <= 1e-8
    if not on_grid.all():
        assert err[~on_grid].max() <= 1e-3 and err_major[~on_grid].max() <= 1e-3


def test_compressor_needs_k_and_c_at_speed(models) -> None:
    """The frozen export-speed matrices miss ROSS's response away from 1047 rad/s by far more
    than K(W), C(W) do: the speed grid matters (the frozen complex amplitude is off by more
    than 10 % at 450 rad/s)."""
    fe, u = models["compressor_example"], REF["compressor_example"]["unbalance_response"]
    W = 450.0
    k = u["speeds"].index(W)
    ross = u["ross"]["x_magnitude"][k] * np.exp(1j * u["ross"]["x_phase"][k])
    row = unbalance_response(fe, u["unbalance_node"], 1e-3, [W], u["probe_node"]).rows[0]
    ours = row["amplitude_x_m"] * np.exp(1j * row["phase_x_rad"])
    frozen = fe.harmonic_response(W, fe.unbalance_phasor(u["unbalance_node"], 1e-3, 0.0, W))[
        fe.dof(u["probe_node"])]
    assert abs(ours / ross - 1) < 1e-3 < 0.1 < abs(frozen / ross - 1)


# --- against FERotor.fmu's steady state ---------------------------------------------------
def fit_harmonic(t: np.ndarray, y: np.ndarray, W: float) -> np.ndarray:
    """Complex amplitudes Q of y(t) ~ Re(Q e^{iWt}) + c (least squares, every column)."""
    A = np.column_stack([np.cos(W * t), -np.sin(W * t), np.ones_like(t)])
    c = np.linalg.lstsq(A, y, rcond=None)[0]
    return c[0] + 1j * c[1]


@pytest.fixture(scope="module")
def ferotor_fmu(fmu_dir: Path):
    yield from unzip_session(fmu_dir, "FERotor")


# (model, speed): constant-coefficient speeds off and near the critical ones, and the
# compressor at its export speed (where the FMU's K, C are K(W), C(W))
STEADY = [("rotor_example_with_damping", 100.0), ("rotor_example_with_damping", 181.0),
          ("rotor_example_with_damping", 700.0), ("compressor_example", 1047.1975511965977)]


def settle_time(fe: fedata.FEModel, W: float, node: int, probe: int, me: float,
                tol: float = 1e-6) -> float:
    """When the transient from rest has decayed at the probe to tol of the steady amplitude:
    the free motion starts at minus the steady state, x_h(0) = -(Re Q, Re(i W M Q)), its modal
    parts c = V^-1 x_h(0) decay as e^{Re(lambda) t}; the bound is the sum of their moduli at
    the probe (lightly damped high modes that the unbalance hardly excites do not count)."""
    f = fe.at(W)[0]
    Q = f.harmonic_response(W, fe.unbalance_phasor(node, me, 0.0, W))
    lam, V = np.linalg.eig(f.rotor(W).A)
    c = np.linalg.solve(V, -np.concatenate([Q.real, (1j * W * (f.M @ Q)).real]))
    dofs = [fe.dof(probe, 0), fe.dof(probe, 1)]
    a = np.abs(V[dofs] * c).sum(axis=0)
    level = tol * np.abs(Q[dofs]).min()
    t = 1e-3
    while (a * np.exp(lam.real * t)).sum() > level:
        t *= 1.1
    return t


@pytest.mark.parametrize("name,W", STEADY)
def test_unbalance_response_equals_the_fmus_steady_state(ferotor_fmu, models, name, W) -> None:
    """FERotor.fmu (midpoint, h = 2.5e-5) from rest: once the transient has decayed to 1e-6
    of the steady amplitude (settle_time), the probe's harmonic fitted over 10 periods (not
    peak to peak) equals the table's amplitudes, phases and major axis. Tolerance 2e-3: the
    midpoint rule's phase error at the forcing, about (W h)^2 / 12 <= 3e-5, amplified by up to
    1/(2 zeta) near a critical speed (zeta >= 0.004 here: x 125)."""
    fe = models[name]
    u = REF[name]["unbalance_response"]
    probe, node = u["probe_node"], u["unbalance_node"]
    row = unbalance_response(fe, node, 1e-3, [W], probe).rows[0]
    H = 2 * math.pi / W / 40  # 40 samples a period
    n0 = int(math.ceil(settle_time(fe, W, node, probe, 1e-3) / H))
    n = 400
    with ferotor_fmu.instance() as inst:
        inst.init(model=name, Omega=W, method="midpoint", h=2.5e-5, probe_node=probe,
                  unbalance_node=node, force_node=probe, unbalance_me=1e-3)
        inst.run(H, n0, names=("probe_x",))
        y = np.asarray(inst.run(H, n, t0=n0 * H, names=("probe_x", "probe_y")))
    t = (n0 + 1 + np.arange(n)) * H
    X, Y = fit_harmonic(t, y, W)
    want_X = row["amplitude_x_m"] * np.exp(1j * row["phase_x_rad"])
    want_Y = row["amplitude_y_m"] * np.exp(1j * row["phase_y_rad"])
    assert abs(X - want_X) <= 2e-3 * abs(want_X), (X, want_X)
    assert abs(Y - want_Y) <= 2e-3 * abs(want_Y), (Y, want_Y)
    major = 0.5 * (abs(X + 1j * Y) + abs(X - 1j * Y))
    assert major == pytest.approx(row["major_axis_m"], rel=2e-3)


# --- bad input -------------------------------------------------------------------------------
def test_bad_input_is_refused_naming_it(models, tmp_path: Path) -> None:
    fe = models["rotor_example"]
    for kwargs, match in ((dict(speeds=[]), "speeds"), (dict(speeds=[0.0, math.nan]), "speeds"),
                          (dict(modes=0), "modes"), (dict(method="midpoint"), "h"),
                          (dict(method="bogus", h=1e-3), "unknown method"),
                          (dict(method="midpoint", h=-1.0), "h")):
        args = {"speeds": [0.0], **kwargs}
        with pytest.raises(GeorotorError, match=match):
            campbell(fe, **args)
    for args, match in (((fe, 99, 1e-3, [1.0], 3), "node"), ((fe, 2, 0.0, [1.0], 3), "me"),
                        ((fe, 2, 1e-3, [1.0], -1), "probe"),
                        (("nonexistent_model", 2, 1e-3, [1.0], 3), "model")):
        with pytest.raises(GeorotorError, match=match):
            unbalance_response(*args)


# --- live ROSS (optional) -------------------------------------------------------------------
def test_against_live_ross(models) -> None:
    """With ROSS installed: its run_campbell on rotor_example's 4-DOF rotor at new speeds
    equals ours (every ROSS mode with log dec < 2 pi is ours, to 1e-7), and its
    run_unbalance_response on rotor_example_with_damping ours (to 1e-8)."""
    rs = pytest.importorskip("ross")
    from ross.utils import convert_6dof_to_4dof

    speeds = np.array([50.0, 350.0, 750.0])
    r4 = convert_6dof_to_4dof(rs.rotor_example())
    camp = r4.run_campbell(speeds, frequencies=6)
    t = campbell(models["rotor_example"], speeds, modes=6)
    for i, W in enumerate(speeds):
        lam = np.array([_lambda(r["exact_rad_s"], r["log_dec"]) for r in _ours(t, W)])
        for wd, ld in zip(np.asarray(camp.wd)[i], np.asarray(camp.log_dec)[i]):
            L = _lambda(wd, ld)
            assert np.min(np.abs(lam - L)) <= 1e-7 * abs(L)
    r4 = convert_6dof_to_4dof(rs.rotor_example_with_damping())
    W = np.array([150.0, 500.0])
    resp = r4.run_unbalance_response(node=[12], unbalance_magnitude=[1e-3],
                                     unbalance_phase=[0.0], frequency=W)
    X = np.asarray(resp.forced_resp)[4 * 18]
    u = unbalance_response(models["rotor_example_with_damping"], 12, 1e-3, W, 18)
    np.testing.assert_allclose(u["amplitude_x_m"] * np.exp(1j * u["phase_x_rad"]), X,
                               rtol=1e-8)
