"""Long communication steps (issue 11, item 3): the composed step map S^N is as accurate as
model.ROUNDING_WORK_MAX promises, against the closed form of the method's N-th power, for
N up to 1e12; a step beyond the limit is refused with a message naming it, and has no effect.

The reference is independent of the code under test: the method's extended one-step matrix
written from its definition (exp-strang: exact flow h/2, forcing kick h, exact flow h/2 on
the extended generator; midpoint: (I - h A/2)^-1 (I + h A/2) and its forcing at the midpoint)
and raised to the N-th power in 50-digit arithmetic (mpmath), whose own rounding, N 1e-50,
is negligible (benchmarks/long_steps.py: it prints the errors)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
from fmuhelp import InProcess, in_process_session

from georotor.rotor.model import ROUNDING_WORK_MAX, jeffcott_model

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from long_steps import errors, fe_dense_model, fe_exact_model  # noqa: E402  (the reference)


@pytest.fixture(scope="module")
def rotor_fmu():
    yield from in_process_session("JeffcottRotor")


@pytest.mark.parametrize("method", ["exp-strang", "midpoint"])
def test_jeffcott_step_of_n_substeps_is_as_accurate_as_promised(method: str) -> None:
    """The paper's rotor with its unbalance (Omega = 1.02, h = 0.01): the relative error of a
    step of N substeps is at most 2 N max(1, theta) eps for N up to 1e12 (so at most 4.4e-4,
    and it stays bounded: no growth of the amplitude)."""
    for N, err, bound in errors(jeffcott_model(method=method, h=0.01), method, 0.01):
        assert err <= bound, (N, err, bound)


def test_fe_dense_path_step_of_n_substeps_is_as_accurate_as_promised() -> None:
    """The FE dense path (rotor.sparse.MidpointModel, composed map) on a small gyroscopic,
    damped rotor-bearing model with an unbalance: the same bound up to N = 1e12."""
    model, h = fe_dense_model()
    for N, err, bound in errors(model, "midpoint", h):
        assert err <= bound, (N, err, bound)
    assert set(model.paths.values()) == {"dense"}


@pytest.mark.parametrize("model", ["jeffcott", "fe"])
def test_an_exact_step_is_as_accurate_as_promised(model: str) -> None:
    """The exact flow: a step of H is one exponential exp(H L); its relative error is at most
    2 W eps with W = EXACT_WORK max(1, H rho) (model.py), for H = 0.0123 s to 1.2e10 s on the
    paper's rotor (h = 0.01) and from 1.2e-4 s to 1.2e8 s on the small FE rotor."""
    m, h = (jeffcott_model(method="exact", h=0.01), 0.01) if model == "jeffcott" else \
        fe_exact_model()
    for N, err, bound in errors(m, "exact", h):
        assert err <= bound, (N, err, bound)


@pytest.mark.parametrize("method,H", [("exp-strang", 1e15), ("exp-strang", 1e16),
                                      ("midpoint", 1e14), ("midpoint", 1e17),
                                      ("exact", 2e11)])
def test_a_step_beyond_the_limit_is_refused_and_has_no_effect(rotor_fmu: InProcess,
                                                              method: str, H: float) -> None:
    """(Issue 11, item 3: exp-strang doStep(0, 1e15) gave |q2| = 1.6e4 and 1e16 1.2e38,
    midpoint H = 1e17 4e256, exact |q| < 5.15.) h = 0.01: these are 1e16 substeps or more,
    rounding work beyond ROUNDING_WORK_MAX: refused, naming the limit; then the instance
    goes on as if the call had not been made, and a step at the limit stays bounded."""
    with rotor_fmu.instance() as inst, rotor_fmu.instance() as ref:
        inst.init(method=method)
        ref.init(method=method)
        inst.refused(inst.slave.doStep, 0.0, H, match=("communicationStepSize",
                                                       f"at most {ROUNDING_WORK_MAX:g}"))
        assert inst.slave.getRealStatus(2) == 0.0
        # 5e11 substeps; the exact flow: rounding work EXACT_WORK 1.02 H, its limit 1.23e11 s
        H_ok = ROUNDING_WORK_MAX * 0.01 / 2 if method != "exact" else 1e10
        inst.slave.doStep(0.0, H_ok)
        ref.slave.doStep(0.0, H_ok)
        q = inst.get("q1", "q2")
        assert q == ref.get("q1", "q2") and math.hypot(*q) < 5.15
