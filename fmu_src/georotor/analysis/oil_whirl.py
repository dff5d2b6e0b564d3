"""Oil whirl of a Jeffcott rotor on two plain journal bearings: the rig's FE model and the onset
of instability from the bearings' linearized coefficients.

The rotor (:func:`jeffcott_model`): a uniform steel shaft between two journals, a disc at
midspan, as an FE model of georotor's .npz format (models/fe/README.md: 4 dofs a node
[x, y, alpha, beta], beta = dx/dz, alpha = -dy/dz): two Euler-Bernoulli beam elements
(Hermite cubics: their nodal static stiffness is exact; the stiffness and consistent mass
matrices of Przemieniecki, Theory of Matrix Structural Analysis, 1968, ch. 5), the disc's
mass and diametral inertia at the middle node. No support in K: the journals (nodes 0 and 2)
are the ports where the FluidFilmBearings act. G = 0: the disc's gyroscopic couple acts on
the tilt of the middle node, which the symmetric (cylindrical) whirl mode leaves at zero.

The rotor's weight W = (m_shaft + m_disc) g acts at the disc: by the statics of a beam on two
supports each bearing carries W / 2 upwards, whatever the bearings (their forces at rest are
the reactions). The static equilibrium of each journal is the bearing's
(:meth:`~georotor.components.fluidfilm.FluidFilmBearingModel.static_equilibrium`); the
rotor's at speed omega adds the shaft's static deflection under the weight.

Linear stability at omega (:func:`eigenvalues`): M q'' + (C + C_b) q' + (K + K_b) q = 0 with
the bearings' K, C (the port convention, K = -dF/dq, C = -dF/dv) at the equilibrium added at
the journals' x, y dofs; the onset speed (:func:`onset_speed`) is where the largest real part
of the eigenvalues crosses zero (brentq), the whirl frequency ratio that mode's imaginary part
over omega (about 1/2 for a lightly loaded journal bearing: the oil's mean circumferential
speed; Childs, Turbomachinery Rotordynamics, 1993, ch. 3; Newkirk and Taylor 1925).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ..components.fluidfilm import FluidFilmBearingModel

GRAVITY = 9.80665  # standard gravity [m/s2] (CGPM 1901)
STEEL_E, STEEL_RHO = 2.11e11, 7810.0  # Young's modulus [Pa], density [kg/m3] (ROSS's steel)

# The rig: shaft length [m] and diameter [m]; disc mass [kg], diametral and polar inertia
# [kg.m2] (a steel disc 0.2 m across and 33 mm thick: m (3 r^2 + t^2) / 12, m r^2 / 2); the
# bearings: FluidFilmBearing's start values.
RIG = {"length": 0.5, "diameter": 0.03, "disc_mass": 8.0, "disc_Id": 0.02, "disc_Ip": 0.04}
BEARING = {"R": 0.025, "L": 0.02, "c": 5e-5, "mu": 0.02}
PORTS = (0, 2)  # the journals' nodes
# jeffcott_model() as a model file (written by write_model; tests/test_oil_whirl.py checks it):
# the OilWhirl system's rotor, georotor build-fmu --model MODEL_FILE --ports 0,2
MODEL_FILE = Path(__file__).resolve().with_name("jeffcott_oil_whirl.npz")
DISC = 1


def _beam(EI: float, rhoA: float, le: float) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of an Euler-Bernoulli element in one plane, dofs (w1,
    w1', w2, w2')."""
    k = EI / le ** 3 * np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le ** 2, -6 * le,
                                                              2 * le ** 2],
                                 [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le ** 2, -6 * le,
                                                               4 * le ** 2]])
    m = rhoA * le / 420 * np.array([[156, 22 * le, 54, -13 * le], [22 * le, 4 * le ** 2,
                                                                   13 * le, -3 * le ** 2],
                                    [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le ** 2,
                                                                   -22 * le, 4 * le ** 2]])
    return k, m


