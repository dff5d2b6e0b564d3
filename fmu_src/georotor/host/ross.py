"""Any ROSS rotor into georotor: its matrices as a model file (.npz) that FERotor.fmu, the
Campbell and unbalance tools and a user's own code load (:mod:`georotor.rotor.fedata`).

ROSS (``ross-rotordynamics``, the extra ``ross``) is optional: nothing here imports it; a
rotor object is read through its own methods (``M``, ``K``, ``C``, ``G``, ``Ksdt``,
``bearing_elements``, ...). Host side only: never in an FMU.

What is written (the .npz format: models/fe/README.md):

* ``M, K, C, G, Ksdt``: ndof x ndof, K and C at ``speed``; ``dofs_per_node`` 4 (x, y, alpha,
  beta: ROSS's 6-DOF rotors are reduced by deleting the axial and torsional z and theta,
  which must be uncoupled from the lateral dofs, as ``ross.utils.convert_6dof_to_4dof``);
  ``node_positions``; ``speed``, ``speed_dependent``, ``provenance``;
* every bearing and seal element: ``bearing_nodes``, ``bearing_tags``, ``bearing_types``,
  ``bearing_K``, ``bearing_C`` (their lateral 2 x 2 at ``speed``), ``K_shaft``, ``C_shaft``
  (K and C without them), so that K(W) = K_shaft + sum_b P_b^T k_b(W) P_b;
* when any coefficient depends on speed: the speed grid ``coef_speed_grid`` and every
  element's coefficients there, ``bearing_K_grid``, ``bearing_C_grid``: K(W) and C(W) on the
  grid (linear in between, held outside: what georotor uses);
* ``probe_node`` and ``unbalance_node``: the model's own default nodes;
* ``omega_max``;
* ``Ip`` [kg m2]: the polar moment of inertia of the rotating assembly about the shaft axis
  (the inertia a torque on the shaft accelerates: FERotor.fmu's default J). It is ROSS's own
  ``rotor.Ip``, not recomputed here: ROSS 2.3.0's ``Rotor.__init__`` sets it to the sum of
  every shaft element's ``Im`` and every disk element's ``Ip``. A shaft element's ``Im`` is
  the polar moment of its tube with radii linear along it, ``pi rho L / 10 [(ro_l^4 + ro_l^3
  ro_r + ro_l^2 ro_r^2 + ro_l ro_r^3 + ro_r^4) - (the same of the inner radii)]`` (the exact
  integral of ``rho pi/2 (ro^4 - ri^4)``); bearings, seals and point masses add nothing. It is
  the sum of the torsional (theta-theta) block of ROSS's 6-DOF ``rotor.M()`` (the rigid
  spin's inertia) and ``R_alpha^T G R_beta`` of the lateral G for the two rigid tilts (every
  element's rigid rotation field is 1, so each adds its own ``Im`` or ``Ip``); both are
  checked in tests/test_ross.py. A rotor whose ``Ip`` is absent, not finite or not positive is
  refused: J would be a wrong default for a torque-driven shaft.

Not supported (refused with a message): bearings linked to a support node (``n_link``),
mass coefficients that depend on speed (M(W)) and a rotor without a finite positive ``Ip``.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import math
import platform
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy
import scipy.linalg as sla

from ..errors import GeorotorError

LATERAL = (0, 1, 3, 4)  # x, y, alpha, beta in ROSS's 6-DOF node ordering
AXIAL_TORSIONAL = (2, 5)  # z, theta
# The speed grid of a speed-dependent rotor when none is given: this many speeds between the
# largest lowest and the smallest highest speed of the elements' tables (inside every table,
# where ROSS interpolates and does not extrapolate). The bundled compressor was exported so.
GRID_POINTS = 15


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """ROSS talks: its import and its runs print and warn (REFPROP, "Running direct method");
    silenced around them, down to the file descriptor: CoolProp's C++ (imported by ROSS's
    ccp) writes its REFPROP banner to the C library's stdout, which Python's redirection does
    not see and which a pipe buffers until the process exits, so that buffer is flushed into
    /dev/null before stdout's descriptor is given back."""
    sys.stdout.flush()
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), \
            contextlib.redirect_stderr(io.StringIO()), _fd_to_devnull(1):
        warnings.simplefilter("ignore")
        yield


