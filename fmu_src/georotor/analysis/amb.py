"""A rotor on active magnetic bearings, linearized: the steady unbalance response and the
closed loop's sensitivity function with its ISO 14839-3 zone (host side, never in an FMU).

The model is ROSS 2.3.0's frequency-domain one (MagneticBearingElement): at each AMB node the
actuator's centre linearization F = ki i - ks s (:class:`georotor.components.amb.
MagneticActuatorModel`'s ki, ks; ks < 0 in the bearing convention) and the controller
i = k_amp C (-k_sense s), so that the bearing adds ks + g C(jw), g = ki k_amp k_sense, to the
dynamic stiffness of its node's x and y (isotropic: the axes' rotation drops out):

    Z(w, W) = K_shaft - w^2 M + j w (C_shaft + W G) + sum_AMB (ks + g C(jw)) P_b^T P_b,

the rotor turning at W, excited at w (the unbalance: w = W). C is the continuous PID,
:func:`pid` (ROSS's get_analog_controller), or the digital controller's first harmonic,
:func:`pid_sampled`: the Tustin recurrence's response C(e^(jwH)) times the zero-order hold
(1 - e^(-jwH)) / (jwH) and the chain's delay of d samples e^(-jw d H) (the sampling's sidebands
at w +- 2 pi k / H left out: valid well below the Nyquist frequency pi / H, where the rotor
filters them).

Sensitivity (ISO 14839-3:2006's index: measured on each control axis with every loop closed,
a disturbance d added to the sensor signal at the controller's input, S = (y + d) / d, as
ROSS's run_amb_sensitivity injects it): on
the bearing b's axis u (unit vector r in x, y: v = (cos theta, sin theta), w = (-sin theta,
cos theta)), i = -k_amp C (k_sense s_u + d), so Z X = -ki k_amp C d r and

    S(jw) = 1 - g C(jw) r^T Z(w, W)^-1 r = 1 / (1 + L(jw)),  L = g C r^T Z_u^-1 r

(Sherman-Morrison, Z_u = Z with that axis' loop opened, the magnet's ks still in it: the
open-loop plant of that axis with the other loops closed).

The zones (:data:`ISO_ZONES`): the peak |S| over frequency below 3 (9.5 dB) zone A (newly
commissioned machines), below 4 (12 dB) B (unrestricted long-term operation), below 5 (14 dB)
C (limited operation), above D (not acceptable).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..components.amb import MagneticActuatorModel
from ..errors import GeorotorError

Controller = Callable[[np.ndarray], np.ndarray]

# The zone limits of the peak sensitivity |S| = |1 / (1 + L)| of ISO 14839-3:2006 ("Vibration
# of rotating machinery equipped with active magnetic bearings, Part 3: Evaluation of stability
# margin", iso.org/standard/42038) as issue 20 states them: 3, 4, 5, i.e. 9.5, 12, 14 dB
# (20 log10 of 3, 4, 5 is 9.54, 12.04, 13.98). The standard's table itself is not public; the
# dB and linear values agree with each other, not checked against its text (docs/ports.md).
ISO_ZONES: tuple[tuple[float, str], ...] = ((3.0, "A"), (4.0, "B"), (5.0, "C"))
ISO_ZONE_ABOVE = "D"


def iso_zone(peak: float) -> str:
    """The ISO 14839-3 zone of a peak sensitivity |S| (A < 3 <= B < 4 <= C < 5 <= D)."""
    if not np.isfinite(peak) or peak < 0:
        raise GeorotorError("peak", f"a peak sensitivity must be a finite |S| >= 0, got {peak!r}")
    for limit, zone in ISO_ZONES:
        if peak < limit:
            return zone
    return ISO_ZONE_ABOVE


def pid(pid_params: Mapping[str, float]) -> Controller:
    """C(jw) = kp + ki / (jw) + kd jw / (1 + jw / n_f): ROSS's PID with its filtered
    derivative (MagneticBearingElement.get_analog_controller)."""
    p = dict(pid_params)

    def C(w: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(w, float)
        return p["kp_pid"] + p["ki_pid"] / s + p["kd_pid"] * s / (1 + s / p["n_f"])

    return C


def pid_sampled(pid_params: Mapping[str, float], H: float, delay: int) -> Controller:
    """The digital controller's first harmonic: Tustin's C(z) at z = e^(jwH)
    (s -> (2 / H)(z - 1) / (z + 1), georotor.components.amb's recurrence), the zero-order
    hold (1 - e^(-jwH)) / (jwH) and ``delay`` samples of the master's chain, e^(-jw delay H)
    (Jacobi AMBRig: 2; Gauss-Seidel rotor, controllers, actuators: 0)."""
    if not (np.isfinite(H) and H > 0):
        raise GeorotorError("H", f"the sampling period must be > 0, got {H!r}")
    if int(delay) != delay or delay < 0:
        raise GeorotorError("delay", f"the delay must be a whole number of samples >= 0, got "
                            f"{delay!r}")
    p = dict(pid_params)

    def C(w: np.ndarray) -> np.ndarray:
        w = np.asarray(w, float)
        z = np.exp(1j * w * H)
        s = 2.0 / H * (z - 1) / (z + 1)
        c = p["kp_pid"] + p["ki_pid"] / s + p["kd_pid"] * s / (1 + s / p["n_f"])
        hold = (1 - np.exp(-1j * w * H)) / (1j * w * H)
        return c * hold * np.exp(-1j * w * delay * H)

    return C


class AMBRotor:
    """A finite-element rotor (an .npz with M, K_shaft, C_shaft, G, 4 dofs a node, its
    bearing nodes the AMBs) on identical active magnetic bearings, linearized (module
    docstring)."""

    def __init__(self, npz: str | Path, actuator: Mapping[str, float],
                 pid_params: Mapping[str, float], nodes: Sequence[int] | None = None) -> None:
        d = np.load(npz, allow_pickle=False)
        self.M, self.K, self.C, self.G = (np.asarray(d[k], float)
                                          for k in ("M", "K_shaft", "C_shaft", "G"))
        self.nodes = [int(v) for v in (d["bearing_nodes"] if nodes is None else nodes)]
        act = MagneticActuatorModel(**{k: v for k, v in actuator.items()
                                       if k != "linearization"})
        self.ks, self.ki = act.ks, act.ki
        self.pid_params = dict(pid_params)
        self.gain = act.ki * self.pid_params["k_amp"] * self.pid_params["k_sense"]
        self.theta = float(self.pid_params["sensors_axis_rotation"])

    def dynamic_stiffness(self, w: float, speed: float, Cw: complex) -> np.ndarray:
        """Z(w, W) with every bearing's ks + g C (C's value at w given)."""
        Z = (self.K - w**2 * self.M + 1j * w * (self.C + speed * self.G)).astype(complex)
        for n in self.nodes:
            for j in (0, 1):
                Z[4 * n + j, 4 * n + j] += self.ks + self.gain * Cw
        return Z

    def unbalance_response(self, speeds: Sequence[float], me: float, node: int,
                           probes: Sequence[int], controller: Controller) -> np.ndarray:
        """The steady response's complex amplitudes X (x = Re X e^(jWt)) of the probes' x
        (one row a speed) to ROSS's unbalance me W^2 (cos Wt, sin Wt) at ``node``."""
        W = np.asarray(speeds, float)
        out = np.empty((len(W), len(probes)), complex)
        for k, (w, Cw) in enumerate(zip(W, controller(W))):
            F = np.zeros(self.M.shape[0], complex)
            F[4 * node], F[4 * node + 1] = me * w**2, -1j * me * w**2
            X = np.linalg.solve(self.dynamic_stiffness(w, w, Cw), F)
            out[k] = [X[4 * p] for p in probes]
        return out

    def axes(self) -> list[tuple[int, str, np.ndarray]]:
        """(node, axis name, r): each control axis, r its unit vector in x, y."""
        c, s = np.cos(self.theta), np.sin(self.theta)
        return [(n, a, r) for n in self.nodes
                for a, r in (("v", np.array([c, s])), ("w", np.array([-s, c])))]

    def sensitivity(self, freqs: Sequence[float], speed: float, controller: Controller,
                    model: str = "iso") -> dict[tuple[int, str], np.ndarray]:
        """S(jw) on every control axis (node, "v" or "w") at the rotor speed ``speed``, the
        other loops closed (module docstring). ``model = "ross-time"``: ROSS 2.3.0's
        time-domain AMB instead (rotor_assembly.py, magnetic_bearing_controller and
        MagneticBearingElement.compute_pid_amb: the AMBs taken out of K, the force
        ki u + ks (s + d) on the disturbed displacement, so the magnet's term has the sign
        opposite to the frequency domain's -ks s and carries the disturbance): S = 1 -
        (g C - ks) r^T Z_R^-1 r, Z_R with g C - ks at every axis. What its
        run_amb_sensitivity measures."""
        if model not in ("iso", "ross-time"):
            raise GeorotorError("model", f"must be 'iso' or 'ross-time', got {model!r}")
        w = np.asarray(freqs, float)
        Cw = controller(w)
        axes = self.axes()
        E = np.zeros((self.M.shape[0], len(axes)))
        for k, (n, _, r) in enumerate(axes):
            E[4 * n:4 * n + 2, k] = r
        out = np.empty((len(axes), len(w)), complex)
        for k in range(len(w)):
            if model == "iso":
                Z, coupling = self.dynamic_stiffness(w[k], speed, Cw[k]), self.gain * Cw[k]
            else:
                coupling = self.gain * Cw[k] - self.ks
                Z = self.dynamic_stiffness(w[k], speed, Cw[k]) - 2 * self.ks * self.rows()
            X = np.linalg.solve(Z, E)
            out[:, k] = 1.0 - coupling * np.einsum("ij,ij->j", E, X)
        return {(n, a): out[k] for k, (n, a, _) in enumerate(axes)}

    def rows(self) -> np.ndarray:
        """The diagonal selector of the AMB nodes' x, y dofs."""
        P = np.zeros(self.M.shape)
        for n in self.nodes:
            P[4 * n, 4 * n] = P[4 * n + 1, 4 * n + 1] = 1.0
        return P


def peak(freqs: np.ndarray, S: np.ndarray, above: float = 0.0) -> tuple[float, float]:
    """(max |S|, the frequency where it is) over the grid's frequencies >= ``above``."""
    m = np.asarray(freqs) >= above
    k = int(np.flatnonzero(m)[np.argmax(np.abs(np.asarray(S)[m]))])
    return float(np.abs(S[k])), float(freqs[k])