def jeffcott_model(rig: dict = RIG) -> dict[str, np.ndarray]:
    """The rotor's FE matrices in georotor's .npz layout (M, K, C, G, dofs_per_node,
    node_positions, probe_node, unbalance_node, Ip), 3 nodes, 12 dofs."""
    Ls, d = rig["length"], rig["diameter"]
    A, I = math.pi * d ** 2 / 4, math.pi * d ** 4 / 64
    k, m = _beam(STEEL_E * I, STEEL_RHO * A, Ls / 2)
    n = 12
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e in range(2):
        a, b = 4 * e, 4 * (e + 1)
        # x plane: (x, beta = dx/dz); y plane: (y, -alpha = dy/dz)
        for disp, rot, sign in ((0, 3, 1.0), (1, 2, -1.0)):
            idx = [a + disp, a + rot, b + disp, b + rot]
            T = np.diag([1.0, sign, 1.0, sign])
            K[np.ix_(idx, idx)] += T @ k @ T
            M[np.ix_(idx, idx)] += T @ m @ T
    j = 4 * DISC
    M[j, j] += rig["disc_mass"]
    M[j + 1, j + 1] += rig["disc_mass"]
    M[j + 2, j + 2] += rig["disc_Id"]
    M[j + 3, j + 3] += rig["disc_Id"]
    shaft_Ip = STEEL_RHO * Ls * math.pi * d ** 4 / 32
    return {"M": M, "K": K, "C": np.zeros((n, n)), "G": np.zeros((n, n)),
            "dofs_per_node": np.array(4), "node_positions": np.array([0.0, Ls / 2, Ls]),
            "probe_node": np.array(DISC), "unbalance_node": np.array(DISC),
            "Ip": np.array(rig["disc_Ip"] + shaft_Ip)}


def write_model(path: Path = MODEL_FILE) -> Path:
    """jeffcott_model() as an .npz model file at ``path``."""
    np.savez(path, **jeffcott_model())
    return path


def weight(rig: dict = RIG) -> float:
    """The rotor's weight [N]: shaft and disc."""
    d = rig["diameter"]
    return (STEEL_RHO * math.pi * d ** 2 / 4 * rig["length"] + rig["disc_mass"]) * GRAVITY


def coefficients(omega: float, rig: dict = RIG, bearing: dict = BEARING
                 ) -> tuple[tuple[float, float], np.ndarray, np.ndarray]:
    """Each journal's static equilibrium (x, y) under W / 2 at the spin omega and the bearing's
    K, C there."""
    b = FluidFilmBearingModel(**bearing)
    x, y = b.static_equilibrium((0.0, -weight(rig) / 2), omega)
    K, C = b.jacobians(x, y, 0.0, 0.0, omega)
    return (x, y), np.array(K), np.array(C)


def eigenvalues(omega: float, rig: dict = RIG, bearing: dict = BEARING) -> np.ndarray:
    """The eigenvalues of the rotor linearized about its static equilibrium at omega."""
    fe = jeffcott_model(rig)
    _, Kb, Cb = coefficients(omega, rig, bearing)
    K, C, M = fe["K"].copy(), fe["C"] + omega * fe["G"], fe["M"]
    for node in PORTS:
        i = slice(4 * node, 4 * node + 2)
        K[i, i] += Kb
        C[i, i] += Cb
    n = len(M)
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    return np.linalg.eigvals(A)


def growth(omega: float, rig: dict = RIG, bearing: dict = BEARING) -> float:
    """The largest real part of the eigenvalues at omega [1/s]."""
    return float(np.max(eigenvalues(omega, rig, bearing).real))


def onset_speed(low: float, high: float, rig: dict = RIG, bearing: dict = BEARING,
                xtol: float = 1e-9) -> float:
    """The speed in [low, high] where the equilibrium loses stability (growth changes sign)."""
    return brentq(lambda w: growth(w, rig, bearing), low, high, xtol=xtol, rtol=1e-13)


