"""Finite-element rotor data: M q'' + (C + Omega G) q' + K q = F(t) from an ``.npz`` of matrices.

A model file (the bundled ones are package data, ``georotor/rotor/fe_models/*.npz``, written by
``models/fe/export_ross.py``; or a user's own) is
*data*: it is read with numpy's .npy reader (``allow_pickle=False``) and validated key by key,
so a file can never run code. Before any array is read, every member's .npy header is read
(bounded: HEADER_MAX) and checked, each key must be one member, and the sizes they declare,
with the working matrices, are compared with the memory budget; the arrays are then read from
those same members (:class:`_Archive`). Required keys: ``M, K, C, G`` (ndof x ndof float64),
``dofs_per_node`` (4: [x, y, alpha, beta] or 6: ROSS's [x, y, z, alpha, beta, theta]) and
``node_positions`` [m].
Optional: ``speed`` (the speed K and C were evaluated at), ``provenance``, ``bearing_nodes``,
``bearing_tags``, ``bearing_types``, ``bearing_K``, ``bearing_C`` ((n_b, 2, 2) lateral
coefficients of each bearing/seal on the x, y dofs of its node, at ``speed``), ``Ksdt`` (the
stiffness that multiplies the shaft's angular acceleration in a run-up), ``Ip`` (the polar
moment of inertia of the rotating assembly [kg.m2]: a torque-driven shaft's default J), a
speed grid
``coef_speed_grid`` (n_s increasing speeds [rad/s]) with ``bearing_K_grid``, ``bearing_C_grid``
((n_b, n_s, 2, 2): each element's coefficients there), and ``probe_node``,
``unbalance_node`` (the model's own default nodes).

Node numbers are ROSS's (0-based); the dof of direction ``local`` at ``node`` is
``dofs_per_node * node + local`` (x: local 0, y: local 1, in both layouts).

K and C are the matrices at the export ``speed``. With a speed grid, K(W) and C(W) at any speed
W are :meth:`FEModel.matrices_at`: the matrices without the bearings and seals, plus every
element's coefficients interpolated linearly in W between the grid points (held at the end
values outside the grid, which the call reports).

What this module gives (the FMU's core object, :mod:`georotor.rotor.fe`, and in-process users):

* :func:`load`: a validated :class:`FEModel`, by bundled name or path;
* :meth:`FEModel.rotor`: the core's :class:`georotor.core.systems.Rotor` at speed Omega;
* :meth:`FEModel.harmonic_response`: the steady harmonic solution
  (K - W^2 M + i W (C + W G)) X = F (the reference of the unbalance tests);
* :meth:`FEModel.modal_frequencies`: damped natural frequencies at a speed, selected as ROSS's
  ``run_modal`` selects them;
* :meth:`FEModel.reduce`: modal truncation to the lowest r undamped non-rotating modes;
* :meth:`FEModel.without_elements` and :meth:`FEModel.with_coefficients`: a model with some
  bearings and seals taken out of K and C (a port's component supplies them instead), or with
  constant 2 x 2 coefficients added at nodes (a port's coupling linearization).
"""

from __future__ import annotations

import dataclasses
import io
import math
import struct
import sys
import zipfile
import zlib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from numpy.lib import format as npformat

from ..core.cache import MEMORY_FRACTION
from ..core.cache import memory_budget as budget_bytes
from ..core.systems import Rotor, rotor
from ..errors import GeorotorError, Range, check_finite, shown

REQUIRED = ("M", "K", "C", "G", "dofs_per_node", "node_positions")
BEARING_KEYS = ("bearing_nodes", "bearing_K", "bearing_C")
# The bundled models: package data of georotor.rotor.fe_models, found from any install (and
# from an FMU's own copy of the package).
BUNDLED = ("rotor_example", "rotor_example_with_damping", "compressor_example")
# Bundled too, for the systems with components at its bearings' ports only: ROSS's
# rotor_amb_example (`georotor export-ross ross:rotor_amb_example --probe 29 --unbalance 29`),
# whose magnetic bearings are frequency-dependent linearizations of an actuator and its
# controller; its AMBRig (georotor.build.systems) puts MagneticBearing and AMBController FMUs at
# those ports instead. Not among BUNDLED: alone, its K and C hold the bearings at one speed.
PORTED_MODELS = ("rotor_amb_example",)
# Symmetry/skewness tolerance relative to the largest entry: ROSS assembles M and G symmetric /
# skew to the last bit (max |M - M^T| = 0 in the bundled files), so 1e-10 only absorbs a
# user's rounding (e.g. matrices written with 12 significant digits).
SYM_TOL = 1e-10
# bearing_types of the coefficients a port's coupling adds (FEModel.with_coefficients): never
# a bearing or seal of the model, so never in its reaction outputs.
PORT = "Port"


