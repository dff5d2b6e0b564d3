"""RotorModel's hot path builds the exosystem state u as a list of floats; it must be the
u0() of the forcing it describes (RotorModel.forcing: the generic ExoForcing blocks), for every
input mode and unbalance source, or a communication step would apply the wrong forcing."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from georotor.model import EXTRAPOLATE, HOLD, jeffcott_model


@pytest.mark.parametrize("mode, drive, epsilon", list(itertools.product(
    (HOLD, EXTRAPOLATE), (False, True), (0.0, 0.1))))
def test_hot_path_equals_the_generic_forcing(mode: str, drive: bool, epsilon: float) -> None:
    model = jeffcott_model(c=0.05, epsilon=epsilon, h=0.05, drive=drive, input_mode=mode)
    for k in range(6):
        H = 0.1 + 0.03 * k  # varying steps: the extrapolation slope uses the real spacing
        F = (0.2 * math.sin(0.7 * k), -0.1 * k)
        phi, phi_dot, phi_ddot = 0.4 + 1.1 * model.t, 1.1 + 0.01 * k, 0.01 * (k % 3)
        fz = model.forcing(np.array(F), phi, phi_dot, phi_ddot)
        omega = (phi_dot if drive else model.Omega) if epsilon else 0.0
        expected = model.step_map(H, omega, fz) @ np.concatenate([model.x, fz.u0()])
        got = model.advance(H, F, phi, phi_dot, phi_ddot)
        np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-15)