def whirl_ratio(omega: float, rig: dict = RIG, bearing: dict = BEARING) -> float:
    """|imaginary part| / omega of the least stable eigenvalue."""
    lam = eigenvalues(omega, rig, bearing)
    top = lam[np.argmax(lam.real)]
    return abs(top.imag) / omega


# --- the rig as a co-simulation (FMUs in georotor.host.cosim) ---------------------------
VARIANT = "FERotor_oil_whirl"  # the rotor FMU: georotor build-fmu --model <npz> --ports 0,2
PORT_WIRES = ("x", "y", "vx", "vy")
PORT_FORCES = ("Fx", "Fy", "kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy")
# The release: the rotor starts at rest in the static deflection under (1 + RELEASE) times
# its weight, held by supports that carry W / 2 each at the journals' equilibrium: a
# perturbation of 1e-3 of the static one, small enough that the run stays linear.
RELEASE = 1e-3


def secant_support(q: tuple[float, float], load: float) -> np.ndarray:
    """A 2 x 2 stiffness S with S q = (0, -load): a scaled rotation, the support that holds the
    journal at q under the load (the FE rotor's release starts from K^-1 F with the ports'
    start stiffness in K; this S makes its journals start at the bearings' equilibrium)."""
    r, psi = math.hypot(*q), math.atan2(q[1], q[0])
    th = -0.5 * math.pi - psi
    return (load / r) * np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])


def rig_system(fmu_dir, omega: float, H: float, rig: dict = RIG, bearing: dict = BEARING,
        release: float = RELEASE):
    """The co-simulated rig at the constant speed omega (a georotor.host.cosim System): the
    rotor (VARIANT.fmu, midpoint at h = H, weight at the disc through its Fy input, released
    from (1 + release) W near the static equilibrium) with a FluidFilmBearing.fmu at each port
    (x, y, vx, vy to the bearing; its force and Jacobians back; the rotor's shaft_speed to its
    phi_dot); port_delay = 1 (our master's Jacobi ordering). Also returns the journals'
    equilibrium (x, y)."""
    from ..host.cosim import System

    fmu_dir = Path(fmu_dir)
    W = weight(rig)
    q_e, _, _ = coefficients(omega, rig, bearing)
    S = secant_support(q_e, W / 2)
    params = {"Omega": omega, "method": "midpoint", "h": H, "unbalance_me": 0.0, "Fy": -W,
              "release_Fy": -W * (1 + release), "port_delay": 1}
    for k in (1, 2):
        params.update({f"port{k}_{n}": float(v) for n, v in zip(PORT_FORCES[2:6], S.ravel())})
    s = System()
    s.add("rotor", fmu_dir / f"{VARIANT}.fmu", params)
    for k in (1, 2):
        s.add(f"bearing{k}", fmu_dir / "FluidFilmBearing.fmu", dict(bearing))
        s.connect("rotor.shaft_speed", f"bearing{k}.phi_dot")
        for w in PORT_WIRES:
            s.connect(f"rotor.port{k}_{w}", f"bearing{k}.{w}")
        for f in PORT_FORCES:
            s.connect(f"bearing{k}.{f}", f"rotor.port{k}_{f}")
    return s, q_e


def envelope_growth(t: np.ndarray, a: np.ndarray, period: float) -> float:
    """The growth rate [1/s] of a whirl's amplitude a(t): the largest |a| in each whirl period,
    a least-squares line through their logarithms over the run's second half (the faster
    modes the release excites have died out by then)."""
    n = int((t[-1] - t[0]) / period)
    tp, ap = [], []
    for k in range(n):
        m = (t >= t[0] + k * period) & (t < t[0] + (k + 1) * period)
        i = int(np.argmax(a[m]))
        tp.append(t[m][i])
        ap.append(a[m][i])
    h = len(tp) // 2
    return float(np.polyfit(tp[h:], np.log(ap[h:]), 1)[0])