@contextlib.contextmanager
def _fd_to_devnull(fd: int) -> Iterator[None]:
    """File descriptor ``fd`` on /dev/null inside the block, the C library's buffers flushed
    before and after (what C and C++ code in this process writes there is dropped)."""
    import ctypes
    import os

    libc = ctypes.CDLL(None)
    libc.fflush(None)  # what C code wrote before belongs to the real stdout
    saved = os.dup(fd)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, fd)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, fd)
        os.close(saved)
        os.close(null)


def lateral_dofs(ndof6: int) -> np.ndarray:
    return np.array([i for i in range(ndof6) if i % 6 in LATERAL])


def to4(a: np.ndarray) -> np.ndarray:
    """The lateral block of a 6-DOF-per-node matrix (z and theta deleted)."""
    idx = lateral_dofs(a.shape[0])
    return np.ascontiguousarray(a[np.ix_(idx, idx)], dtype=np.float64)


def omega_max(K: np.ndarray, M: np.ndarray) -> float:
    w2 = sla.eigh((K + K.T) / 2, M, eigvals_only=True)
    return float(np.sqrt(max(w2.max(), 0.0)))


def _f64(a: Any) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def table_span(rotor: Any) -> tuple[float, float] | None:
    """(lo, hi): the speeds inside every speed-dependent element's table, or None when no
    coefficient depends on speed."""
    tables = [b.frequency for b in rotor.bearing_elements if b.frequency is not None]
    if not tables:
        return None
    return float(max(min(f) for f in tables)), float(min(max(f) for f in tables))


def default_grid(rotor: Any) -> np.ndarray | None:
    span = table_span(rotor)
    return None if span is None else np.linspace(span[0], span[1], GRID_POINTS)


def default_nodes(rotor: Any) -> dict[str, int]:
    """probe_node: the node nearest midway between the first two bearings (node order; the
    middle node with fewer); unbalance_node: the node of the heaviest disk (the probe's node
    without disks)."""
    brg = sorted(int(b.n) for b in rotor.bearing_elements if type(b).__name__ == "BearingElement")
    if not brg:
        brg = sorted(int(b.n) for b in rotor.bearing_elements)
    n_nodes = len(rotor.nodes_pos)
    probe = int(round(0.5 * (brg[0] + brg[1]))) if len(brg) >= 2 else n_nodes // 2
    disks = list(rotor.disk_elements)
    unb = int(max(disks, key=lambda d: float(d.m)).n) if disks else probe
    return {"probe_node": probe, "unbalance_node": unb}


def polar_moment(rotor: Any) -> float:
    """ROSS's ``rotor.Ip`` [kg m2], the polar moment of inertia of the shaft elements and disks
    about the shaft axis (module doc), as a float; refused unless finite and positive."""
    value = getattr(rotor, "Ip", None)
    try:
        Ip = float(value)
    except (TypeError, ValueError):
        raise GeorotorError("rotor", f"its polar moment of inertia rotor.Ip [kg m2] must be a "
                            f"number, got {value!r}") from None
    if not (math.isfinite(Ip) and Ip > 0.0):
        raise GeorotorError("rotor", f"its polar moment of inertia rotor.Ip [kg m2] must be "
                            f"finite and positive, got {Ip!r}")
    return Ip


