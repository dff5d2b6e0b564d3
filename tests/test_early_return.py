"""FMI 3.0 early return (issue 21): FERotor's FMI 3.0 build declares mightReturnEarlyFromDoStep
and, where the master allowed early return at instantiation, ends a doStep at the event it is
asked for: the run-up's speed reaching ``event_speed`` (drive = true: the drive's own line;
shaft = 'torque': the speed state) or, on a variant with ports, a port's node reaching
``event_radius``. The returned time is checked against closed forms (the drive line, a
constant torque on an inertia), the state there against the event's value, and the step
against the same step taken by a master that knew the time; without the master's permission
nothing returns early; FMI 2.0 declares none of it."""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from hypothesis import given
from hypothesis import strategies as st

from georotor.rotor.events import AT_EVENT_ULPS, locate, speed_crossing
from georotor.rotor.fedata import load

PORTED = "FERotor_rotor_example_with_damping"  # ports at its bearings' nodes 4 and 31


class Rotor:
    """One fmpy FMI 3.0 instance of an FERotor build, with its log."""

    def __init__(self, fmu: Path, where: Path, allowed: bool = True, **start) -> None:
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.s = FMU3Slave(guid=self.md.guid,
                           unzipDirectory=extract(str(fmu), unzipdir=str(where)),
                           modelIdentifier=self.md.coSimulation.modelIdentifier,
                           instanceName="rotor")
        self.log: list[str] = []
        self.s.instantiate(earlyReturnAllowed=allowed, logMessage=lambda env, st, cat, msg:
                           self.log.append(msg.decode()))
        self.s.enterInitializationMode(startTime=0.0)
        for name, value in start.items():
            self.set(name, value)
        self.s.exitInitializationMode()
        self.t = 0.0

    def set(self, name: str, value) -> None:
        if isinstance(value, str):
            self.s.setString([self.vr[name]], [value])
        elif isinstance(value, bool):
            self.s.setBoolean([self.vr[name]], [value])
        else:
            self.s.setFloat64([self.vr[name]], [float(value)])

    def get(self, *names: str) -> list[float]:
        return list(self.s.getFloat64([self.vr[n] for n in names]))

    def step(self, H: float) -> tuple[bool, float]:
        """doStep from the instance's time; (earlyReturn, the time reached)."""
        _, _, early, last = self.s.doStep(self.t, H)
        self.t = last if early else self.t + H
        assert last == self.t
        return bool(early), last

    def close(self) -> None:
        self.s.terminate()
        self.s.freeInstance()


def drive(r: Rotor, a: float) -> None:
    """The inputs of a run-up from rest at the acceleration a, at the instance's time."""
    t = r.t
    r.s.setFloat64([r.vr["phi"], r.vr["phi_dot"], r.vr["phi_ddot"]], [0.5 * a * t * t, a * t,
                                                                      a])


def test_declared_in_fmi3_only(fmu_dir: Path, fmu3_dir: Path) -> None:
    for fmu in sorted(fmu3_dir.glob("*.fmu")):
        md = read_model_description(str(fmu))
        names = {v.name for v in md.modelVariables}
        rotor = fmu.stem.startswith("FERotor")
        assert md.coSimulation.mightReturnEarlyFromDoStep is rotor, fmu.stem
        assert ("event_speed" in names) is rotor
        assert ("event_radius" in names) is (fmu.stem != "FERotor" and rotor)
        md2 = read_model_description(str(fmu_dir / fmu.name))
        assert not {"event_speed", "event_radius"} & {v.name for v in md2.modelVariables}


def test_fmi2_refuses_the_fmi3_inputs(fmu_dir: Path, fmu3_dir: Path, tmp_path: Path) -> None:
    vr = {v.name: v.valueReference
          for v in read_model_description(str(fmu3_dir / "FERotor.fmu")).modelVariables}
    md2 = read_model_description(str(fmu_dir / "FERotor.fmu"))
    s = FMU2Slave(guid=md2.guid, unzipDirectory=extract(str(fmu_dir / "FERotor.fmu"),
                                                        unzipdir=str(tmp_path)),
                  modelIdentifier="FERotor", instanceName="two")
    s.instantiate()
    s.enterInitializationMode()
    vrs = (ctypes.c_uint32 * 1)(vr["event_speed"])
    status = s.dll.fmi2SetReal(s.component, vrs, ctypes.c_size_t(1),
                               (ctypes.c_double * 1)(100.0))
    assert status == 3  # fmi2Error: no such variable in FMI 2.0
    s.freeInstance()


