"""RotorModel's hot path builds the exosystem state u as a list of floats (exo_state) and,
on a cache miss, the exosystem it describes (exo_forcing). That exosystem must reproduce, at
every point of the step, the forcing meant from first principles: the held or linearly
extrapolated force inputs plus the unbalance of the shaft at phi + phi_dot tau (or Omega t),
for every input mode and unbalance source; and a step must be that exosystem's step map."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from georotor.core.forcing import unbalance_force
from georotor.rotor.model import EXTRAPOLATE, HOLD, jeffcott_model


@pytest.mark.parametrize("mode, drive, epsilon", list(itertools.product(
    (HOLD, EXTRAPOLATE), (False, True), (0.0, 0.1))))
def test_exosystem_is_the_forcing_it_describes(mode: str, drive: bool, epsilon: float) -> None:
    model = jeffcott_model(c=0.05, epsilon=epsilon, h=0.05, drive=drive, input_mode=mode)
    F_prev, t_prev = None, None
    for k in range(6):
        H = 0.1 + 0.03 * k  # varying steps: the extrapolation slope uses the real spacing
        F = (0.2 * math.sin(0.7 * k), -0.1 * k)
        phi, phi_dot, phi_ddot = 0.4 + 1.1 * model.t, 1.1 + 0.01 * k, 0.01 * (k % 3)
        u, omega = model.exo_state(list(F), phi, phi_dot, phi_ddot)
        fz = model.exo_forcing(u, omega)
        slope = (np.zeros(2) if mode == HOLD or F_prev is None
                 else (np.array(F) - F_prev) / (model.t - t_prev))
        for tau in (0.0, 0.37 * H, H):
            if drive:
                angle, w, a = phi + phi_dot * tau, phi_dot, phi_ddot
            else:
                angle, w, a = model.Omega * (model.t + tau), model.Omega, 0.0
            expected = np.array(F) + slope * tau + np.array(unbalance_force(epsilon, angle, w, a))
            np.testing.assert_allclose(fz(tau)[2:], expected, rtol=1e-12, atol=1e-14)
            assert np.all(fz(tau)[:2] == 0.0)  # forces act on the momentum equations only
        expected_x = model.step_map(H, omega, fz) @ np.concatenate([model.x, u])
        F_prev, t_prev = np.array(F), model.t
        got = model.advance(H, F, phi, phi_dot, phi_ddot)
        np.testing.assert_allclose(got, expected_x, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("mode, drive, epsilon", list(itertools.product(
    (HOLD, EXTRAPOLATE), (False, True), (0.0, 0.1))))
def test_the_hot_path_is_the_checked_path(mode: str, drive: bool, epsilon: float) -> None:
    """advance_valid (what the FMI layer calls, with its exo_state written out per
    configuration) gives bit for bit what advance and the generic exo_state give."""
    a = jeffcott_model(c=0.05, epsilon=epsilon, h=0.05, drive=drive, input_mode=mode)
    b = jeffcott_model(c=0.05, epsilon=epsilon, h=0.05, drive=drive, input_mode=mode)
    for k in range(8):
        F = [0.2 * math.sin(0.7 * k), -0.1 * k]
        inputs = (0.4 + 1.1 * a.t, 1.1 + 0.01 * k, 0.01 * (k % 3))
        assert a._exo(F, *inputs) == a.exo_state(F, *inputs)
        np.testing.assert_array_equal(a.advance_valid(0.1, F, *inputs),
                                      b.advance(0.1, tuple(F), *inputs))