@dataclass(frozen=True, eq=False)
class FEModel:
    """A validated finite-element rotor model (all arrays float64 / int)."""

    name: str
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    dofs_per_node: int
    node_positions: np.ndarray
    speed: float = math.nan  # export speed of K, C [rad/s] (nan: not given)
    speed_dependent: bool = False
    provenance: str = ""
    bearing_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    bearing_tags: tuple[str, ...] = ()
    bearing_types: tuple[str, ...] = ()
    bearing_K: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    bearing_C: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    Ksdt: np.ndarray | None = None  # multiplies the angular acceleration W' (None: not given)
    speed_grid: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bearing_K_grid: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2, 2)))
    bearing_C_grid: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2, 2)))
    defaults: dict[str, int] = field(default_factory=dict)  # probe_node, unbalance_node
    Ip: float = math.nan  # polar moment of the rotating assembly [kg.m2] (nan: not given)

    @property
    def ndof(self) -> int:
        return self.M.shape[0]

    @property
    def n_nodes(self) -> int:
        return self.ndof // self.dofs_per_node

    def check_node(self, name: str, node: int) -> int:
        """``node`` as an int in 0..n_nodes-1, else GeorotorError naming ``name``."""
        nodes = Range(0, self.n_nodes - 1, integer=True)
        if isinstance(node, float) and not node.is_integer() or not nodes.contains(node):
            raise GeorotorError(name, f"node {node} out of range: model {self.name!r} has nodes "
                                f"0..{self.n_nodes - 1}")
        return int(node)

    def dof(self, node: int, local: int = 0) -> int:
        """Global dof index of direction ``local`` (0: x, 1: y) at ``node`` (ROSS numbering)."""
        return self.dofs_per_node * node + local

    def selector(self, node: int) -> np.ndarray:
        """(2, ndof) 0/1 matrix picking (x, y) of ``node``."""
        P = np.zeros((2, self.ndof))
        P[0, self.dof(node, 0)] = P[1, self.dof(node, 1)] = 1.0
        return P

    @property
    def K_sym(self) -> np.ndarray:
        return 0.5 * (self.K + self.K.T)

    def rotor(self, Omega: float) -> Rotor:
        """The core's Rotor at speed Omega (K, C as exported, at ``self.speed``)."""
        return rotor(self.M, self.K, self.C, self.G, check_finite("Omega", Omega))

    # --- speed-dependent bearings ------------------------------------------------------------
    @property
    def has_speed_grid(self) -> bool:
        return self.speed_grid.size > 0

    def inside(self, W: float) -> bool:
        """W within the coefficient grid (always, without a grid)."""
        g = self.speed_grid
        return not self.has_speed_grid or bool(g[0] <= W <= g[-1])

    def coefficients_at(self, W: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """(K_b, C_b, inside): every element's (n_b, 2, 2) coefficients at speed W, linear
        between the grid points, the end values held outside; ``inside``: W within the grid.
        Without a grid, the coefficients at the export speed (inside = True)."""
        if not self.has_speed_grid:
            return self.bearing_K, self.bearing_C, True
        g = self.speed_grid
        w = min(max(float(W), g[0]), g[-1])
        i = min(int(np.searchsorted(g, w, side="right")) - 1, len(g) - 2)
        a = (w - g[i]) / (g[i + 1] - g[i])
        Kb = (1 - a) * self.bearing_K_grid[:, i] + a * self.bearing_K_grid[:, i + 1]
        Cb = (1 - a) * self.bearing_C_grid[:, i] + a * self.bearing_C_grid[:, i + 1]
        return Kb, Cb, self.inside(W)

    def scatter(self, coef: np.ndarray, nodes: np.ndarray | None = None) -> np.ndarray:
        """The ndof x ndof matrix of element coefficients (n_b, 2, 2) on their nodes' x, y
        (``nodes``: default the elements' own)."""
        out = np.zeros((self.ndof, self.ndof))
        for b, node in enumerate(self.bearing_nodes if nodes is None else nodes):
            i = self.dof(int(node), 0)
            out[i:i + 2, i:i + 2] += coef[b]
        return out

    def elements_at(self, nodes: tuple[int, ...]) -> list[int]:
        """Indices of the bearing and seal elements at these nodes."""
        at = {int(n) for n in nodes}
        return [b for b, node in enumerate(self.bearing_nodes) if int(node) in at]

    def without_elements(self, indices: list[int]) -> FEModel:
        """The model without these bearing and seal elements: their coefficients taken out of
        K and C (on the speed grid too: K(W) keeps only the others), the elements dropped."""
        out = sorted(set(indices))
        keep = [b for b in range(len(self.bearing_nodes)) if b not in out]
        nodes = self.bearing_nodes[out]
        grids = {}
        if self.has_speed_grid:
            grids = {"bearing_K_grid": self.bearing_K_grid[keep],
                     "bearing_C_grid": self.bearing_C_grid[keep]}

        def pick(labels: tuple[str, ...]) -> tuple[str, ...]:
            return tuple(labels[b] for b in keep) if labels else labels

        return dataclasses.replace(
            self, K=self.K - self.scatter(self.bearing_K[out], nodes),
            C=self.C - self.scatter(self.bearing_C[out], nodes),
            bearing_nodes=self.bearing_nodes[keep], bearing_tags=pick(self.bearing_tags),
            bearing_types=pick(self.bearing_types), bearing_K=self.bearing_K[keep],
            bearing_C=self.bearing_C[keep], **grids)

    def with_coefficients(self, nodes: tuple[int, ...], K: np.ndarray, C: np.ndarray
                          ) -> FEModel:
        """The model with constant coefficients K[k], C[k] ((p, 2, 2)) added at nodes[k]'s x
        and y: elements of type PORT, the same at every speed of the grid."""
        p = len(nodes)
        K, C = np.asarray(K, float).reshape(p, 2, 2), np.asarray(C, float).reshape(p, 2, 2)
        nodes_a = np.asarray(nodes, int)
        grids = {}
        if self.has_speed_grid:
            ns = len(self.speed_grid)
            grids = {"bearing_K_grid": np.concatenate(
                         [self.bearing_K_grid, np.repeat(K[:, None], ns, axis=1)]),
                     "bearing_C_grid": np.concatenate(
                         [self.bearing_C_grid, np.repeat(C[:, None], ns, axis=1)])}
        types = self.bearing_types or ("",) * len(self.bearing_nodes)
        tags = self.bearing_tags or ("",) * len(self.bearing_nodes)
        return dataclasses.replace(
            self, K=self.K + self.scatter(K, nodes_a), C=self.C + self.scatter(C, nodes_a),
            bearing_nodes=np.concatenate([self.bearing_nodes, nodes_a]),
            bearing_tags=tags + tuple(f"port {k + 1}" for k in range(p)),
            bearing_types=types + (PORT,) * p,
            bearing_K=np.concatenate([self.bearing_K, K]),
            bearing_C=np.concatenate([self.bearing_C, C]), **grids)

    def matrices_at(self, W: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """(K(W), C(W), inside): the matrices with every element's coefficients at speed W
        (:meth:`coefficients_at`); K and C themselves without a speed grid."""
        if not self.has_speed_grid:
            return self.K, self.C, True
        Kb, Cb, inside = self.coefficients_at(W)
        K0, C0 = self.shaft_matrices()
        return K0 + self.scatter(Kb), C0 + self.scatter(Cb), inside

    def shaft_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """K and C without the bearings and seals (shaft and disks: speed-independent)."""
        return self.K - self.scatter(self.bearing_K), self.C - self.scatter(self.bearing_C)

    def grid_matrix(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(K(g_i), C(g_i)) at speed g_i of the grid: every element's tabulated coefficients
        there; (K, C) without a grid. K(W), C(W) is linear between them."""
        if not self.has_speed_grid:
            return self.K, self.C
        K0, C0 = self.shaft_matrices()
        return (K0 + self.scatter(self.bearing_K_grid[:, i]),
                C0 + self.scatter(self.bearing_C_grid[:, i]))

    def at(self, W: float) -> tuple[FEModel, bool]:
        """(the model with K(W), C(W) as its K and C, inside): every bearing's and seal's
        coefficients at speed W (:meth:`matrices_at`: linear between the grid speeds, the
        end values held outside, ``inside`` False then); the model itself when it has no
        speed grid (its K and C hold at every speed)."""
        if not self.has_speed_grid:
            return self, True
        K, C, inside = self.matrices_at(W)
        Kb, Cb, _ = self.coefficients_at(W)
        none = np.zeros((0, 0, 2, 2))
        return dataclasses.replace(self, K=K, C=C, speed=float(W), bearing_K=Kb, bearing_C=Cb,
                                   speed_grid=np.zeros(0), bearing_K_grid=none,
                                   bearing_C_grid=none), inside

    def grid_text(self) -> str:
        """'a..b rad/s', the span of the coefficient grid (for messages)."""
        g = self.speed_grid
        return f"{g[0]:.6g}..{g[-1]:.6g} rad/s" if g.size else "none"

    def omega_max(self) -> float:
        """Highest undamped non-rotating natural frequency sqrt(max eig(sym K, M)) [rad/s]."""
        n = self.ndof
        w2 = sla.eigh(self.K_sym, self.M, eigvals_only=True, subset_by_index=[n - 1, n - 1])
        return float(math.sqrt(max(w2[-1], 0.0)))

    # --- forcing and the harmonic solution ---------------------------------------------------
    def unbalance_phasor(self, node: int, me: float, phase: float, W: float) -> np.ndarray:
        """F with Re(F e^{iWt}) = ROSS's unbalance force at constant speed:
        Fx = me W^2 cos(W t + phase), Fy = me W^2 sin(W t + phase) at ``node``."""
        F = np.zeros(self.ndof, complex)
        a = me * W * W * np.exp(1j * phase)
        F[self.dof(node, 0)] = a
        F[self.dof(node, 1)] = -1j * a  # sin(x) = Re(-i e^{ix})
        return F

    def harmonic_matrix(self, W: float, Omega: float | None = None) -> np.ndarray:
        """K - W^2 M + i W (C + Omega G): the steady harmonic equation's matrix at frequency W
        and shaft speed Omega (default W, synchronous)."""
        Om = W if Omega is None else Omega
        return self.K - W * W * self.M + 1j * W * (self.C + Om * self.G)

    def harmonic_response(self, W: float, F: np.ndarray, Omega: float | None = None
                          ) -> np.ndarray:
        """X of the steady q(t) = Re(X e^{iWt}) under Re(F e^{iWt}) at shaft speed Omega
        (default W, synchronous): (K - W^2 M + i W (C + Omega G)) X = F."""
        return np.linalg.solve(self.harmonic_matrix(W, Omega), F)

    def modal_frequencies(self, Omega: float, num_modes: int = 8) -> dict[str, np.ndarray]:
        """Damped eigenvalues at speed Omega, selected as ROSS 2.3.0's ``run_modal`` does.

        ROSS takes the 2 num_modes eigenvalues of the state matrix nearest 1 (ARPACK,
        sigma = 1), drops |lambda| <= 0.1, and sorts by wd = Im(lambda) with wd > 0 first;
        wn = |lambda|, damping ratio -Re(lambda)/|lambda| (see ross_reference.json's note).
        """
        lam = np.linalg.eigvals(self.rotor(Omega).A)
        lam = lam[np.abs(lam) > 0.1]
        lam = lam[np.argsort(np.abs(lam - 1.0), kind="stable")][: 2 * num_modes]
        pos = lam[lam.imag > 0]
        rest = lam[~(lam.imag > 0)]
        lam = np.concatenate([pos[np.argsort(pos.imag, kind="stable")], rest])[:num_modes]
        return {"wn": np.abs(lam), "wd": lam.imag, "damping_ratio": -lam.real / np.abs(lam),
                "evalues": lam}

    # --- modal truncation -----------------------------------------------------------------
    def modes(self, r: int) -> tuple[np.ndarray, np.ndarray]:
        """Lowest r undamped non-rotating modes: (omega [rad/s], Phi) with Phi^T M Phi = I."""
        r = int(r)
        if not 1 <= r <= self.ndof:
            raise GeorotorError("modes", f"must be in 1..{self.ndof} (the model's dof count), "
                                f"got {r}")
        w2, Phi = sla.eigh(self.K_sym, self.M, subset_by_index=[0, r - 1])
        return np.sqrt(np.clip(w2, 0.0, None)), Phi

    def reduce(self, r: int, Omega: float, Phi: np.ndarray | None = None
               ) -> tuple[Rotor, np.ndarray]:
        """(reduced Rotor, Phi): q = Phi eta, M_r = I, K_r = Phi^T K Phi, C_r = Phi^T C Phi,
        G_r = Phi^T G Phi (K's and C's non-symmetric parts kept); forces enter as Phi^T F.
        ``Phi``: the basis (M-orthonormal, ndof x r), default this model's lowest r modes."""
        if Phi is None:
            _, Phi = self.modes(r)
        K = Phi.T @ self.K @ Phi
        C = Phi.T @ self.C @ Phi
        G = Phi.T @ self.G @ Phi
        G = 0.5 * (G - G.T)  # skew to the last bit (Phi^T G Phi is skew up to rounding)
        return rotor(np.eye(r), K, C, G, check_finite("Omega", Omega)), Phi

    # --- bearings ------------------------------------------------------------------------
    def bearing_elements(self) -> list[int]:
        """Indices of the BearingElements (not seals) in node order; all elements when the file
        gives no types."""
        idx = range(len(self.bearing_nodes))
        if self.bearing_types:
            idx = [i for i in idx if self.bearing_types[i] in BEARING_TYPES]
        return sorted(idx, key=lambda i: (int(self.bearing_nodes[i]), i))


# The element types that are bearings (a port at "--ports bearings"), not seals: ROSS's
# BearingElement and its active magnetic bearing, MagneticBearingElement (a BearingElement
# subclass whose coefficients are the actuator's linearization with its controller's response:
# at a port, MagneticBearing.fmu and AMBController.fmu supply the force instead).
BEARING_TYPES = ("BearingElement", "MagneticBearingElement")


# --- loading and validation ------------------------------------------------------------------
def bundled_path(name: str, data_dir: Path | None = None) -> Path | None:
    """The file of a bundled model (in ``data_dir``, default this package's fe_models), or
    None."""
    if name not in BUNDLED + PORTED_MODELS:
        return None
    if data_dir is not None:
        p = Path(data_dir) / f"{name}.npz"
        return p if p.is_file() else None
    t = resources.files(__package__).joinpath("fe_models").joinpath(f"{name}.npz")
    return Path(str(t)) if t.is_file() else None


def resolve(model: str | Path, data_dir: Path | None = None) -> tuple[str, Path]:
    """(name, path) of a bundled model name or a path to an ``.npz``. ``data_dir``: where the
    bundled models are (an FMU instance's own copy; default: this package's)."""
    text = str(model).strip()
    if not text:
        raise GeorotorError("model", f"must be a bundled model name ({', '.join(BUNDLED)}) or "
                            "a path to an .npz file; got an empty string")
    if "/" not in text and "\\" not in text and not text.endswith(".npz"):
        p = bundled_path(text, data_dir)
        if p is not None:
            return text, p
        raise GeorotorError("model", f"no bundled model {shown(text)}; bundled: "
                            f"{', '.join(BUNDLED)}; or give a path to an .npz file")
    try:
        p = Path(text).expanduser()
        found = p.is_file()
    except (OSError, ValueError, RuntimeError):  # a name too long, a NUL byte, no home
        found = False
    if not found:
        raise GeorotorError("model", f"file {shown(text)} not found (give a bundled model "
                            f"name: {', '.join(BUNDLED)}, or a path to an existing .npz)")
    return p.stem, p


def _entry(data: _Archive, key: str) -> np.ndarray:
    """The array of ``key``, read from the member its header came from. (An object array
    never gets here: its header is refused, :func:`_header`.)"""
    try:
        return np.asarray(data[key])
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as e:
        # a member shorter than its header declares, a bad CRC, corrupt deflated data
        raise GeorotorError(f"model[{key!r}]", f"unreadable array: {shown(str(e))}") from None


def _matrix(name: str, a: np.ndarray, n: int | None) -> np.ndarray:
    key = f"model[{name!r}]"
    if a.dtype != np.float64:
        raise GeorotorError(key, f"must be a float64 matrix, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise GeorotorError(key, f"must be a square matrix, got shape {a.shape}")
    if n is not None and a.shape != (n, n):
        raise GeorotorError(key, f"must have the shape of M, ({n}, {n}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise GeorotorError(key, "must contain only finite numbers")
    return np.ascontiguousarray(a)


def _scalar(data, key: str, files, default=None):
    if key not in files:
        return default
    a = _entry(data, key)
    if a.ndim != 0:
        raise GeorotorError(f"model[{key!r}]", f"must be a scalar, got shape {a.shape}")
    return a.item()


# --- the memory a model needs, from the .npy headers, before anything is read --------------
# The memory budget parameter [bytes]: 0 for the default (georotor.core.cache.memory_budget).
MEMORY_BUDGET = Range(0.0)
# Keys a model file may hold that load() reads (others are never read, but they are counted:
# memory_need).
KNOWN = REQUIRED + ("speed", "provenance", "speed_dependent", "bearing_tags", "bearing_types",
                    "Ksdt", "coef_speed_grid", "bearing_K_grid", "bearing_C_grid", "probe_node",
                    "unbalance_node", "Ip") + BEARING_KEYS
# A model file is read only as far as these bounds, which are checked before what they bound
# is read (a file's own numbers are never believed first):
# - The longest .npy header [bytes]: numpy's own bound for an untrusted file (np.load's
#   max_header_size, with allow_pickle=False), so np.load could not read a longer one either.
#   The format lets a v1 header declare up to 65535 bytes and a v2 one 4 GiB, read whole
#   before numpy's bound is applied; here the length field is checked first. A plain array's
#   header (dtype, order, shape) is one short line.
HEADER_MAX = 10_000
# - The members: a model file holds the keys of KNOWN and what its writer adds (the bundled
#   files: K_shaft, C_shaft, omega_max); every member's header is read, so their number
#   bounds the time of the check.
MEMBERS_MAX = 1000
# - The zip's central directory [bytes], which zipfile reads whole and turns into one object
#   per record when it opens the archive: a record is 46 bytes, the member's name, its extra
#   field (zip64's: 28 bytes) and comment; a model file's names are short keys, so 256 bytes a
#   record is ample for MEMBERS_MAX members.
CENTRAL_MAX = 256 * MEMBERS_MAX
# The compressions np.savez (stored) and np.savez_compressed (deflated) write. zipfile's
# deflate reader decompresses no more than the bytes asked for; its bzip2 and LZMA readers
# decompress all that a read's compressed bytes give, so even a header's read is unbounded.
COMPRESSIONS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflated"}
# The largest array numpy can hold, per dimension and in bytes (np.intp's maximum): a header
# declaring more can never be read, and its size would overflow the float estimate.
ARRAY_MAX = sys.maxsize


# The working memory of a run-up (FERotor's drive = true, georotor.rotor.runup.RunupModel), in
# ndof x ndof float64 matrices: the core's rotor at the start speed (M, K, C, G, M^-1, D and
# the 2 ndof state matrix: 10), its balanced rate bound (16, transient), the model at the
# start speed (2), the bounds of every speed's matrices (6, transient) and the first plan's
# eigen-decomposition of the midpoint pencil (about 20, transient; 2 kept). Above what
# tracemalloc measures over load, build and a first step (benchmarks/fe_memory.py prints both;
# tests/test_reliability.py checks it).
RUNUP_WORK = 50.0
# ... and with a higher-order run-up method (georotor.rotor.runup_methods, runup-4): besides
# the same rotor and bounds, its first plan's two factors keep Yr (2 ndof x (2 ndof + a few),
# plus ndof with speed-dependent coefficients) and Tr (2 ndof x 2 ndof): up to 10 each, 20
# kept; each factor's complex pencil is made through S0, B, S0^-1 B, its eigenvectors, T and
# T^-1 S0^-1 (complex: 2 doubles an entry, about 12 matrices: 24, transient); a step at
# another acceleration adds each pencil's P = Y Ksdt T (2 kept, 4 transient: after the pencil's
# own transients). 80 is above what tracemalloc measures over load, build, a first step and a
# second at another acceleration (tests/test_runup_high.py).
RUNUP_HIGH_WORK = 80.0
# ... and for each factor kept beyond runup-4's two (a composed row, runup-6: its stages of two
# lengths keep four), its Yr and Tr: 10 more (tests/test_runup_six.py checks the sum).
RUNUP_FACTOR_WORK = 10.0


def work_matrices(method: str = "midpoint", ndof: int = 0, drive: bool = False) -> float:
    """The working memory of an FE model with ``method``, in ndof x ndof float64 matrices,
    besides the file's own arrays: load, the core's rotor (M^-1, D, A), omega_max, the stepper
    and the first step's map (the step-map cache is bounded apart: model.STEP_MAP_SHARE).

    An implicit Runge-Kutta step solves for its s stages at once: a system of (2 s ndof)^2,
    its right-hand sides and solution of 2 s ndof x 2 s (ndof + 1), so its work grows as
    s^2; the splittings (s = 1 here) hold a few exponentials and products of the 2 ndof
    state. 20 s^2 + 30 is above what tracemalloc measures over load, build and a first step
    for every method (benchmarks/fe_memory.py prints both; tests/test_reliability.py checks
    the estimate against the measurement). Midpoint on a model too large for a dense
    composed map (more than sparse.DENSE_MAX_STATES states) keeps only the dense M^-1, D and
    A and a sparse LU: 30 is above its measurement too. The exact flow's one exponential of
    the 2 ndof + m extended state holds its argument, the balanced copy, five powers (the
    Pade terms of scipy's expm), the factors and the result, about 12 matrices of 4 ndof^2,
    next to the rotor's (A: 4 ndof^2, M^-1, D): 60, above its measurement too. ``drive``: a
    run-up (RUNUP_WORK; RUNUP_HIGH_WORK with a higher-order run-up method). ``auto``: the
    method it resolves to with a prescribed shaft (georotor.rotor.fe.resolve_method; with the
    torque shaft it is midpoint, whose need is below exact's)."""
    from ..core.methods import METHODS
    from .fe import resolve_method
    from .sparse import DENSE_MAX_STATES

    method = resolve_method(method, drive, ndof=ndof)
    if drive:
        from .runup_methods import RUNUP_METHODS

        m = RUNUP_METHODS.get(method)
        if m is None or m.approximant is None:
            return RUNUP_WORK
        kept = len(m.factors) * len(set(m.composition))
        return RUNUP_HIGH_WORK + RUNUP_FACTOR_WORK * (kept - 2)
    if method == "midpoint" and 2 * ndof > DENSE_MAX_STATES:
        return 30.0
    m = METHODS.get(method)
    if m is not None and m.exact is not None:
        return 60.0
    s = len(m.butcher.b) if m is not None and m.butcher is not None else 1
    return 20.0 * s * s + 30.0


@dataclass(frozen=True)
class _Member:
    """One member of the archive: its zip entry and what its .npy header declares."""

    info: zipfile.ZipInfo
    shape: tuple[int, ...]
    dtype: np.dtype

    @property
    def nbytes(self) -> int:
        return math.prod(self.shape) * self.dtype.itemsize


class _Archive:
    """An .npz opened once, each key resolved once to its one member and that member's header
    checked (:func:`_header`): the estimate counts these members and load reads its arrays
    from the same ones, so no other member (a duplicate, a name with or without .npy) can be
    read in their place. A mapping of key to array, as np.load's NpzFile (``files``,
    ``data[key]``)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        _check_central_directory(path)
        try:
            self.zf = zipfile.ZipFile(path)
        except (OSError, EOFError, ValueError, zipfile.BadZipFile, NotImplementedError,
                RuntimeError) as e:  # (ValueError: a name that is not UTF-8 as flagged)
            if _is_npy(path):
                raise GeorotorError("model", f"{shown(str(path))} is a single .npy array, not "
                                    f"an .npz archive with the keys {', '.join(REQUIRED)}"
                                    ) from None
            raise GeorotorError("model", f"{shown(str(path))} is not a readable .npz archive: "
                                f"{shown(str(e))}") from None
        try:
            self.members = _members(self.zf)
        except BaseException:
            self.zf.close()
            raise
        self.files = set(self.members)

    def __getitem__(self, key: str) -> np.ndarray:
        with self.zf.open(self.members[key].info) as f:
            return npformat.read_array(f, allow_pickle=False, max_header_size=HEADER_MAX)

    def __contains__(self, key: str) -> bool:
        return key in self.members

    def close(self) -> None:
        self.zf.close()

    def __enter__(self) -> _Archive:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _check_central_directory(path: Path) -> None:
    """GeorotorError if the central directory, which zipfile.ZipFile reads whole, is beyond
    CENTRAL_MAX; read with zipfile's own reader of the end record, so that the size checked is
    the one it reads. (Anything else wrong is left to zipfile.ZipFile to report.)"""
    end_record = getattr(zipfile, "_EndRecData", None)
    if end_record is None:  # a Python without it: the member count still bounds the rest
        return
    try:
        with open(path, "rb") as f:
            end = end_record(f)
    except (OSError, EOFError, ValueError, struct.error, zipfile.BadZipFile):
        return
    size = end[getattr(zipfile, "_ECD_SIZE", 5)] if end else 0
    if size > CENTRAL_MAX:
        raise GeorotorError("model", f"{shown(str(path))}: its zip central directory declares "
                            f"{size} bytes; at most {CENTRAL_MAX} are read (the records of at "
                            f"most {MEMBERS_MAX} members with short names)")


def _members(zf: zipfile.ZipFile) -> dict[str, _Member]:
    """Every member by its key (the name without .npy), each header checked; GeorotorError
    for more than MEMBERS_MAX members or for two members of one key."""
    infos = zf.infolist()
    if len(infos) > MEMBERS_MAX:
        raise GeorotorError("model", f"the archive has {len(infos)} members; at most "
                            f"{MEMBERS_MAX} are read (a model file holds its few keys)")
    by_key: dict[str, list[zipfile.ZipInfo]] = {}
    for info in infos:
        by_key.setdefault(info.filename.removesuffix(".npy"), []).append(info)
    for key, same in by_key.items():
        if len(same) > 1:
            names = ", ".join(shown(i.filename) for i in same[:3])
            raise GeorotorError(f"model[{shown(key)}]", f"the archive has {len(same)} members "
                                f"for this key ({names}{', ...' if len(same) > 3 else ''}): "
                                "ambiguous, refused (np.savez writes each key once, as "
                                "KEY.npy)")
    return {key: _header(zf, info, key) for key, (info,) in by_key.items()}


def _header(zf: zipfile.ZipFile, info: zipfile.ZipInfo, key: str) -> _Member:
    """The member with the shape and dtype its .npy header declares, reading at most
    HEADER_MAX bytes of it; GeorotorError naming the key for anything numpy could not read,
    an object array, or a shape no array can have."""
    where = f"model[{shown(key)}]"
    if info.compress_type not in COMPRESSIONS:
        raise GeorotorError(where, f"compression method {info.compress_type} refused: a model "
                            f"file's members are {' or '.join(COMPRESSIONS.values())} (as "
                            "np.savez and np.savez_compressed write them)")
    if info.flag_bits & 0x1:
        raise GeorotorError(where, "an encrypted member (a model file is plain data)")
    npy = "a model file's members are .npy arrays, as np.savez writes them"
    try:
        with zf.open(info) as f:
            magic = f.read(len(npformat.MAGIC_PREFIX) + 2)
            if len(magic) < len(npformat.MAGIC_PREFIX) + 2 \
                    or not magic.startswith(npformat.MAGIC_PREFIX):
                raise GeorotorError(where, f"not a .npy array ({npy})")
            version = (magic[-2], magic[-1])
            if version not in ((1, 0), (2, 0)):
                raise GeorotorError(where, f"not a .npy array: format version {version[0]}."
                                    f"{version[1]} (1.0 and 2.0 are read; 3.0 is only for "
                                    "structured dtypes, never a model's)")
            fmt = "<H" if version == (1, 0) else "<I"  # the header length, as numpy reads it
            size_field = f.read(struct.calcsize(fmt))
            # (a field cut short: numpy's parser below reports it)
            short = len(size_field) < struct.calcsize(fmt)
            length = 0 if short else struct.unpack(fmt, size_field)[0]
            if length > HEADER_MAX:
                raise GeorotorError(where, f"a .npy header of {length} bytes; at most "
                                    f"{HEADER_MAX} are read (numpy's own bound for an "
                                    "untrusted file; a plain array's header is one short line)")
            text = f.read(length)
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error, RuntimeError) as e:
        raise GeorotorError(where, f"unreadable member: {shown(str(e))}") from None
    read = npformat.read_array_header_1_0 if version == (1, 0) else \
        npformat.read_array_header_2_0
    try:
        shape, _, dtype = read(io.BytesIO(size_field + text), max_header_size=HEADER_MAX)
    except Exception as e:
        # numpy's parser of the header text (ast.literal_eval, and tokenize for a header it
        # takes for Python 2's) raises what the text provokes: ValueError, SyntaxError,
        # tokenize.TokenError, RecursionError (a deeply nested expression), by Python version.
        # The text is at most HEADER_MAX bytes; whatever fails to parse is not a .npy array.
        raise GeorotorError(where, f"not a .npy array: {shown(str(e))}") from None
    if dtype.hasobject:
        raise GeorotorError(where, "refused: an object array (a model file is data and is "
                            "never unpickled)")
    dims = tuple(int(d) for d in shape)
    if any(d < 0 for d in dims):
        raise GeorotorError(where, f"shape {shown(dims)}: a negative dimension (an array's "
                            "are >= 0)")
    # numpy multiplies every dimension, a 0 among them or not, before it allocates
    if math.prod(max(d, 1) for d in dims) * max(dtype.itemsize, 1) > ARRAY_MAX:
        raise GeorotorError(where, f"shape {shown(dims)} of {dtype}: more than numpy can hold "
                            f"(every dimension and the size in bytes must be at most "
                            f"{ARRAY_MAX})")
    return _Member(info, dims, dtype)


def _is_npy(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(npformat.MAGIC_PREFIX)) == npformat.MAGIC_PREFIX
    except OSError:
        return False


def _need(data: _Archive, method: str, drive: bool) -> tuple[float, int]:
    """(bytes, ndof) of :func:`memory_need`, from the archive's checked headers: every member
    counts, read by load or not (none can offset another: no size is negative)."""
    if "M" not in data:
        raise GeorotorError("model", f"{shown(str(data.path))} lacks the key(s) M; required: "
                            f"{', '.join(REQUIRED)}")
    shape = data.members["M"].shape
    if len(shape) != 2 or shape[0] != shape[1]:
        raise GeorotorError("model['M']", f"must be a square matrix, got shape {shown(shape)}")
    n = shape[0]
    if n < 1:
        raise GeorotorError("model['M']", "must have at least one dof (a node of "
                            f"dofs_per_node = 4 or 6 dofs), got shape {shape}")
    arrays = sum(m.nbytes for m in data.members.values())
    return float(arrays) + work_matrices(method, n, drive) * 8.0 * n * n, n


def memory_need(model: str | Path, data_dir: Path | None = None,
                method: str = "midpoint", drive: bool = False) -> tuple[float, int]:
    """(bytes, ndof): the memory a model file needs with ``method`` (every member's array as
    declared in its header plus work_matrices ndof^2 doubles), read from the headers alone."""
    _, path = resolve(model, data_dir)
    with _Archive(path) as data:
        return _need(data, method, drive)


def _within_budget(need: float, n: int, method: str, budget: float, drive: bool) -> float:
    limit = budget_bytes(budget)
    if need > limit:
        how = ("the parameter memory_budget" if budget > 0 else
               f"{MEMORY_FRACTION:g} of the available memory, /proc/meminfo MemAvailable; "
               "raise it with the parameter memory_budget")
        work = work_matrices(method, n, drive)
        what = "a run-up" if drive else repr(method)
        raise GeorotorError("model", f"a model of {n} dofs with {what} needs about "
                            f"{need / 1e6:.4g} MB (its arrays and about {work:g} ndof x ndof "
                            "working matrices), more than the memory budget "
                            f"{limit / 1e6:.4g} MB ({how})")
    return need


def check_memory(model: str | Path, data_dir: Path | None = None, method: str = "midpoint",
                 budget: float = 0.0, drive: bool = False) -> float:
    """The need of :func:`memory_need`, or GeorotorError if it exceeds the memory budget
    (``budget`` bytes if > 0, else georotor.core.cache.memory_budget())."""
    need, n = memory_need(model, data_dir, method, drive)
    return _within_budget(need, n, method, budget, drive)


def load(model: str | Path, data_dir: Path | None = None, method: str = "midpoint",
         memory_budget: float = 0.0, drive: bool = False) -> FEModel:
    """Load and validate a model: a bundled name or a path to an ``.npz``. Raises
    GeorotorError naming the key. Its memory need with ``method`` (or a run-up: ``drive``)
    is checked against the budget (:func:`check_memory`) before any array is read."""
    name, path = resolve(model, data_dir)
    with _Archive(path) as data:
        _within_budget(*_need(data, method, drive), method, memory_budget, drive)
        files = data.files
        missing = [k for k in REQUIRED if k not in files]
        if missing:
            raise GeorotorError("model", f"{shown(str(path))} lacks the key(s) "
                                f"{', '.join(missing)}; required: {', '.join(REQUIRED)}")
        M = _matrix("M", _entry(data, "M"), None)
        n = M.shape[0]
        K, C, G = (_matrix(k, _entry(data, k), n) for k in ("K", "C", "G"))
        scale = float(np.abs(M).max())
        if scale == 0.0:
            raise GeorotorError("model['M']", "is all zero: must be positive definite")
        if np.abs(M - M.T).max() > SYM_TOL * scale:
            raise GeorotorError("model['M']", "must be symmetric (max |M - M^T| <= "
                                f"{SYM_TOL:g} max |M|)")
        try:
            np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            raise GeorotorError("model['M']", "must be positive definite") from None
        gscale = float(np.abs(G).max())
        if np.abs(G + G.T).max() > SYM_TOL * max(gscale, 1e-300):
            raise GeorotorError("model['G']", "must be skew-symmetric (max |G + G^T| <= "
                                f"{SYM_TOL:g} max |G|)")
        dpn = _scalar(data, "dofs_per_node", files)
        if isinstance(dpn, bool) or not isinstance(dpn, (int, np.integer)) or dpn not in (4, 6):
            raise GeorotorError("model['dofs_per_node']", f"must be the integer 4 ([x, y, alpha, "
                                f"beta]) or 6 (ROSS's [x, y, z, alpha, beta, theta]), got {dpn!r}")
        dpn = int(dpn)
        if n % dpn:
            raise GeorotorError("model['dofs_per_node']", f"ndof = {n} is not a multiple of "
                                f"dofs_per_node = {dpn}")
        pos = _entry(data, "node_positions")
        if pos.dtype.kind not in "fi" or pos.ndim != 1 or len(pos) != n // dpn:
            raise GeorotorError("model['node_positions']", f"must be {n // dpn} numbers (one per "
                                f"node: ndof {n} / {dpn} dofs per node), got shape {pos.shape}")
        pos = pos.astype(float)
        if not np.all(np.isfinite(pos)):
            raise GeorotorError("model['node_positions']", "must be finite")
        speed = _scalar(data, "speed", files, math.nan)
        if "speed" in files and (isinstance(speed, bool)
                                 or not isinstance(speed, (int, float))
                                 or not math.isfinite(float(speed))):
            raise GeorotorError("model['speed']", f"must be a finite number [rad/s], got {speed!r}")
        prov = _scalar(data, "provenance", files, "")
        dep = bool(_scalar(data, "speed_dependent", files, False))
        bearings = _bearings(data, files, n // dpn)
        Ksdt = _matrix("Ksdt", _entry(data, "Ksdt"), n) if "Ksdt" in files else None
        grid = _speed_grid(data, files, len(bearings[0]))
        defaults = {}
        for key in ("probe_node", "unbalance_node"):
            node = _scalar(data, key, files)
            if node is not None:
                if isinstance(node, bool) or not isinstance(node, (int, np.integer)) \
                        or not 0 <= node < n // dpn:
                    raise GeorotorError(f"model[{key!r}]", f"must be a node number in "
                                        f"0..{n // dpn - 1}, got {node!r}")
                defaults[key] = int(node)
        Ip = _scalar(data, "Ip", files, math.nan)
        if "Ip" in files and (isinstance(Ip, bool) or not isinstance(Ip, (int, float))
                              or not (math.isfinite(Ip) and Ip > 0)):
            raise GeorotorError("model['Ip']", "must be a finite number > 0 (the polar moment "
                                f"of the rotating assembly, kg.m2), got {Ip!r}")
    return FEModel(name, M, K, C, G, dpn, pos, float(speed), dep, str(prov), *bearings, Ksdt,
                   *grid, defaults, float(Ip))


def _speed_grid(data, files, nb: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    keys = ("coef_speed_grid", "bearing_K_grid", "bearing_C_grid")
    present = [k for k in keys if k in files]
    if not present:
        return np.zeros(0), np.zeros((0, 0, 2, 2)), np.zeros((0, 0, 2, 2))
    if len(present) != len(keys):
        raise GeorotorError("model", f"a speed grid needs all of {', '.join(keys)}; found only "
                            f"{', '.join(present)}")
    g = _entry(data, "coef_speed_grid")
    if g.dtype != np.float64 or g.ndim != 1 or len(g) < 2 or not np.all(np.isfinite(g)) \
            or not np.all(np.diff(g) > 0):
        raise GeorotorError("model['coef_speed_grid']", "must be at least 2 finite, strictly "
                            f"increasing speeds [rad/s], got {g.dtype} {g.shape}")
    out = []
    for key in keys[1:]:
        a = _entry(data, key)
        if a.dtype != np.float64 or a.shape != (nb, len(g), 2, 2) or not np.all(np.isfinite(a)):
            raise GeorotorError(f"model[{key!r}]", f"must be finite float64 of shape "
                                f"({nb}, {len(g)}, 2, 2) (per bearing and grid speed), got "
                                f"{a.dtype} {a.shape}")
        out.append(a.copy())
    return g.copy(), out[0], out[1]


def _bearings(data, files, n_nodes: int):
    present = [k for k in BEARING_KEYS if k in files]
    if not present:
        return np.zeros(0, int), (), (), np.zeros((0, 2, 2)), np.zeros((0, 2, 2))
    if len(present) != len(BEARING_KEYS):
        raise GeorotorError("model", f"bearing data needs all of {', '.join(BEARING_KEYS)}; "
                            f"found only {', '.join(present)}")
    nodes = _entry(data, "bearing_nodes")
    if nodes.dtype.kind != "i" or nodes.ndim != 1:
        raise GeorotorError("model['bearing_nodes']", "must be a 1-d integer array")
    nb = len(nodes)
    if np.any((nodes < 0) | (nodes >= n_nodes)):
        raise GeorotorError("model['bearing_nodes']", f"nodes must be in 0..{n_nodes - 1}")
    out = []
    for key in ("bearing_K", "bearing_C"):
        a = _entry(data, key)
        if a.dtype != np.float64 or a.shape != (nb, 2, 2) or not np.all(np.isfinite(a)):
            raise GeorotorError(f"model[{key!r}]", f"must be finite float64 of shape ({nb}, 2, 2)"
                                f" (one 2x2 [[xx, xy], [yx, yy]] per bearing), got {a.dtype} "
                                f"{a.shape}")
        out.append(a.copy())
    labels = []
    for key in ("bearing_tags", "bearing_types"):
        if key not in files:
            labels.append(())
            continue
        a = _entry(data, key)
        if a.dtype.kind != "U" or a.shape != (nb,):
            raise GeorotorError(f"model[{key!r}]", f"must be {nb} strings, got {a.dtype} {a.shape}")
        labels.append(tuple(str(s) for s in a))
    return nodes.astype(int), labels[0], labels[1], out[0], out[1]