def test_run_up_returns_at_the_speed(fmu3_dir: Path, tmp_path: Path) -> None:
    """drive = true: the speed phi_dot + a tau reaches event_speed at the root of that line,
    and the step there is the one a master taking that step itself would get."""
    a, target, H = 400.0, 150.3, 1e-2
    t_event = target / a  # from rest
    r = Rotor(fmu3_dir / "FERotor.fmu", tmp_path / "a", drive=True, event_speed=target)
    ref = Rotor(fmu3_dir / "FERotor.fmu", tmp_path / "b", drive=True)  # no event asked for
    events = []
    while r.t < 0.5 - 1e-12:
        drive(r, a)
        early, t = r.step(min(H, 0.5 - r.t))
        drive(ref, a)
        ref.step(t - ref.t)  # the same step, as a master knowing the time would take it
        # the two step lengths differ by the rounding of t (an ulp of t): that moves the
        # state by the same relative amount times the orbit's phase rate and the step
        # count, far below 1e-12 of it
        assert r.get("probe_x", "probe_y") == pytest.approx(ref.get("probe_x", "probe_y"),
                                                            rel=1e-12, abs=1e-12 * 1e-4)
        if early:
            events.append(t)
            assert t < math.ceil(t / H) * H  # strictly inside a communication step
    assert len(events) == 1  # announced once: the next step starts at the event
    assert events[0] == pytest.approx(t_event, rel=2 * 2.0 ** -52)
    # the first double at or past the root: the speed there is on the far side
    assert events[0] * a >= target
    r.close()
    ref.close()


def test_torque_shaft_returns_at_the_speed(fmu3_dir: Path, tmp_path: Path) -> None:
    """shaft = 'torque' without unbalance and lateral motion: W = W0 + T t / J, so the speed
    event is at (target - W0) J / T; the search puts the speed on the far side."""
    W0, T, target, H = 100.0, 2.0, 100.4, 1e-2
    J = float(load("rotor_example").Ip)
    t_event = (target - W0) * J / T
    r = Rotor(fmu3_dir / "FERotor.fmu", tmp_path / "a", shaft="torque", Omega=W0,
              unbalance_me=0.0, torque=T, event_speed=target)
    events = []
    while r.t < 2 * t_event:
        early, t = r.step(H)
        if early:
            events.append((t, r.get("shaft_speed")[0]))
    assert len(events) == 1
    t, W = events[0]
    # the speed state is a sum of substep increments: a few ulps of W per substep
    substeps = math.ceil(H / 1e-4)
    assert W >= target and W - target <= substeps * AT_EVENT_ULPS * math.ulp(target)
    assert t == pytest.approx(t_event, abs=substeps * AT_EVENT_ULPS * math.ulp(target) * J / T
                              + 4 * math.ulp(t_event))
    r.close()


def test_not_without_the_masters_permission(fmu3_dir: Path, tmp_path: Path) -> None:
    a, H = 400.0, 1e-2
    r = Rotor(fmu3_dir / "FERotor.fmu", tmp_path / "a", allowed=False, drive=True,
              event_speed=150.3)
    for _ in range(50):
        drive(r, a)
        early, _ = r.step(H)
        assert not early
    assert r.t == pytest.approx(0.5)
    r.close()


def radius(r: Rotor) -> float:
    x = np.array(r.get("port1_x", "port1_y", "port2_x", "port2_y")).reshape(2, 2)
    return float(np.max(np.hypot(x[:, 0], x[:, 1])))


def bearing_step(r: Rotor, H: float, k: float, c: float) -> tuple[bool, float]:
    """A linear bearing at both ports, given as the linear-implicit coupling (F at the step's
    start and its Jacobian), then one step."""
    v = r.get("port1_x", "port1_y", "port1_vx", "port1_vy", "port2_x", "port2_y", "port2_vx",
              "port2_vy")
    for p in (1, 2):
        x, y, vx, vy = v[4 * (p - 1):4 * p]
        for name, value in (("Fx", -k * x - c * vx), ("Fy", -k * y - c * vy), ("kxx", k),
                            ("kyy", k), ("cxx", c), ("cyy", c)):
            r.set(f"port{p}_{name}", value)
    return r.step(H)