def export_arrays(rotor: Any, speeds: Sequence[float] | np.ndarray | None = None,
                  speed: float | None = None, probe_node: int | None = None,
                  unbalance_node: int | None = None, source: str = "a ross.Rotor"
                  ) -> tuple[dict[str, np.ndarray], list[str]]:
    """(arrays of the .npz, notes): a ROSS rotor's matrices (module doc). ``speeds``: the
    coefficient grid of a speed-dependent rotor (default: GRID_POINTS inside every table);
    ``speed``: where K and C are evaluated (default: the grid's middle speed, 0 for a
    constant-coefficient rotor); nodes default to :func:`default_nodes`; ``source``: how the
    rotor was made, for the provenance."""
    pkg = sys.modules.get(type(rotor).__module__.split(".")[0])  # ross: its version recorded
    version = getattr(pkg, "__version__", "unknown")
    notes: list[str] = []
    dpn = int(getattr(rotor, "number_dof", 6))
    if dpn not in (4, 6):
        raise GeorotorError("rotor", f"a rotor of {dpn} dofs per node (4 or 6 are read)")
    brgs = list(rotor.bearing_elements)
    linked = [str(b.tag) for b in brgs if getattr(b, "n_link", None) is not None]
    if linked:
        raise GeorotorError("rotor", f"bearings linked to a support node (n_link) are not "
                            f"supported by the .npz format: {', '.join(linked[:5])}")
    Ip = polar_moment(rotor)
    nodes_pos = _f64(rotor.nodes_pos)
    n_nodes = len(nodes_pos)
    M_ = _f64(rotor.M())
    if M_.shape[0] != dpn * n_nodes:
        raise GeorotorError("rotor", f"{M_.shape[0]} dofs for {n_nodes} nodes of {dpn} dofs: "
                            "extra (support, point-mass) dofs are not supported")
    dep = any(b.frequency is not None for b in brgs)
    grid = None
    if dep:
        grid = default_grid(rotor) if speeds is None else np.array(speeds, dtype=float)
        if grid.ndim != 1 or len(grid) < 2 or not np.all(np.isfinite(grid)) \
                or not np.all(np.diff(grid) > 0):
            raise GeorotorError("speeds", "must be at least 2 finite, increasing speeds [rad/s]")
        lo, hi = table_span(rotor)
        if grid[0] < lo - 1e-9 * hi or grid[-1] > hi * (1 + 1e-9):
            notes.append(f"the speed grid {grid[0]:.6g}..{grid[-1]:.6g} rad/s leaves the "
                         f"elements' tables (all cover {lo:.6g}..{hi:.6g} rad/s): ROSS "
                         "extrapolates its splines there")
    elif speeds is not None:
        notes.append("no coefficient depends on speed: no speed grid written (K and C hold at "
                     "every speed)")
    if speed is None:
        speed = float(grid[len(grid) // 2]) if grid is not None else 0.0
    W = float(speed)
    if not math.isfinite(W):
        raise GeorotorError("speed", f"must be finite, got {speed!r}")

    def lat(a: Any) -> np.ndarray:
        return to4(_f64(a)) if dpn == 6 else _f64(a)

    M6 = _f64(rotor.M(frequency=W))
    mats6 = [M6, _f64(rotor.K(W)), _f64(rotor.C(W)), _f64(rotor.G()), _f64(rotor.Ksdt())]
    if dpn == 6:  # the lateral block must be uncoupled from z and theta
        latd = lateral_dofs(M6.shape[0])
        ax = np.array([i for i in range(M6.shape[0]) if i % 6 in AXIAL_TORSIONAL])
        coupling = max(float(np.abs(A[np.ix_(latd, ax)]).max())
                       + float(np.abs(A[np.ix_(ax, latd)]).max()) for A in mats6)
        if coupling != 0.0:
            raise GeorotorError("rotor", f"the lateral and the axial/torsional dofs are coupled "
                                f"(largest entry {coupling:.3g}): the 4-dof reduction would "
                                "change the rotor")
    for w in ([] if grid is None else [grid[0], grid[-1]]):
        if not np.array_equal(_f64(rotor.M(frequency=float(w))), M6):
            raise GeorotorError("rotor", "M depends on speed (bearing mass coefficients): not "
                                "supported")
    M, K, C, G, Ks = (lat(A) for A in mats6)
    K_shaft, C_shaft = lat(rotor.K0), lat(rotor.C0)
    bearing_nodes = np.array([int(b.n) for b in brgs], dtype=np.int64)
    bK = np.array([_f64(b.K(W))[:2, :2] for b in brgs]).reshape(len(brgs), 2, 2)
    bC = np.array([_f64(b.C(W))[:2, :2] for b in brgs]).reshape(len(brgs), 2, 2)
    Ka, Ca = K_shaft.copy(), C_shaft.copy()
    for nd, k2, c2 in zip(bearing_nodes, bK, bC):
        d = slice(4 * nd, 4 * nd + 2)
        Ka[d, d] += k2
        Ca[d, d] += c2
    for name, A, B in (("K", Ka, K), ("C", Ca, C)):
        if np.abs(A - B).max() > 1e-9 * max(np.abs(B).max(), 1.0):
            raise GeorotorError("rotor", f"{name} is not the shaft's plus the bearings' and "
                                "seals' lateral coefficients on their nodes (an element this "
                                "format does not describe)")
    dflt = default_nodes(rotor)
    nodes = {"probe_node": dflt["probe_node"] if probe_node is None else int(probe_node),
             "unbalance_node": dflt["unbalance_node"] if unbalance_node is None
             else int(unbalance_node)}
    for key, nd in nodes.items():
        if not 0 <= nd < n_nodes:
            raise GeorotorError(key, f"must be a node in 0..{n_nodes - 1}, got {nd}")
    extra: dict[str, np.ndarray] = {}
    if grid is not None:
        extra["coef_speed_grid"] = grid
        extra["bearing_K_grid"] = np.array(
            [[_f64(b.K(float(w)))[:2, :2] for w in grid] for b in brgs])
        extra["bearing_C_grid"] = np.array(
            [[_f64(b.C(float(w)))[:2, :2] for w in grid] for b in brgs])
    provenance = (
        f"ross-rotordynamics {version} (numpy {np.__version__}, scipy "
        f"{scipy.__version__}, Python {platform.python_version()}): rotor = {source}; "
        f"M = rotor.M(frequency={W!r}), K = rotor.K({W!r}), C = rotor.C({W!r}), G = rotor.G(), "
        "Ksdt = rotor.Ksdt(); K_shaft = rotor.K0, C_shaft = rotor.C0; Ip = rotor.Ip; "
        + ("reduced from 6 to 4 DOF per node by deleting the uncoupled z and theta DOFs (as "
           "ross.utils.remove_dofs / convert_6dof_to_4dof), " if dpn == 6 else "")
        + f"order [x, y, alpha, beta], index 4*node+local; bearing/seal coefficients evaluated "
        f"at speed {W!r} rad/s"
        + (f" and on a grid of {len(grid)} speeds {grid[0]:.6g}..{grid[-1]:.6g} rad/s "
           "(speed-dependent tables)" if grid is not None else " (constant coefficients)")
        + f"; written by georotor.host.ross on {datetime.date.today().isoformat()}"
    )
    arrays = dict(
        M=M, K=K, C=C, G=G, Ksdt=Ks,
        dofs_per_node=np.array(4, dtype=np.int64),
        node_positions=nodes_pos,
        speed=np.array(W, dtype=np.float64),
        speed_dependent=np.array(dep),
        provenance=np.array(provenance),
        bearing_nodes=bearing_nodes,
        bearing_tags=np.array([str(b.tag) for b in brgs], dtype=str),
        bearing_types=np.array([type(b).__name__ for b in brgs], dtype=str),
        bearing_K=bK, bearing_C=bC, K_shaft=K_shaft, C_shaft=C_shaft,
        omega_max=np.array(omega_max(K, M), dtype=np.float64),
        Ip=np.array(Ip, dtype=np.float64),
        probe_node=np.array(nodes["probe_node"], dtype=np.int64),
        unbalance_node=np.array(nodes["unbalance_node"], dtype=np.int64),
        **extra,
    )
    return arrays, notes


def from_ross(rotor: Any, path: str | Path, speeds: Sequence[float] | np.ndarray | None = None,
              speed: float | None = None, probe_node: int | None = None,
              unbalance_node: int | None = None, source: str = "a ross.Rotor") -> list[str]:
    """Write the .npz of a ROSS ``Rotor`` to ``path`` (:func:`export_arrays`); it loads with
    :func:`georotor.rotor.fedata.load` (checked here). Returns the notes (warnings)."""
    from ..rotor.fedata import load

    path = Path(path)
    if path.suffix != ".npz":
        raise GeorotorError("path", f"must end with .npz, got {str(path)!r}")
    arrays, notes = export_arrays(rotor, speeds, speed, probe_node, unbalance_node, source)
    np.savez_compressed(path, **arrays)
    load(path)  # what a user will load: validated key by key
    return notes