def test_port_returns_at_the_radius(fmu3_dir: Path, tmp_path: Path) -> None:
    """A ported rotor spinning up its unbalance orbit from rest: the step ends where a port's
    node reaches event_radius (a stator's clearance), first within the step where a run
    without events passes it, and at every later crossing (out or back in): between two
    returns, every communication point is on the side the last one left it."""
    H, k, c, n = 1e-3, 1e7, 1e3, 60
    fmu = fmu3_dir / f"{PORTED}.fmu"
    free = Rotor(fmu, tmp_path / "a")
    radii = [0.0]
    for _ in range(n):
        bearing_step(free, H, k, c)
        radii.append(radius(free))
    free.close()
    clearance = 0.5 * max(radii)
    first = next(i for i, rad in enumerate(radii) if rad >= clearance)  # its step's end
    r = Rotor(fmu, tmp_path / "b", event_radius=clearance)
    events, outside = [], False
    while r.t < n * H - 1e-12:
        k_next = round(r.t / H)  # the master's next grid point
        if k_next * H - r.t <= 1e-9 * H:
            k_next += 1
        early, t = bearing_step(r, k_next * H - r.t, k, c)
        rad = radius(r)
        if early:
            outside = not outside
            events.append(t)
            # the bracket's far end: at (or just past) the radius, by the state's change
            # over the search's time resolution
            assert rad == pytest.approx(clearance, rel=1e-9)
            assert (rad >= clearance) is outside
        else:
            assert (rad > clearance) is outside  # nothing passed unannounced
    assert events and (first - 1) * H < events[0] < first * H
    r.close()


def test_fmpy_records_the_event(fmu3_dir: Path) -> None:
    """fmpy's simulate_fmu with early_return_allowed: a row at the event time."""
    W0, T, target = 100.0, 2.0, 100.4
    J = float(load("rotor_example").Ip)
    res = simulate_fmu(str(fmu3_dir / "FERotor.fmu"), stop_time=0.3, output_interval=0.01,
                       early_return_allowed=True, output=["shaft_speed"],
                       start_values={"shaft": "torque", "Omega": W0, "unbalance_me": 0.0,
                                     "torque": T, "event_speed": target})
    t_event = (target - W0) * J / T
    i = int(np.argmin(abs(res["time"] - t_event)))
    # as in test_torque_shaft_returns_at_the_speed: the speed's rounding over the substeps
    tol = math.ceil(0.01 / 1e-4) * AT_EVENT_ULPS * math.ulp(target)
    assert res["time"][i] == pytest.approx(t_event, abs=tol * J / T + 4 * math.ulp(t_event))
    assert target <= res["shaft_speed"][i] <= target + tol
    assert len(res) == 32  # the 31 grid points and the event


def test_bad_event_input(fmu3_dir: Path, tmp_path: Path) -> None:
    r = Rotor(fmu3_dir / f"{PORTED}.fmu", tmp_path / "a")
    vrs = (ctypes.c_uint32 * 1)(r.vr["event_radius"])
    status = r.s.dll.fmi3SetFloat64(r.s.component, vrs, ctypes.c_size_t(1),
                                    (ctypes.c_double * 1)(-1e-3), ctypes.c_size_t(1))
    assert status == 3
    assert any("event_radius" in m for m in r.log)
    r.close()


@given(phi_dot=st.floats(-1e4, 1e4), a=st.floats(-1e5, 1e5).filter(lambda a: abs(a) > 1e-3),
       frac=st.floats(0.0, 1.0), H=st.floats(1e-6, 1.0))
def test_speed_crossing_is_the_first_double_past_the_root(phi_dot: float, a: float,
                                                          frac: float, H: float) -> None:
    target = phi_dot + a * frac * H  # a speed the step passes (or its ends)
    tau = speed_crossing(phi_dot, a, target, H)
    g0 = phi_dot - target
    if tau is None:
        return
    assert 0.0 < tau < H
    g = phi_dot + a * tau - target
    before = phi_dot + a * math.nextafter(tau, 0.0) - target
    assert g == 0.0 or (g > 0.0) != (g0 > 0.0)  # on (or past) the target
    assert before != 0.0 and (before > 0.0) == (g0 > 0.0)  # the double before is not


@given(root=st.floats(1e-3, 0.999), curve=st.floats(-0.9, 0.9), sign=st.sampled_from([-1, 1]))
def test_locate_brackets_the_first_crossing(root: float, curve: float, sign: int) -> None:
    """A monotone g with one root in (0, H): locate returns the bracket's far end, within
    xtol past the root and on g's far side."""
    H, xtol = 1.0, 1e-12

    def g(s: float) -> float:
        return sign * ((s - root) + curve * (s - root) ** 2 / 2)  # increasing on [0, 1]

    b = locate(g, H, g(0.0), g(H), xtol)
    assert root - 1e-15 <= b <= root + 2 * xtol
    assert g(b) == 0.0 or (g(b) > 0.0) == (g(H) > 0.0)
